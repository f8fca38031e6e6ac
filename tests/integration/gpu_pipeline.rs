//! Truth, sensors and the four estimators on the GPU against the reference bank (SPEC §9 tier 2).

use attmc::gpu::Dispatch;
use attmc::gpu::{PIPELINE_TRACE_WIDTH, run_pipeline};
use attmc::scenario::Scenario;
use attmc_reference::bank::Bank;
use attmc_reference::estimator::StepInputs;
use attmc_reference::params::InstanceParams;
use attmc_reference::truth::{self, RunStreams};
use attmc_tests::gpu_or_skip;

const SEED: u64 = 8;

fn instances(preset: &str, n: u32) -> Vec<InstanceParams> {
    let s = Scenario::load(preset).unwrap();
    (0..n).map(|r| s.instance(SEED, r).unwrap().0).collect()
}

fn reference_trace(params: &[InstanceParams], steps: u32) -> Vec<f64> {
    let w = PIPELINE_TRACE_WIDTH;
    let mut out = vec![0.0; params.len() * steps as usize * w];
    for (i, p) in params.iter().enumerate() {
        let rng = RunStreams::new(SEED, i as u32);
        let mut s = truth::initial_state(p);
        let mut b = Bank::new(p);
        for j in 0..steps as usize {
            let u = truth::control_torque(p, &s, None);
            let m = truth::step(p, &mut s, &u, &rng);
            let inputs =
                StepInputs { t_s: truth::time_of(p, s.step), control_nm: u, gyro: m.gyro, heads: m.heads };
            b.step(p, &inputs, attmc_reference::bank::EstimatorSet::ALL);
            out[(i * steps as usize + j) * w..][..w]
                .copy_from_slice(&attmc::output::trace::pipeline_record(&b, &s, &u, &m));
        }
    }
    out
}

/// Largest |gpu − ref| of each estimator's attitude and rate: [kf q, kf ω, ekf q, ekf ω, smo q,
/// smo ω, mekf q, mekf ω].
fn worst(gpu: &[f64], reference: &[f64]) -> [f64; 8] {
    use attmc_reference::constants::{
        EST_EKF_X, EST_KF_X, EST_MEKF_ON, EST_MEKF_Q, EST_MEKF_W, EST_SMO_Q, EST_SMO_W,
    };
    let g = |at: u32, n: usize| (at as usize, at as usize + n);
    let groups: [(usize, usize); 8] = [
        g(EST_KF_X, 4),
        g(EST_KF_X + 4, 3),
        g(EST_EKF_X, 4),
        g(EST_EKF_X + 4, 3),
        g(EST_SMO_Q, 4),
        g(EST_SMO_W, 3),
        g(EST_MEKF_Q, 4),
        g(EST_MEKF_W, 3),
    ];
    let on = EST_MEKF_ON as usize;
    let mut out = [0.0f64; 8];
    for (g, r) in gpu.chunks(PIPELINE_TRACE_WIDTH).zip(reference.chunks(PIPELINE_TRACE_WIDTH)) {
        assert_eq!(g[on], r[on], "MEKF initialisation differs");
        for (k, (a, b)) in groups.iter().enumerate() {
            for c in *a..*b {
                out[k] = out[k].max((g[c] - r[c]).abs());
            }
        }
    }
    out
}

/// Largest relative difference of the KF's, EKF's and MEKF's attitude variances per axis
/// (`EST_ATT_VAR`), then of the MEKF's calibration variances (`EST_MEKF_CAL_VAR`), over the
/// larger of the two.
fn worst_var(gpu: &[f64], reference: &[f64]) -> [f64; 4] {
    use attmc_reference::constants::{EST_ATT_VAR, EST_MEKF_CAL_VAR, ESTIMATES_TRACE_WIDTH};
    let (at, cal) = (EST_ATT_VAR as usize, EST_MEKF_CAL_VAR as usize);
    let ranges = [at..at + 3, at + 3..at + 6, at + 6..at + 9, cal..ESTIMATES_TRACE_WIDTH as usize];
    let mut out = [0.0f64; 4];
    for (g, r) in gpu.chunks(PIPELINE_TRACE_WIDTH).zip(reference.chunks(PIPELINE_TRACE_WIDTH)) {
        for (o, range) in out.iter_mut().zip(ranges.clone()) {
            for c in range {
                if g[c] != r[c] {
                    *o = o.max((g[c] - r[c]).abs() / g[c].abs().max(r[c].abs()));
                }
            }
        }
    }
    out
}

/// Largest |gpu − ref| of the MEKF's calibration estimates (`EST_MEKF_CAL`: bias, scale
/// factors, misalignments), each group over its largest reference magnitude in the run.
fn worst_cal(gpu: &[f64], reference: &[f64]) -> [f64; 3] {
    use attmc_reference::constants::EST_MEKF_CAL;
    let at = EST_MEKF_CAL as usize;
    let groups = [at..at + 3, at + 3..at + 6, at + 6..at + 12];
    let mut diff = [0.0f64; 3];
    let mut size = [0.0f64; 3];
    for (g, r) in gpu.chunks(PIPELINE_TRACE_WIDTH).zip(reference.chunks(PIPELINE_TRACE_WIDTH)) {
        for (k, range) in groups.iter().enumerate() {
            for c in range.clone() {
                diff[k] = diff[k].max((g[c] - r[c]).abs());
                size[k] = size[k].max(r[c].abs());
            }
        }
    }
    std::array::from_fn(|k| diff[k] / size[k])
}

/// f64: the estimators repeat the reference's arithmetic with small-matrix inverses written
/// out (adjugate, Gauss–Jordan) where the reference uses nalgebra's, so each update differs by
/// rounding (~1e-16 relative); the filters are contractive, so it stays there. Measured on
/// lavapipe over 60 s: ≤ 1.2e-15 (quaternion components) and 1.4e-16 rad/s; 1e-12 leaves room
/// for drivers that fuse multiply-adds.
pub(crate) const F64_EST: f64 = 1e-12;
/// f32 quaternion components: rounding of 6e-8 per operation through the Kalman gains, the
/// MEKF's attitude and the truth's compensated. Measured on lavapipe over 60 s (cases 1 and 2):
/// ≤ 1.3e-6 (the EKF; the MEKF 1.6e-7); bound about 3× that.
pub(crate) const F32_EST: f64 = 4e-6;
/// f32 rates, rad/s: measured ≤ 9.9e-8 (as above); bound about 3× that.
pub(crate) const F32_EST_RATE: f64 = 3e-7;

/// f64 attitude variances (the trace's `EST_ATT_VAR`), relative: measured on lavapipe over 60 s
/// ≤ 7.3e-15 (the MEKF's P in case 1, the 7-state filters' ≤ 1.7e-15). Another GPU's fused
/// multiply-adds change each operation by an ulp; with the star tracker's products plain (where
/// lavapipe's contraction differed from the reference's order) the MEKF's P differed by
/// 2.2e-13, the size such differences reach, so 1e-12 (4.5× that).
pub(crate) const F64_VAR_REL: f64 = 1e-12;
/// f32 attitude variances, relative: measured ≤ 1.7e-5 (the EKF's in case 2; the MEKF's, a
/// compensated pair, ≤ 2.0e-6); bound about 3× that.
pub(crate) const F32_VAR_REL: f64 = 5e-5;
/// f64 MEKF calibration variances (`EST_MEKF_CAL_VAR`), relative: measured on lavapipe over 60 s
/// ≤ 6.3e-15 (case 1); 2e-12 for fused multiply-adds, as for the attitude's (4.4× the 4.5e-13
/// measured with plain star-tracker products).
pub(crate) const F64_CAL_VAR_REL: f64 = 2e-12;
/// f32 MEKF calibration variances, relative: measured ≤ 2.0e-6 (case 1, 8.0e-7 case 2); about 3×.
pub(crate) const F32_CAL_VAR_REL: f64 = 6e-6;
/// f64 MEKF calibration estimates (bias, scale factors, misalignments), each group relative to
/// its largest magnitude: measured on lavapipe over 60 s ≤ 1.9e-12 (case 1's scale factors);
/// 3e-11 for fused multiply-adds (4.8× the 6.3e-12 measured with plain star-tracker products).
pub(crate) const F64_CAL_REL: f64 = 3e-11;
/// f32 MEKF calibration estimates, likewise: measured ≤ 1.1e-3 (bias, case 2; scale 9.8e-4,
/// case 1); about 3×.
pub(crate) const F32_CAL_REL: f64 = 3.5e-3;

/// `tol` on the quaternion components, `tol_rate` on the rates (rad/s).
fn check(preset: &str, tol: f64, tol_rate: f64, f64_path: bool) {
    let Some(gpu) = gpu_or_skip("gpu pipeline parity") else { return };
    let params = instances(preset, 4);
    let steps = 600;
    let g = if f64_path {
        assert!(gpu.report.shader_f64, "{} lacks SHADER_F64", gpu.report.name);
        run_pipeline::<f64>(gpu, &params, SEED, 0, Dispatch::new(steps, 250), true, attmc::gpu::Variant::FULL)
            .unwrap()
    } else {
        run_pipeline::<f32>(gpu, &params, SEED, 0, Dispatch::new(steps, 250), true, attmc::gpu::Variant::FULL)
            .unwrap()
    };
    let r = reference_trace(&params, steps);
    let w = worst(&g.trace, &r);
    eprintln!(
        "{preset} {}: |Δ| kf {:.1e}/{:.1e} ekf {:.1e}/{:.1e} smo {:.1e}/{:.1e} mekf {:.1e}/{:.1e}",
        if f64_path { "f64" } else { "f32" },
        w[0],
        w[1],
        w[2],
        w[3],
        w[4],
        w[5],
        w[6],
        w[7]
    );
    assert!(w.iter().enumerate().all(|(k, x)| *x < if k % 2 == 0 { tol } else { tol_rate }), "{w:?}");
    let v = worst_var(&g.trace, &r);
    eprintln!(
        "{preset}: variance rel: attitude kf {:.1e} ekf {:.1e} mekf {:.1e}, mekf calibration {:.1e}",
        v[0], v[1], v[2], v[3]
    );
    let tol_var = if f64_path { F64_VAR_REL } else { F32_VAR_REL };
    assert!(v[..3].iter().all(|x| *x < tol_var), "attitude variances {v:?} (tolerance {tol_var:e})");
    let tol_cal_var = if f64_path { F64_CAL_VAR_REL } else { F32_CAL_VAR_REL };
    assert!(v[3] < tol_cal_var, "calibration variances {v:?} (tolerance {tol_cal_var:e})");
    let c = worst_cal(&g.trace, &r);
    eprintln!(
        "{preset}: mekf calibration rel: bias {:.1e} scale {:.1e} misalignment {:.1e}",
        c[0], c[1], c[2]
    );
    let tol_cal = if f64_path { F64_CAL_REL } else { F32_CAL_REL };
    assert!(c.iter().all(|x| *x < tol_cal), "calibration estimates {c:?} (tolerance {tol_cal:e})");
}

#[test]
fn pipeline_f64_matches_the_reference_bank() {
    check("thesis-case1", F64_EST, F64_EST, true);
    check("thesis-case2", F64_EST, F64_EST, true);
}

#[test]
fn pipeline_f32_matches_the_reference_bank() {
    check("thesis-case1", F32_EST, F32_EST_RATE, false);
    check("thesis-case2", F32_EST, F32_EST_RATE, false);
}

#[test]
fn a_poisoned_instance_leaves_the_others_bit_identical() {
    let Some(gpu) = gpu_or_skip("a_poisoned_instance_leaves_the_others_bit_identical") else { return };
    let params = instances("thesis-case1", 4);
    let steps = 80;
    let clean =
        run_pipeline::<f32>(gpu, &params, SEED, 0, Dispatch::new(steps, 80), true, attmc::gpu::Variant::FULL)
            .unwrap();
    let mut poisoned = params.clone();
    poisoned[2].control.kp.x = f64::NAN;
    let dirty = run_pipeline::<f32>(
        gpu,
        &poisoned,
        SEED,
        0,
        Dispatch::new(steps, 80),
        true,
        attmc::gpu::Variant::FULL,
    )
    .unwrap();
    let per = steps as usize * PIPELINE_TRACE_WIDTH;
    for i in [0usize, 1, 3] {
        let a: Vec<u64> = clean.trace[i * per..(i + 1) * per].iter().map(|v| v.to_bits()).collect();
        let b: Vec<u64> = dirty.trace[i * per..(i + 1) * per].iter().map(|v| v.to_bits()).collect();
        assert_eq!(a, b, "instance {i} changed when instance 2 was poisoned");
    }
    // The poisoned instance itself goes non-finite (and would be flagged as diverged).
    assert!(dirty.trace[2 * per..3 * per].iter().any(|v| !v.is_finite()));
}

/// llvmpipe ends an invocation after 65 535 loop iterations in total (docs/gpu.md), silently:
/// the engine caps its dispatches there at `LLVMPIPE_PIPELINE_MAX_STEPS`. One dispatch of
/// twice that many steps, with three heads (more per-head loop iterations than the presets),
/// must equal as many one-step dispatches bit for bit; on other drivers this simply checks
/// that the dispatch length does not change a run.
#[test]
fn twice_the_llvmpipe_step_cap_in_one_dispatch_is_not_cut_short() {
    use attmc::gpu::LLVMPIPE_PIPELINE_MAX_STEPS;
    use attmc::gpu::NO_WINDOW;
    use attmc::gpu::PipelineBatch;
    let Some(gpu) = gpu_or_skip("twice_the_llvmpipe_step_cap_in_one_dispatch_is_not_cut_short") else {
        return;
    };
    let mut s = Scenario::load("thesis-case1").unwrap();
    let third = s.star_tracker.heads[1].clone();
    s.star_tracker.heads.push(third);
    let params: Vec<InstanceParams> = (0..4).map(|r| s.instance(SEED, r).unwrap().0).collect();
    assert_eq!(params[0].star_tracker.n_heads, 3);
    let pipeline = gpu.pipeline_wg(&attmc_shaders::PIPELINE, attmc_shaders::Precision::F32, 64).unwrap();
    // Past the MEKF's initialisation, so every estimator runs its full step.
    let (start, k) = (20, 2 * LLVMPIPE_PIPELINE_MAX_STEPS);
    let run = |len: u32| {
        let b = PipelineBatch::<f32>::new(gpu, &params, 1);
        let mut step = 0;
        while step < start + k {
            let n = if step < start { 1 } else { len };
            b.dispatch(gpu, &pipeline, SEED, 0, step, n, 64, false, NO_WINDOW).unwrap();
            step += n;
        }
        format!("{:?}", b.read_banks(gpu, &params).unwrap())
    };
    assert_eq!(run(k), run(1), "a {k}-step dispatch was cut short");
}
