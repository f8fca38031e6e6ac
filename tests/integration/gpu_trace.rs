//! Full per-step traces of selected runs on the GPU (`attmc run --trace-runs`): against the
//! reference's trace of the same run, and bit-identical whatever runs beside them, the chunk
//! length and the workgroup size.

use crate::gpu_pipeline::{F32_EST, F32_EST_RATE, F64_EST};
use crate::gpu_truth::{
    F32_ATT, F32_BIAS, F32_GYRO, F32_RATE, F32_STR, F32_TORQUE_NM, F64_ATT, F64_BIAS, F64_GYRO, F64_RATE,
    F64_STR, F64_TORQUE_NM,
};
use attmc::campaign::{Backend, Campaign};
use attmc::gpu::Dispatch;
use attmc::gpu::GpuOptions;
use attmc::gpu::{PIPELINE_TRACE_WIDTH, run_pipeline};
use attmc::output::trace::{RunTrace, TraceStep};
use attmc::scenario::Scenario;
use attmc_reference::quaternion::Quat;
use attmc_shaders::Precision;
use attmc_tests::gpu_or_skip;

const SEED: u64 = 404;
/// The traced run (its random streams are run 4's).
const RUN: u32 = 4;

fn campaign(backend: Backend, precision: Precision) -> Campaign {
    let mut s = Scenario::load("thesis-case1").unwrap();
    s.duration_s = 60.0;
    let mut c = Campaign::new(s, 8);
    c.seed = SEED;
    c.backend = backend;
    c.precision = precision;
    c
}

/// Largest |a − b| per column group over two traces of one run: [truth attitude (q_BI,
/// q_BL), truth rate (ω_BI, ω_BL), gyro samples, star-tracker samples, gyro bias, control
/// torque, estimator attitudes (q_BI), estimator rates]. Panics where a sample or an estimate
/// is present in one and not the other.
fn worst(a: &RunTrace, b: &RunTrace) -> [f64; 8] {
    assert_eq!(a.steps.len(), b.steps.len());
    let mut w = [0.0f64; 8];
    let mut q = |k: usize, x: &Quat, y: &Quat| {
        // Compared in canonical sign, as written.
        let (x, y) = (x.canonical(), y.canonical());
        (0..4).for_each(|i| w[k] = w[k].max((x.0[i] - y.0[i]).abs()));
    };
    for (s, r) in a.steps.iter().zip(&b.steps) {
        assert_eq!((s.step, s.t_s), (r.step, r.t_s));
        q(0, &s.q_bi, &r.q_bi);
        q(0, &s.q_bl, &r.q_bl);
        for h in 0..3 {
            assert_eq!(s.heads[h].is_some(), r.heads[h].is_some(), "step {} head {h}", s.step);
            if let (Some(x), Some(y)) = (s.heads[h], r.heads[h]) {
                q(3, &x, &y);
            }
        }
        for e in 0..4 {
            assert_eq!(s.estimates[e].is_some(), r.estimates[e].is_some(), "step {} estimator {e}", s.step);
            if let (Some((x, _)), Some((y, _))) = (s.estimates[e], r.estimates[e]) {
                q(6, &x, &y);
            }
        }
    }
    let amax = |x: attmc_reference::nalgebra::Vector3<f64>| x.amax();
    for (s, r) in a.steps.iter().zip(&b.steps) {
        w[1] = w[1].max(amax(s.w_bi - r.w_bi)).max(amax(s.w_bl - r.w_bl));
        assert_eq!(s.gyro.is_some(), r.gyro.is_some(), "step {} gyro", s.step);
        if let (Some(x), Some(y)) = (s.gyro, r.gyro) {
            w[2] = w[2].max(amax(x - y));
        }
        w[4] = w[4].max(amax(s.gyro_bias - r.gyro_bias));
        w[5] = w[5].max(amax(s.control_nm - r.control_nm));
        for e in 0..4 {
            if let (Some((_, x)), Some((_, y))) = (s.estimates[e], r.estimates[e]) {
                w[7] = w[7].max(amax(x - y));
            }
        }
    }
    w
}

/// The GPU trace of a run (f64 and f32) against the reference's, column group by column group,
/// with the truth stage's and the pipeline's own parity tolerances (gpu_truth.rs,
/// gpu_pipeline.rs): the trace is those stages' state, only decoded on the host.
#[test]
fn a_gpu_trace_matches_the_reference_trace() {
    let Some(gpu) = gpu_or_skip("a_gpu_trace_matches_the_reference_trace") else { return };
    let reference = campaign(Backend::Cpu, Precision::F64).trace(None, RUN).unwrap();
    assert_eq!(reference.steps.len(), 600);
    for (precision, tol) in [
        (Precision::F64, [F64_ATT, F64_RATE, F64_GYRO, F64_STR, F64_BIAS, F64_TORQUE_NM, F64_EST, F64_EST]),
        (
            Precision::F32,
            [F32_ATT, F32_RATE, F32_GYRO, F32_STR, F32_BIAS, F32_TORQUE_NM, F32_EST, F32_EST_RATE],
        ),
    ] {
        let g = campaign(Backend::Gpu, precision).trace(Some(gpu), RUN).unwrap();
        assert_eq!(g.precision, precision);
        let w = worst(&g, &reference);
        let shown: Vec<String> = w.iter().map(|x| format!("{x:.1e}")).collect();
        eprintln!("{precision:?} trace |Δ| (q, ω, gyro, str, bias, u, est q, est ω): {}", shown.join(" "));
        for k in 0..8 {
            assert!(w[k] < tol[k], "group {k}: {:e} ≥ {:e}", w[k], tol[k]);
        }
    }
}

fn bits(t: &RunTrace) -> String {
    format!("{:?}", t.steps)
}

/// Run 4's f64 trace alone (the way `--trace-runs` makes it) equals run 4's inside a batch of 8,
/// and with a 7-step chunk and workgroups of 16, bit for bit.
#[test]
fn a_gpu_trace_does_not_depend_on_the_runs_beside_it_the_chunk_or_the_workgroup_size() {
    let Some(gpu) =
        gpu_or_skip("a_gpu_trace_does_not_depend_on_the_runs_beside_it_the_chunk_or_the_workgroup_size")
    else {
        return;
    };
    let c = campaign(Backend::Gpu, Precision::F64);
    let alone = c.trace(Some(gpu), RUN).unwrap();
    let mut cut = c.clone();
    cut.gpu_options = GpuOptions { chunk: 7, workgroup_size: 16, ..GpuOptions::default() };
    assert_eq!(bits(&cut.trace(Some(gpu), RUN).unwrap()), bits(&alone), "chunk 7, workgroup 16");
    let params: Vec<_> = (0..8).map(|r| c.scenario.instance(SEED, r).unwrap().0).collect();
    let batch =
        run_pipeline::<f64>(gpu, &params, SEED, 0, Dispatch::new(600, 250), true, attmc::gpu::Variant::FULL)
            .unwrap();
    let per = 600 * PIPELINE_TRACE_WIDTH;
    let inside = RunTrace {
        run: RUN,
        precision: Precision::F64,
        steps: batch.trace[RUN as usize * per..(RUN as usize + 1) * per]
            .chunks(PIPELINE_TRACE_WIDTH)
            .enumerate()
            .map(|(j, rec)| TraceStep::from_pipeline_record(&params[RUN as usize], j as u32 + 1, rec))
            .collect(),
    };
    assert_eq!(bits(&inside), bits(&alone), "run {RUN} inside a batch of 8");
}
