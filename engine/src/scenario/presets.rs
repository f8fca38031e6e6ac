//! Scenario presets embedded in the binary (SPEC §6). Each is a complete, commented TOML
//! file under `engine/scenarios/`; `attmc scenario show NAME` prints it as a starting file.

/// An embedded preset.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Name, as given to `--scenario`.
    pub name: &'static str,
    /// One line about it.
    pub summary: &'static str,
    /// The TOML file.
    pub toml: &'static str,
}

/// Every preset; the first is the default scenario.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "thesis-case1",
        summary: "thesis eq 4.4: q(0) = normalise([0.2, 0.3, 0.6, 0.8]), w_BL(0) = 0.02 rad/s per axis, misalignment 30\"",
        toml: include_str!("../../scenarios/thesis-case1.toml"),
    },
    Preset {
        name: "thesis-case2",
        summary: "thesis eq 4.8: as case 1 with w_BL(0) = 0.2 rad/s per axis",
        toml: include_str!("../../scenarios/thesis-case2.toml"),
    },
    Preset {
        name: "thesis-case3",
        summary: "thesis §4.4: case 2 with misalignment sigma 30\" x sqrt(50) = 212\"",
        toml: include_str!("../../scenarios/thesis-case3.toml"),
    },
];

/// The preset called `name`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}
