//! The truth-and-sensors stage on the GPU against the reference (SPEC §9 tiers 2–4).

use attmc::gpu::{Dispatch, TRACE_WIDTH, TruthRun, run_truth};
use attmc::scenario::Scenario;
use attmc_reference::params::InstanceParams;
use attmc_reference::truth::{self, RunStreams};
use attmc_tests::gpu_or_skip;

const SEED: u64 = 31;
const STEPS: u32 = 3000;

fn instances(preset: &str, n: u32) -> Vec<InstanceParams> {
    let s = Scenario::load(preset).unwrap();
    (0..n).map(|r| s.instance(SEED, r).unwrap().0).collect()
}

/// Reference trace in the GPU's layout.
fn reference_trace(params: &[InstanceParams], steps: u32) -> Vec<f64> {
    let mut out = vec![0.0; params.len() * steps as usize * TRACE_WIDTH];
    for (i, p) in params.iter().enumerate() {
        let rng = RunStreams::new(SEED, i as u32);
        let mut s = truth::initial_state(p);
        for j in 0..steps as usize {
            let u = truth::control_torque(p, &s, None);
            let m = truth::step(p, &mut s, &u, &rng);
            out[(i * steps as usize + j) * TRACE_WIDTH..][..TRACE_WIDTH]
                .copy_from_slice(&attmc::output::trace::truth_record(&s, &u, &m));
        }
    }
    out
}

/// Largest |gpu − ref| per trace column group: (attitude, rate, gyro, star tracker, gyro bias,
/// control torque), and whether every validity flag agrees.
fn compare(gpu: &TruthRun, reference: &[f64]) -> ([f64; 6], bool) {
    let mut worst = [0.0f64; 6];
    let mut flags = true;
    for (rec_g, rec_r) in gpu.trace.chunks(TRACE_WIDTH).zip(reference.chunks(TRACE_WIDTH)) {
        for k in 0..TRACE_WIDTH {
            let d = (rec_g[k] - rec_r[k]).abs();
            let group = match k {
                0..=3 => 0,
                4..=6 => 1,
                7..=10 => 2,
                11..=25 => 3,
                26..=28 => 4,
                _ => 5,
            };
            if k == 7 || ((11..26).contains(&k) && (k - 11) % 5 == 0) {
                flags &= rec_g[k] == rec_r[k];
            } else {
                worst[group] = worst[group].max(d);
            }
        }
    }
    (worst, flags)
}

/// f64 shaders vs the f64 reference over 300 s: the same operations in the same order. On
/// lavapipe the states agree bit for bit (measured: 0) and the gyro/star-tracker outputs within
/// 6e-16; a driver that fuses multiply-adds (allowed by WGSL) perturbs each step by ~1e-16,
/// which the closed loop keeps bounded: quaternion components within 1e-12.
pub(crate) const F64_ATT: f64 = 1e-12;
/// Rates (rad/s, up to 0.35) within 1e-13.
pub(crate) const F64_RATE: f64 = 1e-13;
/// Gyro samples (rad/s): the mean rate divides an attitude change by 0.1 s, so a 1e-13
/// quaternion difference becomes 2e-12 rad/s.
pub(crate) const F64_GYRO: f64 = 2e-12;
/// Star-tracker quaternion components: as the attitude.
pub(crate) const F64_STR: f64 = 1e-12;
/// Gyro bias (rad/s, ~5e-7): a random walk of the same draws with the same operations,
/// measured 0 on lavapipe; fused multiply-adds in the normal draws would perturb each sample by
/// ~1e-16 relative, under 1e-19 rad/s over 3000 samples.
pub(crate) const F64_BIAS: f64 = 1e-18;
/// Control torque (N·m): the PD law on the attitude and rate above, measured 0 on lavapipe;
/// with the thesis gains (Kp ≤ 105 N·m, Kd ≤ 1470 N·m·s) Kp·F64_ATT + Kd·F64_RATE = 2.5e-10.
pub(crate) const F64_TORQUE_NM: f64 = 4e-10;

#[test]
fn truth_stage_f64_matches_the_reference() {
    let Some(gpu) = gpu_or_skip("truth_stage_f64_matches_the_reference") else { return };
    assert!(gpu.report.shader_f64, "{} lacks SHADER_F64", gpu.report.name);
    for preset in ["thesis-case1", "thesis-case2"] {
        let params = instances(preset, 6);
        let g = run_truth::<f64>(gpu, &params, SEED, 0, Dispatch::new(STEPS, 1000), true).unwrap();
        let r = reference_trace(&params, STEPS);
        let (worst, flags) = compare(&g, &r);
        eprintln!(
            "{preset} f64: |Δq| {:e}, |Δω| {:e}, |Δgyro| {:e}, |Δq_str| {:e}, |Δbias| {:e}, |Δu| {:e}",
            worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
        );
        assert!(flags, "sample availability differs");
        assert!(
            worst[0] < F64_ATT && worst[1] < F64_RATE && worst[2] < F64_GYRO && worst[3] < F64_STR,
            "{worst:?}"
        );
        assert!(worst[4] < F64_BIAS && worst[5] < F64_TORQUE_NM, "{worst:?}");
    }
}

/// f32 over 300 s: one step's rounding is ~6e-8 relative, kept out of the attitude by the
/// compensated pair (quaternion::add_compensated); the closed loop damps what remains (time
/// constant ~30 s). Measured on lavapipe (cases 1 and 2): |Δq| 1.6e-7, |Δω| 4.5e-8 rad/s,
/// |Δgyro| 9.5e-8 rad/s, |Δq_str| 1.6e-7, |Δbias| 1.9e-12 rad/s, |Δu| 8.8e-5 N·m. Bounds: about
/// 3× those.
pub(crate) const F32_ATT: f64 = 5e-7;
/// Rates, rad/s.
pub(crate) const F32_RATE: f64 = 1.5e-7;
/// Gyro samples, rad/s: the mean rate from the difference of two compensated attitudes
/// (quaternion::relative_rotation), over 0.1 s.
pub(crate) const F32_GYRO: f64 = 3e-7;
/// Star-tracker quaternions: the attitude through the Dot2 mount product, rounded once.
pub(crate) const F32_STR: f64 = 5e-7;
/// Gyro bias, rad/s: f32 rounding of a ~5e-7 rad/s random walk over 3000 samples.
pub(crate) const F32_BIAS: f64 = 6e-12;
/// Control torque, N·m: the PD law on the f32 attitude and rate (Kp ≤ 105 N·m, Kd ≤ 1470 N·m·s
/// with the thesis gains).
pub(crate) const F32_TORQUE_NM: f64 = 3e-4;

#[test]
fn truth_stage_f32_matches_the_reference() {
    let Some(gpu) = gpu_or_skip("truth_stage_f32_matches_the_reference") else { return };
    for preset in ["thesis-case1", "thesis-case2"] {
        let params = instances(preset, 6);
        let g = run_truth::<f32>(gpu, &params, SEED, 0, Dispatch::new(STEPS, 1000), true).unwrap();
        let r = reference_trace(&params, STEPS);
        let (worst, flags) = compare(&g, &r);
        eprintln!(
            "{preset} f32: |Δq| {:e}, |Δω| {:e}, |Δgyro| {:e}, |Δq_str| {:e}, |Δbias| {:e}, |Δu| {:e}",
            worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
        );
        assert!(flags, "sample availability differs");
        assert!(
            worst[0] < F32_ATT && worst[1] < F32_RATE && worst[2] < F32_GYRO && worst[3] < F32_STR,
            "{worst:?}"
        );
        assert!(worst[4] < F32_BIAS && worst[5] < F32_TORQUE_NM, "{worst:?}");
    }
}

#[test]
fn truth_stage_is_bit_identical_across_chunk_length_workgroup_size_and_batch() {
    let Some(gpu) = gpu_or_skip("truth_stage_is_bit_identical_across_chunk_length_workgroup_size_and_batch")
    else {
        return;
    };
    let params = instances("thesis-case2", 8);
    let a = run_truth::<f32>(gpu, &params, SEED, 0, Dispatch::new(600, 600), false).unwrap();
    let b = run_truth::<f32>(gpu, &params, SEED, 0, Dispatch::new(600, 37), false).unwrap();
    assert_eq!(format!("{:?}", a.states), format!("{:?}", b.states), "chunk length changed the result");
    // Workgroup size 16 instead of 64.
    let d16 = Dispatch { steps: 600, chunk: 600, workgroup_size: 16 };
    let c = run_truth::<f32>(gpu, &params, SEED, 0, d16, false).unwrap();
    assert_eq!(format!("{:?}", a.states), format!("{:?}", c.states), "workgroup size changed the result");
    // Run 5 alone (run_base 5) equals run 5 inside the batch.
    let alone = run_truth::<f32>(gpu, &params[5..6], SEED, 5, Dispatch::new(600, 600), false).unwrap();
    assert_eq!(format!("{:?}", alone.states[0]), format!("{:?}", a.states[5]));
}
