//! Every stage's bind group 0 by WGSL variable name: the host binds each buffer through these
//! constants, never through a literal index, and a test checks each table against naga's
//! reflection of the composed stage in both precisions (`attmc_shaders::Validated::bindings`).

macro_rules! stage_bindings {
    ($(#[doc = $doc:literal])* $m:ident ($stage:path) { $($name:ident = $idx:literal),* $(,)? }) => {
        $(#[doc = $doc])*
        pub mod $m {
            /// The stage these bindings belong to.
            pub const STAGE: attmc_shaders::Stage = $stage;
            $(
                #[doc = concat!("WGSL `", stringify!($name), "`.")]
                #[allow(non_upper_case_globals)]
                pub const $name: u32 = $idx;
            )*
            /// (WGSL name, binding) of every resource, in binding order.
            pub const TABLE: &[(&str, u32)] = &[$((stringify!($name), $idx)),*];
        }
    };
}

stage_bindings! {
    /// `rng_fill.wgsl`.
    rng_fill(attmc_shaders::RNG_FILL) { params = 0, out_u32 = 1, out_normals = 2 }
}

stage_bindings! {
    /// `truth.wgsl`.
    truth(attmc_shaders::TRUTH) { u = 0, params = 1, states = 2, trace = 3 }
}

stage_bindings! {
    /// `pipeline.wgsl`.
    pipeline(attmc_shaders::PIPELINE) {
        u = 0, params = 1, est_params = 2, states = 3, filters = 4, smos = 5, mekfs = 6, accs = 7, trace = 8,
    }
}

stage_bindings! {
    /// `run.wgsl`.
    run(attmc_shaders::RUN) {
        lu = 0, params = 1, states = 2, filters = 3, smos = 4, mekfs = 5, accs = 6, ru = 7, metrics = 8, work = 9,
    }
}

stage_bindings! {
    /// `metrics.wgsl`.
    metrics(attmc_shaders::METRICS) { r = 0, metrics = 1, excluded = 2, edges = 3, partials = 4, hist = 5 }
}

/// Every stage's table.
pub const ALL: &[(attmc_shaders::Stage, &[(&str, u32)])] = &[
    (rng_fill::STAGE, rng_fill::TABLE),
    (truth::STAGE, truth::TABLE),
    (pipeline::STAGE, pipeline::TABLE),
    (run::STAGE, run::TABLE),
    (metrics::STAGE, metrics::TABLE),
];

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_shaders::{Precision, STAGES};

    /// The host's table of every stage is naga's reflection of the composed module: the same
    /// names at the same bindings, all in group 0, nothing left out, in both precisions.
    #[test]
    fn host_binding_tables_equal_naga_reflection() {
        for stage in STAGES {
            let (_, table) = ALL
                .iter()
                .find(|(s, _)| s.name == stage.name)
                .unwrap_or_else(|| panic!("stage {} has no host binding table", stage.name));
            for p in [Precision::F32, Precision::F64] {
                let v = attmc_shaders::validate(stage, p).unwrap();
                let want: Vec<(String, u32, u32)> =
                    table.iter().map(|(n, b)| (n.to_string(), 0, *b)).collect();
                assert_eq!(v.bindings(), want, "{} ({p})", stage.name);
            }
        }
    }

    /// The test above sees a binding moved in WGSL.
    #[test]
    fn reflection_sees_a_moved_binding() {
        let src = "@group(0) @binding(3) var<storage, read_write> out: array<u32>;\n\
                   @compute @workgroup_size(1) fn main() { out[0] = 1u; }";
        let st = attmc_shaders::Stage { name: "probe", source: src, entry: "main" };
        let v = attmc_shaders::validate(&st, Precision::F32).unwrap();
        assert_eq!(v.bindings(), vec![("out".to_string(), 0, 3)]);
    }
}
