//! GPU campaigns against the reference campaign (SPEC §9 tiers 3–4): ensemble statistics per
//! logged time for thesis cases 1–3 in f64 and f32, per-run results invariant to batching,
//! chunking and workgroup size, a poisoned instance excluded without touching the others, and
//! automatic batching against the binding limit.

use attmc::campaign::{EnsembleStats, Instance, RunRecord};
use attmc::gpu::{GpuOptions, run_gpu_instances};
use attmc::scenario::Scenario;
use attmc::validate::compare;
use attmc_reference::bank::MEKF;
use attmc_shaders::Precision;
use attmc_tests::gpu_or_skip;
use attmc_tests::{run_cpu, run_gpu};

const SEED: u64 = 2026;

/// Campaign statistics that are accumulated in the same run order from the same per-run values
/// agree exactly; merges of differently cut batches agree to Chan's rounding.
const STATS_REL_INVARIANCE: f64 = 1e-12;

fn scenario(preset: &str, duration_s: f64) -> Scenario {
    let mut s = Scenario::load(preset).unwrap();
    s.duration_s = duration_s;
    s
}

/// Bit patterns of everything a run record holds (NaN-safe equality).
fn record_bits(r: &RunRecord) -> Vec<u64> {
    let paths: Vec<String> = r.draws.iter().map(|(p, _)| p.clone()).collect();
    r.to_row(&paths, attmc_reference::bank::EstimatorSet::ALL).into_iter().map(f64::to_bits).collect()
}

/// Largest relative difference of count, mean, std, min and max over every statistic.
fn stats_rel(a: &EnsembleStats, b: &EnsembleStats) -> f64 {
    assert_eq!(a.excluded, b.excluded);
    assert_eq!(a.runs, b.runs);
    let mut worst = 0.0f64;
    for (ra, rb) in a.stats.iter().zip(&b.stats) {
        for (x, y) in ra.iter().zip(rb) {
            assert_eq!(x.moments.count, y.moments.count);
            assert_eq!(x.hist, y.hist);
            for (u, v) in [
                (x.moments.mean, y.moments.mean),
                (x.moments.min, y.moments.min),
                (x.moments.max, y.moments.max),
            ] {
                if u != v {
                    worst = worst.max((u - v).abs() / v.abs().max(u.abs()));
                }
            }
            // The std on the scale of the RMS: the spread of a value nearly the same in every
            // run (a filter's σ) is a difference of nearly equal numbers.
            let (u, v) = (x.moments.std(), y.moments.std());
            if u != v {
                worst = worst.max((u - v).abs() / x.moments.rms().max(y.moments.rms()));
            }
        }
    }
    worst
}

/// Tier 3: thesis cases 1–3, 128 runs of 300 s, every statistic at every logged time, GPU f64
/// and f32 against the f64 reference with the tolerances of `attmc validate`.
#[test]
fn thesis_cases_gpu_vs_reference() {
    let Some(gpu) = gpu_or_skip("thesis_cases_gpu_vs_reference") else { return };
    let mut failures = Vec::new();
    for case in ["thesis-case1", "thesis-case2", "thesis-case3"] {
        let s = scenario(case, 300.0);
        let (cs, _) = run_cpu(&s, SEED, 0..128, |_| {}).unwrap();
        for precision in [Precision::F64, Precision::F32] {
            let o = GpuOptions::default();
            let (gs, _) = match precision {
                Precision::F64 => run_gpu::<f64>(gpu, &s, SEED, 0..128, &o, |_| {}).unwrap(),
                Precision::F32 => run_gpu::<f32>(gpu, &s, SEED, 0..128, &o, |_| {}).unwrap(),
            };
            if gs.excluded != cs.excluded {
                failures.push(format!("{case} {precision}: diverged {:?} vs {:?}", gs.excluded, cs.excluded));
            }
            for a in compare(&gs, &cs, precision, None) {
                eprintln!(
                    "{case} {precision} {:>4} {:<16} mean rel {:.2e} std rel {:.2e} (tol {:.0e})",
                    a.estimator, a.metric, a.mean_rel, a.std_rel, a.tolerance
                );
                if !a.ok() {
                    failures.push(format!("{case} {precision} {} {}: {a:?}", a.estimator, a.metric));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Tier 3 over an hour: the f32 MEKF alone, thesis cases 1 and 3 (case 3: misalignments of
/// 212″), 16 runs × 3600 s, against the reference with `attmc validate`'s f32 tolerances, every
/// mean and every spread. The hour is where f32 rounding accumulates in the weakly observable
/// misalignment combinations, and every run of a case has the same truth trajectory, so a
/// rounding that stays put is common to the runs: with P a plain f32 matrix the 27-state NEES
/// mean is off by up to 1.9; with the star tracker's q_S0←B ⊗ q_BI and its prediction plain
/// f32 products and its small rotations composed as plain quaternions, the NEES spread differs
/// by 2.7e-2 (case 1) and 5.2e-2 (case 3), against `MEKF_NEES_REL_F32`'s 1.2e-2 (measured
/// 3.9e-3 and 3.3e-3 as the code is).
#[test]
fn an_hour_of_the_f32_mekf_agrees_with_the_reference() {
    let Some(gpu) = gpu_or_skip("an_hour_of_the_f32_mekf_agrees_with_the_reference") else { return };
    let mut failures = Vec::new();
    for case in ["thesis-case1", "thesis-case3"] {
        let mut s = scenario(case, 3600.0);
        s.estimators.run = vec![attmc::scenario::EstimatorName::Mekf];
        // 16 runs, as the tolerances were measured (one GPU dispatch holds them all).
        let (cs, _) = run_cpu(&s, SEED, 0..16, |_| {}).unwrap();
        let (gs, _) = run_gpu::<f32>(gpu, &s, SEED, 0..16, &GpuOptions::default(), |_| {}).unwrap();
        assert_eq!(gs.excluded, cs.excluded);
        let rows = compare(&gs, &cs, Precision::F32, None);
        assert!(
            rows.iter().any(|a| a.estimator == "mekf" && a.metric == "nees"),
            "the 27-state NEES is compared"
        );
        for a in rows {
            eprintln!(
                "{case}, 16 x 3600 s, f32 {:>4} {:<20} mean rel {:.2e} std rel {:.2e} (tol {:.0e})",
                a.estimator, a.metric, a.mean_rel, a.std_rel, a.tolerance
            );
            if !a.counts_equal || a.mean_rel > a.tolerance || a.std_rel > a.tolerance {
                failures.push(format!("{case} {} {}: {a:?}", a.estimator, a.metric));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Tier 4: batch size, steps per dispatch and workgroup size (all three stages) change neither a
/// run's record (bit for bit) nor the statistics beyond Chan's rounding (batches of 5 runs are
/// smaller than a reduction block); run i alone equals run i inside the campaign. The other
/// workgroup size is one more uncached llvmpipe compile of each stage (~3 min on CI).
#[test]
fn runs_do_not_depend_on_how_the_campaign_is_cut() {
    let Some(gpu) = gpu_or_skip("runs_do_not_depend_on_how_the_campaign_is_cut") else { return };
    let s = scenario("thesis-case2", 60.0);
    let base = run_gpu::<f64>(gpu, &s, SEED, 0..12, &GpuOptions::default(), |_| {}).unwrap();
    let cut = GpuOptions { chunk: 3, max_batch: 5, workgroup_size: 16, ..GpuOptions::default() };
    let other = run_gpu::<f64>(gpu, &s, SEED, 0..12, &cut, |_| {}).unwrap();
    for (a, b) in base.1.iter().zip(&other.1) {
        assert_eq!(record_bits(a), record_bits(b), "run {}", a.run);
    }
    let rel = stats_rel(&base.0, &other.0);
    assert!(rel <= STATS_REL_INVARIANCE, "stats rel {rel:e}");
    let alone = run_gpu::<f64>(gpu, &s, SEED, 7..8, &GpuOptions::default(), |_| {}).unwrap();
    assert_eq!(record_bits(&alone.1[0]), record_bits(&base.1[7]));
}

/// A campaign larger than one storage binding (forced to two reduction blocks of the largest
/// per-instance buffer) runs in batches of whole blocks and gives the same records and, since
/// the blocks are the same, bit-identical statistics.
#[test]
fn a_campaign_larger_than_a_binding_batches_automatically() {
    use attmc::gpu::{REDUCE_BLOCK, batch_size, largest_per_instance};
    let Some(gpu) = gpu_or_skip("a_campaign_larger_than_a_binding_batches_automatically") else { return };
    let s = scenario("thesis-case1", 30.0);
    let set = attmc::campaign::settings(&s);
    let whole = run_gpu::<f32>(gpu, &s, SEED, 0..300, &GpuOptions::default(), |_| {}).unwrap();
    let limit = 2 * u64::from(REDUCE_BLOCK) * largest_per_instance::<f32>(&set) + 100;
    let o = GpuOptions { binding_limit_bytes: Some(limit), ..GpuOptions::default() };
    assert_eq!(batch_size::<f32>(gpu, &set, &o).unwrap(), 2 * REDUCE_BLOCK);
    let mut batches = Vec::new();
    let cut = run_gpu::<f32>(gpu, &s, SEED, 0..300, &o, |done| batches.push(done)).unwrap();
    assert_eq!(batches, vec![128, 256, 300]);
    assert_eq!(stats_rel(&whole.0, &cut.0), 0.0, "same blocks, same partials, same merge order");
    for (a, b) in whole.1.iter().zip(&cut.1) {
        assert_eq!(record_bits(a), record_bits(b), "run {}", a.run);
    }
}

/// A poisoned instance (NaN misalignment random-walk density in its MEKF) is flagged diverged
/// for that estimator only and left out of its statistics; every other run is bit-identical to
/// the campaign without it, and so are the statistics.
#[test]
fn a_poisoned_instance_is_excluded_and_touches_nothing_else() {
    let Some(gpu) = gpu_or_skip("a_poisoned_instance_is_excluded_and_touches_nothing_else") else { return };
    let s = scenario("thesis-case1", 60.0);
    let inst = |r: u32| {
        let (params, draws) = s.instance(SEED, r).unwrap();
        Instance { run: r, group: 0, params, draws }
    };
    let without: Vec<_> = [0, 1, 3, 4].into_iter().map(inst).collect();
    let clean: Vec<_> = (0..5).map(inst).collect();
    let mut all = clean.clone();
    all[2].params.estimators.mekf.q_misalignment = f64::NAN;
    let o = GpuOptions::default();
    let run = |i| run_gpu_instances::<f64>(gpu, &s, SEED, i, 1, &o, |_| {}).unwrap();
    let ((cs, _), (_, clean_r), (ps, pr)) = (run(without), run(clean), run(all));
    let (cs, ps) = (&cs[0], &ps[0]);
    let poisoned = &pr[2];
    assert_eq!(poisoned.run, 2);
    assert!(poisoned.summary[MEKF].diverged, "the NaN MEKF is flagged");
    assert!(!clean_r[2].summary[MEKF].diverged, "the clean MEKF is not");
    for e in 0..4 {
        if e != MEKF {
            assert_eq!(poisoned.summary[e].diverged, clean_r[2].summary[e].diverged, "estimator {e}");
        }
    }
    for (a, b) in pr.iter().zip(&clean_r).filter(|(a, _)| a.run != 2) {
        assert_eq!(record_bits(a), record_bits(b), "run {}", a.run);
    }
    assert_eq!(ps.excluded[MEKF], cs.excluded[MEKF] + 1);
    // MEKF columns: the poisoned run is left out, so they equal the clean campaign's (the
    // clean campaign is two batches, runs 0–1 and 3–4, so its moments are a Chan merge where
    // the poisoned one folds 0, 1, 3, 4 in one block: equal to rounding).
    for (ra, rb) in ps.stats.iter().zip(&cs.stats) {
        for k in [6, 7, 8, 12, 13, 14, 15, 16] {
            let (a, b) = (&ra[k], &rb[k]);
            assert_eq!(
                (a.moments.count, a.moments.min, a.moments.max),
                (b.moments.count, b.moments.min, b.moments.max)
            );
            assert_eq!(a.hist, b.hist, "MEKF column {k}");
            for (u, v) in [
                (a.moments.mean, b.moments.mean),
                (a.moments.m2, b.moments.m2),
                (a.moments.sum_sq, b.moments.sum_sq),
            ] {
                assert!((u - v).abs() <= STATS_REL_INVARIANCE * v.abs(), "MEKF column {k}: {u} vs {v}");
            }
        }
    }
}

/// `auto` with the adapter at hand: a hardware adapter is always taken; a software one only
/// for an f32 campaign above the measured break-even (attmc::backend::Workload), never in f64.
/// Nothing is dispatched: only the engine chosen is checked.
#[test]
fn gpu_auto_takes_a_software_adapter_only_for_a_large_f32_campaign() {
    let Some(gpu) = gpu_or_skip("gpu_auto_takes_a_software_adapter_only_for_a_large_f32_campaign") else {
        return;
    };
    let chosen = |runs: u32, precision: Precision| {
        let mut c = attmc::Campaign::new(scenario("thesis-case1", 3600.0), runs);
        c.backend = attmc::Backend::Auto;
        c.precision = precision;
        let mut owned = None;
        c.engine(Some(gpu), &mut owned).unwrap().backend()
    };
    let software = gpu.report.is_software();
    let small = if software { attmc::Backend::Cpu } else { attmc::Backend::Gpu };
    assert_eq!(chosen(1, Precision::F32), small);
    assert_eq!(chosen(1, Precision::F64), small);
    // 100 000 runs × 36 000 steps: 3.6e9 instance-steps, above the break-even on up to ~270 cores.
    assert_eq!(chosen(100_000, Precision::F32), attmc::Backend::Gpu);
    assert_eq!(chosen(100_000, Precision::F64), small);
}

/// The `metrics` stage's quantile sketch equals the reference's for the same values, bucket
/// for bucket, over the whole range of each precision: values from 1e-37 (f32) or 1e-300 (f64) to
/// 1e38 or 1e300, zeros, a sign change in one row, NaN and ±∞ left out, 200 runs (4 blocks).
#[test]
fn the_metrics_stage_sketches_every_finite_value_as_the_reference_does() {
    use attmc_reference::metrics::MetricStats;
    use attmc_reference::run::N_METRICS;
    let Some(gpu) = gpu_or_skip("the_metrics_stage_sketches_every_finite_value_as_the_reference_does") else {
        return;
    };
    let n = 200;
    let rows = 2 * N_METRICS;
    for (precision, lo, hi) in [(Precision::F32, -37.0, 38.0), (Precision::F64, -300.0, 300.0)] {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = Vec::with_capacity(rows * n);
        for row in 0..rows {
            for i in 0..n {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let u = (x >> 11) as f64 / (1u64 << 53) as f64;
                // Each row spans a part of the range; row 0 the whole of it.
                let (a, b) = if row == 0 { (lo, hi) } else { (lo + (hi - lo) * u * 0.9, hi) };
                let mut v = 10f64.powf(a + (b - a) * u);
                match (row, i % 50) {
                    (_, 7) => v = 0.0,
                    (_, 11) => v = f64::NAN,
                    (_, 13) => v = f64::INFINITY,
                    (3, 17) => v = -v,
                    // Signed per-axis errors: odd rows hold both signs.
                    (r, k) if r % 2 == 1 && k % 3 == 0 => v = -v,
                    _ => {}
                }
                values.push(v);
            }
        }
        let (got, widen): (attmc::campaign::EnsembleStats, fn(f64) -> f64) = match precision {
            Precision::F32 => {
                (attmc::gpu::reduce_values::<f32>(gpu, &values, n).unwrap(), |v| f64::from(v as f32))
            }
            Precision::F64 => (attmc::gpu::reduce_values::<f64>(gpu, &values, n).unwrap(), |v| v),
        };
        for row in 0..rows {
            let mut want = MetricStats::default();
            values[row * n..(row + 1) * n].iter().for_each(|&v| want.push(widen(v)));
            let g = &got.stats[row / N_METRICS][row % N_METRICS];
            assert_eq!(g.moments.count, want.moments.count, "{precision} row {row}");
            assert_eq!(
                (g.moments.min, g.moments.max),
                (want.moments.min, want.moments.max),
                "{precision} row {row}"
            );
            assert_eq!(g.hist, want.hist, "{precision} row {row}");
        }
    }
}
