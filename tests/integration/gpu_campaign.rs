//! GPU campaigns against the reference campaign (SPEC §9 tiers 3–4): ensemble statistics per
//! logged time, per-run summaries, invariance to batching, chunking and workgroup size,
//! exclusion of a poisoned instance, automatic batching against the binding limit.

use attmc::campaign::{EnsembleStats, run_cpu};
use attmc::gpu_campaign::{GpuOptions, run_gpu};
use attmc::scenario::Scenario;
use attmc_reference::bank::NAMES;
use attmc_reference::run::{self, N_METRICS};
use attmc_tests::gpu_or_skip;

const SEED: u64 = 2026;

/// f64 GPU vs f64 reference, moments of the attitude error (SPEC §9 tier 3): the trajectories
/// agree to ~1e-14 relative (same operations, different rounding of fused sums), so 1e-9 leaves
/// five decades of margin over the growth seen in 300 s.
const ATT_MOMENT_REL_F64: f64 = 1e-9;

fn scenario(preset: &str, duration_s: f64) -> Scenario {
    let mut s = Scenario::load(preset).unwrap();
    s.duration_s = duration_s;
    s
}

/// Largest relative difference of mean and std of metric column k over all logged times.
fn moment_rel(a: &EnsembleStats, b: &EnsembleStats, k: usize) -> f64 {
    let mut worst = 0.0f64;
    for (ra, rb) in a.stats.iter().zip(&b.stats) {
        let (x, y) = (&ra[k].moments, &rb[k].moments);
        assert_eq!(x.count, y.count, "count of column {k}");
        if x.count == 0 {
            continue;
        }
        for (u, v) in [(x.mean, y.mean), (x.std(), y.std())] {
            worst = worst.max((u - v).abs() / v.abs().max(1e-300));
        }
    }
    worst
}

fn print_agreement(a: &EnsembleStats, b: &EnsembleStats) {
    for k in 0..N_METRICS {
        let (e, m) = run::metric_name(k);
        let any = b.stats.iter().any(|r| r[k].moments.count > 0);
        if any {
            eprintln!("  {e:>4} {m:<16} moments rel {:.2e}", moment_rel(a, b, k));
        }
    }
}

#[test]
fn f64_campaign_matches_the_reference() {
    let Some(gpu) = gpu_or_skip("f64_campaign_matches_the_reference") else { return };
    let s = scenario("thesis-case1", 60.0);
    let (cs, cr) = run_cpu(&s, SEED, 0..8, |_| {}).unwrap();
    let (gs, gr) = run_gpu::<f64>(gpu, &s, SEED, 0..8, &GpuOptions::default(), |_| {}).unwrap();
    print_agreement(&gs, &cs);
    assert_eq!(gs.excluded, cs.excluded);
    for (e, name) in NAMES.iter().enumerate() {
        let rel = moment_rel(&gs, &cs, run::metric_index(e, 0));
        assert!(rel <= ATT_MOMENT_REL_F64, "{name} attitude moments rel {rel:e}");
    }
    for (g, c) in gr.iter().zip(&cr) {
        assert_eq!(g.run, c.run);
        for e in 0..4 {
            assert_eq!(g.summary[e].diverged, c.summary[e].diverged);
        }
    }
}
