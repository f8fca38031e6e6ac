// The full per-instance pipeline: truth, sensors and the estimators a campaign runs side by
// side, n_steps steps per dispatch with every state in registers inside the loop (SPEC §2–§4).
// Composed with the defines of the campaign (shaders/src/lib.rs): `kf`, `ekf`, `mekf`, `smo`
// for the estimators run (an estimator left out is not in the kernel, nor its buffer in the
// bind group); what the controller is fed is the constants' `feedback`. In the steady window it folds
// each step into the run's accumulators (run_acc.wgsl); the logged-time metrics are the `run`
// stage's. Twin of cpu-reference/src/bank.rs and the step loop of run.rs `simulate`.
#import truth_step
#import run_acc
#if kf
#import kf
#endif
#if ekf
#import ekf
#endif
#if smo
#import smo
#endif
#if mekf
#import mekf
#endif

// The trace holds PIPELINE_TRACE_WIDTH reals per instance and step (a shared constant): q (4)
// and ω (3) of KF, EKF, SMO and MEKF, the MEKF's initialised flag and the attitude variances
// per axis of KF, EKF and MEKF (ESTIMATES_TRACE_WIDTH
// reals; an estimator not run leaves its reals untouched), then the step's truth record
// (truth_step.wgsl `truth_record`).

@group(0) @binding(0) var<storage, read> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read> est_params: array<EstimatorParamsGpu>;
@group(0) @binding(3) var<storage, read_write> states: array<TruthStateGpu>;
#if kf|ekf
/// KF of instance i at 2i, EKF at 2i + 1.
@group(0) @binding(4) var<storage, read_write> filters: array<Filter7Gpu>;
#endif
#if smo
@group(0) @binding(5) var<storage, read_write> smos: array<SmoGpu>;
#endif
#if mekf
@group(0) @binding(6) var<storage, read_write> mekfs: array<MekfGpu>;
#endif
/// Summary accumulators, advanced in the steady window (steps ≥ u.window_start).
@group(0) @binding(7) var<storage, read_write> accs: array<RunAccGpu>;
@group(0) @binding(8) var<storage, read_write> trace: array<real>;

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

/// The PD torque from an estimate (run.rs `feedback_state`): q̂_BL and ω̂_BL = ω̂_BI − A(q̂_BL) ω_LI.
fn pipeline_pd_from(p: TruthParamsGpu, q_bl: vec4<real>, w_bi: vec3<real>) -> vec3<real> {
    return pd_torque(p, q_bl, w_bi - quat_rotate(q_bl, omega_li(p)));
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let e = est_params[i];
    var c = truth_load(states[i]);
#if kf
    var kf = filters[2u * i];
#endif
#if ekf
    var ekf = filters[2u * i + 1u];
#endif
#if smo
    var smo = smos[i];
#endif
#if mekf
    var mk = mekfs[i];
#endif
    // Steps step0 + 1 … step0 + n_steps are reached here; any of them in the window?
    let window = u.step0 + u.n_steps >= u.window_start;
    var acc: RunAccGpu;
    if (window) {
        acc = accs[i];
    }
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let k = u.step0 + j;
        // The controller's torque over the step, from what it is fed at step k (run.rs
        // `simulate`): u.feedback 0 the truth, 1 + the estimator's index.
        var torque = vec3<real>(0.0, 0.0, 0.0);
        if (u.feedback == 0u) {
            torque = truth_control(p, c, k);
        }
#if kf
        if (u.feedback == 1u) {
            torque = pipeline_pd_from(p, quat_normalize(filter7_q(&kf)), filter7_w(&kf));
        }
#endif
#if ekf
        if (u.feedback == 2u) {
            torque = pipeline_pd_from(p, quat_normalize(filter7_q(&ekf)), filter7_w(&ekf));
        }
#endif
#if mekf
        // No estimate before the MEKF's first star-tracker measurement: no torque.
        if (u.feedback == 3u && mk.initialised != 0.0) {
            let q_bl = quat_mul(v4(mk.q), quat_conj(q_li(p, real(k) * p.dt)));
            torque = pipeline_pd_from(p, q_bl, v3(mk.w));
        }
#endif
#if smo
        if (u.feedback == 4u) {
            torque = pipeline_pd_from(p, v4(smo.q), v3(smo.w));
        }
#endif
        let inp = truth_advance_with(p, &c, k, u.key, u.run_base + i, torque);
#if kf
        kf_step(&kf, p, e, inp);
#endif
#if ekf
        ekf_step(&ekf, p, e, inp);
#endif
#if mekf
        mekf_step(&mk, p, e, inp);
#endif
#if smo
        smo_step(&smo, p, e, inp);
#endif
        if (k + 1u >= u.window_start) {
            // run.rs `estimates_bi`, then `add_residuals` and `add_step_errors`, each estimator
            // with a literal index: q̂_BI = normalise(q̂_BL) ⊗ q_LI(t) for KF and EKF, q̂_BL ⊗
            // q_LI(t) for the SMO, the MEKF's own q̂_BI once initialised.
            let qli = q_li(p, inp.t);
#if kf
            run_window_estimator(&acc, p, inp, c.q, 0u, quat_mul(quat_normalize(filter7_q(&kf)), qli), true);
#endif
#if ekf
            run_window_estimator(&acc, p, inp, c.q, 1u, quat_mul(quat_normalize(filter7_q(&ekf)), qli), true);
#endif
#if mekf
            run_window_estimator(&acc, p, inp, c.q, 2u, v4(mk.q), mk.initialised != 0.0);
#endif
#if smo
            run_window_estimator(&acc, p, inp, c.q, 3u, quat_mul(v4(smo.q), qli), true);
#endif
        }
        if (u.trace != 0u) {
            let base = (i * u.n_steps + j) * PIPELINE_TRACE_WIDTH;
            for (var r = 0u; r < 7u; r = r + 1u) {
#if kf
                trace[base + EST_KF_X + r] = kf.x[r];
#endif
#if ekf
                trace[base + EST_EKF_X + r] = ekf.x[r];
#endif
            }
            for (var r = 0u; r < 4u; r = r + 1u) {
#if smo
                trace[base + EST_SMO_Q + r] = smo.q[r];
#endif
#if mekf
                trace[base + EST_MEKF_Q + r] = mk.q[r];
#endif
            }
            for (var r = 0u; r < 3u; r = r + 1u) {
#if smo
                trace[base + EST_SMO_W + r] = smo.w[r];
#endif
#if mekf
                trace[base + EST_MEKF_W + r] = mk.w[r];
#endif
            }
#if mekf
            trace[base + EST_MEKF_ON] = mk.initialised;
#endif
            // Attitude variances per body axis (trace.rs `bank_att_var`).
#if kf
            let kf_var = filter7_att_var(&kf);
#endif
#if ekf
            let ekf_var = filter7_att_var(&ekf);
#endif
            for (var r = 0u; r < 3u; r = r + 1u) {
#if kf
                trace[base + EST_ATT_VAR + r] = kf_var[r];
#endif
#if ekf
                trace[base + EST_ATT_VAR + 3u + r] = ekf_var[r];
#endif
            }
#if mekf
            // P's diagonal read at literal indices (mekf_cov.wgsl): a run-time index into the
            // local copy of P would keep all of it in memory.
            var dg = mekf_cov_diagonal(&mk);
            for (var r = 0u; r < 3u; r = r + 1u) {
                trace[base + EST_ATT_VAR + 6u + r] = dg[r];
            }
            // The calibration states and their variances (trace.rs `pipeline_record`): P's
            // diagonal at rows 3..15 (two calibrated heads).
            for (var r = 0u; r < 3u; r = r + 1u) {
                trace[base + EST_MEKF_CAL + r] = mk.bias[r];
                trace[base + EST_MEKF_CAL + 3u + r] = mk.scale[r];
            }
            for (var r = 0u; r < 3u * MEKF_CAL_HEADS; r = r + 1u) {
                trace[base + EST_MEKF_CAL + 6u + r] = mk.mis[r];
            }
            for (var r = 0u; r < 6u + 3u * MEKF_CAL_HEADS; r = r + 1u) {
                trace[base + EST_MEKF_CAL_VAR + r] = dg[3u + r];
            }
#endif
            let rec = truth_record(c, inp);
            for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
                trace[base + ESTIMATES_TRACE_WIDTH + r] = rec[r];
            }
        }
    }
    states[i] = truth_store(c);
#if kf
    filters[2u * i] = kf;
#endif
#if ekf
    filters[2u * i + 1u] = ekf;
#endif
#if smo
    smos[i] = smo;
#endif
#if mekf
    mekfs[i] = mk;
#endif
    if (window) {
        accs[i] = acc;
    }
}
