//! attmc's WGSL compute shaders: one file per pipeline stage under `shader/`, shared modules
//! under `shader/shared/`, each the twin of the `attmc-reference` module of the same name.
//!
//! A stage is *composed* before use: the shared constants (generated from
//! `attmc_reference::constants`), the precision alias `real` (f32 or f64), then every module it
//! `#import`s, once each in dependency order, then the stage itself. Every composed stage is
//! parsed and validated by naga in this crate's tests, without a device.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use std::fmt;

/// Floating-point precision of a composed shader (SPEC §8): f32 everywhere, f64 where the
/// adapter offers SHADER_F64.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Precision {
    /// 32-bit floats.
    F32,
    /// 64-bit floats (feature SHADER_F64): + − × ÷ and sqrt only.
    F64,
}

impl Precision {
    /// The WGSL type name.
    pub fn wgsl_type(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// Size of one `real` in bytes.
    pub fn size(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.wgsl_type())
    }
}

/// A shared module: name (as `#import`ed) and source.
pub const SHARED: &[(&str, &str)] = &[
    ("mathfn", include_str!("../shader/shared/mathfn.wgsl")),
    ("rng", include_str!("../shader/shared/rng.wgsl")),
    ("quaternion", include_str!("../shader/shared/quaternion.wgsl")),
    ("params", include_str!("../shader/shared/params.wgsl")),
    ("lvlh", include_str!("../shader/shared/lvlh.wgsl")),
    ("torques", include_str!("../shader/shared/torques.wgsl")),
    ("control", include_str!("../shader/shared/control.wgsl")),
    ("dynamics", include_str!("../shader/shared/dynamics.wgsl")),
    ("gyro", include_str!("../shader/shared/gyro.wgsl")),
    ("star_tracker", include_str!("../shader/shared/star_tracker.wgsl")),
    ("estimator", include_str!("../shader/shared/estimator.wgsl")),
    ("ekf", include_str!("../shader/shared/ekf.wgsl")),
    ("kf", include_str!("../shader/shared/kf.wgsl")),
    ("smo", include_str!("../shader/shared/smo.wgsl")),
    ("mekf", include_str!("../shader/shared/mekf.wgsl")),
    ("truth_step", include_str!("../shader/shared/truth_step.wgsl")),
];

/// A pipeline stage: one compute shader file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stage {
    /// Stage name = file name without `.wgsl` = name of the reference twin.
    pub name: &'static str,
    /// Source before composition.
    pub source: &'static str,
    /// Entry point.
    pub entry: &'static str,
}

/// Tier-1 random-stream check kernel.
pub const RNG_FILL: Stage =
    Stage { name: "rng_fill", source: include_str!("../shader/rng_fill.wgsl"), entry: "main" };

/// The truth-and-sensors stage (twin of `attmc_reference::truth`).
pub const TRUTH: Stage = Stage { name: "truth", source: include_str!("../shader/truth.wgsl"), entry: "main" };

/// Truth, sensors and the four estimators (twin of `attmc_reference::bank` and `run`).
pub const PIPELINE: Stage =
    Stage { name: "pipeline", source: include_str!("../shader/pipeline.wgsl"), entry: "main" };

/// Every stage.
pub const STAGES: &[Stage] = &[RNG_FILL, TRUTH, PIPELINE];

/// Errors of composition and validation.
#[derive(Debug, thiserror::Error)]
pub enum ShaderError {
    /// A `#import` names no shared module.
    #[error("{file}: #import of unknown module `{name}`")]
    UnknownImport {
        /// File holding the import.
        file: String,
        /// Name imported.
        name: String,
    },
    /// An import cycle.
    #[error("import cycle through `{0}`")]
    Cycle(String),
    /// naga could not parse the composed source.
    #[error("{stage} ({precision}): WGSL parse error:\n{message}")]
    Parse {
        /// Stage.
        stage: String,
        /// Precision.
        precision: Precision,
        /// naga's report with the offending source lines.
        message: String,
    },
    /// naga's validator rejected the module.
    #[error("{stage} ({precision}): validation error:\n{message}")]
    Validation {
        /// Stage.
        stage: String,
        /// Precision.
        precision: Precision,
        /// naga's report.
        message: String,
    },
}

fn imports(src: &str) -> impl Iterator<Item = &str> {
    src.lines().filter_map(|l| l.trim().strip_prefix("#import ")).map(str::trim)
}

fn strip_imports(src: &str) -> String {
    src.lines().map(|l| if l.trim().starts_with("#import ") { "" } else { l }).collect::<Vec<_>>().join("\n")
}

fn visit(
    file: &str,
    src: &str,
    done: &mut Vec<&'static str>,
    stack: &mut Vec<String>,
    out: &mut String,
) -> Result<(), ShaderError> {
    for name in imports(src) {
        if done.contains(&name) {
            continue;
        }
        if stack.iter().any(|s| s == name) {
            return Err(ShaderError::Cycle(name.to_string()));
        }
        let (key, dep) = SHARED
            .iter()
            .find(|(n, _)| *n == name)
            .copied()
            .ok_or_else(|| ShaderError::UnknownImport { file: file.to_string(), name: name.to_string() })?;
        stack.push(key.to_string());
        visit(key, dep, done, stack, out)?;
        stack.pop();
        out.push_str(&format!("// ---- shared/{key}.wgsl ----\n"));
        out.push_str(&strip_imports(dep));
        out.push('\n');
        done.push(key);
    }
    Ok(())
}

/// Compose a stage's full source at a precision (constants, `alias real`, imports, stage).
pub fn compose(stage: &Stage, precision: Precision) -> Result<String, ShaderError> {
    let mut out = String::new();
    out.push_str(&attmc_reference::constants::wgsl_source());
    out.push_str(&format!("alias real = {};\n", precision.wgsl_type()));
    let mut done = Vec::new();
    visit(stage.name, stage.source, &mut done, &mut Vec::new(), &mut out)?;
    out.push_str(&format!("// ---- {}.wgsl ----\n", stage.name));
    out.push_str(&strip_imports(stage.source));
    Ok(out)
}

/// A parsed and validated shader.
pub struct Validated {
    /// The composed source.
    pub source: String,
    /// naga's module.
    pub module: naga::Module,
    /// naga's analysis.
    pub info: naga::valid::ModuleInfo,
}

/// Compose, parse and validate a stage with naga (no device needed).
pub fn validate(stage: &Stage, precision: Precision) -> Result<Validated, ShaderError> {
    let source = compose(stage, precision)?;
    let module = naga::front::wgsl::parse_str(&source).map_err(|e| ShaderError::Parse {
        stage: stage.name.to_string(),
        precision,
        message: e.emit_to_string(&source),
    })?;
    let caps = match precision {
        Precision::F32 => Capabilities::empty(),
        Precision::F64 => Capabilities::FLOAT64,
    };
    let info = Validator::new(ValidationFlags::all(), caps).validate(&module).map_err(|e| {
        ShaderError::Validation {
            stage: stage.name.to_string(),
            precision,
            message: e.emit_to_string(&source),
        }
    })?;
    Ok(Validated { source, module, info })
}

/// Size, alignment and member offsets of a WGSL struct as naga lays it out in a storage or
/// uniform buffer; the host twin's layout test compares against this.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StructLayout {
    /// Size in bytes (stride in an array).
    pub size: u32,
    /// Alignment in bytes.
    pub align: u32,
    /// (member name, byte offset) in declaration order.
    pub members: Vec<(String, u32)>,
}

impl Validated {
    /// Layout of the struct named `name`, if the module declares it.
    pub fn struct_layout(&self, name: &str) -> Option<StructLayout> {
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(self.module.to_ctx()).ok()?;
        let (handle, ty) = self.module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name))?;
        let naga::TypeInner::Struct { members, span } = &ty.inner else { return None };
        let members = members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect();
        // `round_up(1)` is the alignment itself as a u32.
        Some(StructLayout { size: *span, align: layouter[handle].alignment.round_up(1), members })
    }
}

/// Look a stage up by name.
pub fn stage(name: &str) -> Option<&'static Stage> {
    STAGES.iter().find(|s| s.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_validates_in_both_precisions() {
        for stage in STAGES {
            for p in [Precision::F32, Precision::F64] {
                if let Err(e) = validate(stage, p) {
                    panic!("{e}");
                }
            }
        }
    }

    #[test]
    fn every_shared_module_is_used_by_some_stage() {
        for (name, _) in SHARED {
            let used = STAGES
                .iter()
                .any(|s| compose(s, Precision::F32).unwrap().contains(&format!("shared/{name}.wgsl")));
            assert!(used, "shared module {name} is imported by no stage");
        }
    }

    #[test]
    fn imports_are_resolved_once_in_dependency_order() {
        let src = compose(&RNG_FILL, Precision::F32).unwrap();
        let m = src.find("shared/mathfn.wgsl").unwrap();
        let r = src.find("shared/rng.wgsl").unwrap();
        assert!(m < r);
        assert_eq!(src.matches("shared/mathfn.wgsl").count(), 1);
        assert!(!src.contains("#import"));
    }

    #[test]
    fn unknown_import_is_an_error() {
        let bad = Stage { name: "bad", source: "#import nosuch\n", entry: "main" };
        assert!(matches!(compose(&bad, Precision::F32), Err(ShaderError::UnknownImport { .. })));
    }

    /// Math builtins allowed on reals (SPEC §8: + − × ÷ and sqrt; floor and dot are exact or
    /// plain products and sums; abs/min/max are comparisons).
    const ALLOWED_MATH: &[naga::MathFunction] = &[
        naga::MathFunction::Sqrt,
        naga::MathFunction::Floor,
        naga::MathFunction::Dot,
        naga::MathFunction::Abs,
        naga::MathFunction::Min,
        naga::MathFunction::Max,
    ];

    fn banned_math(v: &Validated) -> Vec<String> {
        let funcs = v
            .module
            .functions
            .iter()
            .map(|(_, f)| f)
            .chain(v.module.entry_points.iter().map(|e| &e.function));
        let mut out = Vec::new();
        for f in funcs {
            for (_, e) in f.expressions.iter() {
                if let naga::Expression::Math { fun, .. } = e
                    && !ALLOWED_MATH.contains(fun)
                {
                    out.push(format!("{fun:?} in {:?}", f.name));
                }
            }
        }
        out
    }

    #[test]
    fn the_builtin_scan_finds_a_sin() {
        let src = "@compute @workgroup_size(1) fn main() { var x: real = 0.5; x = sin(x); }";
        let st = Stage { name: "probe", source: src, entry: "main" };
        let v = validate(&st, Precision::F32).unwrap();
        assert!(banned_math(&v).iter().any(|m| m.starts_with("Sin")));
    }

    #[test]
    fn stages_use_no_builtin_transcendentals() {
        for stage in STAGES {
            for p in [Precision::F32, Precision::F64] {
                let v = validate(stage, p).unwrap();
                let bad = banned_math(&v);
                assert!(bad.is_empty(), "{} ({p}): {bad:?}", stage.name);
            }
            assert!(compose(stage, Precision::F64).unwrap().contains("alias real = f64;"));
        }
    }
}
