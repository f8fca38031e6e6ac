//! Every stage's bind group 0 by WGSL variable name: the host binds each buffer through these
//! constants, never through a literal index, and a test checks each table against naga's
//! reflection of the composed stage in both precisions (`attmc_shaders::Validated::bindings`),
//! for every estimator variant: a binding tagged with estimators (`filters [kf ekf]`) exists
//! only in the variants composed with one of them.

macro_rules! stage_bindings {
    ($(#[doc = $doc:literal])* $m:ident ($stage:path) { $($name:ident = $idx:literal $([$($need:ident)*])?),* $(,)? }) => {
        $(#[doc = $doc])*
        pub mod $m {
            /// The stage these bindings belong to.
            pub const STAGE: attmc_shaders::Stage = $stage;
            $(
                #[doc = concat!("WGSL `", stringify!($name), "`.")]
                #[allow(non_upper_case_globals)]
                pub const $name: u32 = $idx;
            )*
            /// (WGSL name, binding, the defines of which one must be present — none: always) of
            /// every resource, in binding order.
            pub const TABLE: super::Table = &[$((stringify!($name), $idx, &[$($(stringify!($need)),*)?])),*];
        }
    };
}

/// A stage's table: (WGSL name, binding, the defines of which one must be present — none:
/// always), in binding order.
pub type Table = &'static [(&'static str, u32, &'static [&'static str])];

/// Whether a binding that needs one of `need` (empty: none) is in a stage composed with
/// `defines`.
pub fn present(need: &[&str], defines: &[&str]) -> bool {
    need.is_empty() || need.iter().any(|n| defines.contains(n))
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
        u = 0, params = 1, est_params = 2, states = 3, filters = 4 [kf ekf], smos = 5 [smo], mekfs = 6 [mekf],
        accs = 7, trace = 8,
    }
}

stage_bindings! {
    /// `run.wgsl`.
    run(attmc_shaders::RUN) {
        lu = 0, params = 1, states = 2, filters = 3 [kf ekf], smos = 4 [smo], mekfs = 5 [mekf], accs = 6, ru = 7,
        metrics = 8, work = 9 [mekf],
    }
}

stage_bindings! {
    /// `metrics.wgsl`.
    metrics(attmc_shaders::METRICS) { r = 0, metrics = 1, excluded = 2, windows = 3, partials = 4, hist = 5, octaves = 6 }
}

/// Every stage's table.
pub const ALL: &[(attmc_shaders::Stage, Table)] = &[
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
    /// names at the same bindings, all in group 0, nothing left out, in both precisions, for
    /// the full pipeline and each estimator alone.
    #[test]
    fn host_binding_tables_equal_naga_reflection() {
        let mut variants: Vec<Vec<&str>> = vec![attmc_shaders::FULL.to_vec()];
        variants.extend(["kf", "ekf", "mekf", "smo"].map(|e| vec![e]));
        for stage in STAGES {
            let (_, table) = ALL
                .iter()
                .find(|(s, _)| s.name == stage.name)
                .unwrap_or_else(|| panic!("stage {} has no host binding table", stage.name));
            for d in &variants {
                for p in [Precision::F32, Precision::F64] {
                    let v = attmc_shaders::validate_with(stage, p, d).unwrap();
                    let want: Vec<(String, u32, u32)> = table
                        .iter()
                        .filter(|(_, _, need)| present(need, d))
                        .map(|(n, b, _)| (n.to_string(), 0, *b))
                        .collect();
                    assert_eq!(v.bindings(), want, "{} ({p}, {d:?})", stage.name);
                }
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
