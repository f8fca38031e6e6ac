// The `run` stage: the SPEC §5 metrics at a logged time, against the GPU's own truth, folded
// into each run's summary accumulators and written to the batch's metrics buffer (which the
// `metrics` stage reduces at the end of the batch). Twin of cpu-reference/src/run.rs
// (`metrics_at` and the logging branch of `simulate`). Finiteness of the estimator states is
// checked here at logged times, and by the host at the end of the run (the reference checks
// every step; a NaN or infinity in a filter never returns to finite values through its
// arithmetic, so the flag is the same).
//
// The MEKF state is read in place from its storage buffer and its 27-state NEES is solved by
// rows of 9 in registers, the later rows' entries updated in a per-instance storage workspace:
// a function-scope copy of the 27×27 covariance makes llvmpipe's JIT take minutes (docs/gpu.md).
// Those forms and the filters' finiteness checks are generated with literal indices
// (run_nees.wgsl). Composed, like the `pipeline` stage, with
// the campaign's estimators as defines: the metrics of an estimator not run stay NaN.
#import run_acc
#import run_nees
#import truth_step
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
#import mekf_state
#endif

/// Per-dispatch uniform of the `run` stage. Host twin: attmc::gpu::LogUniformGpu.
struct LogUniformGpu {
    /// Instances.
    count: u32,
    /// The step just reached (a multiple of the log period).
    step: u32,
    /// Row of the metrics buffer (logged sample index).
    slot: u32,
    /// 1 when `step` is in the steady window.
    in_window: u32,
}

/// Offsets in an instance's RUN_WORK workspace (shared constants): the matrix (packed upper
/// triangle, constants::mekf_p_index) at 0, e at RUN_WORK_E.
/// Structure of arrays: element k of instance i at work[k · count + i] (`wk`), so that the
/// invocations of a workgroup read and write neighbouring addresses.

@group(0) @binding(0) var<storage, read> lu: LogUniformGpu;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read> states: array<TruthStateGpu>;
#if kf|ekf
@group(0) @binding(3) var<storage, read> filters: array<Filter7Gpu>;
#endif
#if smo
@group(0) @binding(4) var<storage, read> smos: array<SmoGpu>;
#endif
#if mekf
@group(0) @binding(5) var<storage, read> mekfs: array<MekfGpu>;
#endif
@group(0) @binding(6) var<storage, read_write> accs: array<RunAccGpu>;
@group(0) @binding(7) var<storage, read> ru: RunUniformGpu;
/// Metric m of instance i at logged sample s: [(s · RUN_N_METRICS + m) · count + i].
@group(0) @binding(8) var<storage, read_write> metrics: array<real>;
#if mekf
/// RUN_WORK reals per instance, structure of arrays (`wk`).
@group(0) @binding(9) var<storage, read_write> work: array<real>;
#endif

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

/// Per-axis values of a group at column c (run.rs `metrics_at`, `put`): the error, then the 1σ
/// from the variances, each times `unit`; a negative or NaN variance leaves its σ NaN (`m`
/// starts NaN), as the reference's square root gives NaN.
fn run_put_axes(m: ptr<function, array<real, RUN_N_METRICS>>, c: u32, err: vec3<real>, var_: vec3<real>, unit: real) {
    for (var a = 0u; a < 3u; a = a + 1u) {
        (*m)[c + a] = err[a] * unit;
        if (var_[a] >= 0.0) {
            (*m)[c + 3u + a] = sqrt(var_[a]) * unit;
        }
    }
}

#if smo
/// smo.rs `Smo::is_finite`.
fn smo_finite(o: SmoGpu) -> bool {
    var ok = true;
    for (var k = 0u; k < 3u; k = k + 1u) {
        ok = ok && is_finite_real(o.w[k]);
    }
    for (var k = 0u; k < 4u; k = k + 1u) {
        ok = ok && is_finite_real(o.q[k]);
    }
    return ok;
}

#endif
#if mekf
/// mekf.rs `Mekf::is_finite` (q, bias, scale factors, P's pair) of instance i, in place; P is
/// stored as its packed upper triangle (constants::mekf_p_index).
fn mekf_finite(i: u32) -> bool {
    var ok = true;
    for (var k = 0u; k < 4u; k = k + 1u) {
        ok = ok && is_finite_real(mekfs[i].q[k]);
    }
    for (var k = 0u; k < 3u; k = k + 1u) {
        ok = ok && is_finite_real(mekfs[i].bias[k]) && is_finite_real(mekfs[i].scale[k]);
    }
    for (var k = 0u; k < MEKF_P_LEN; k = k + 1u) {
        ok = ok && is_finite_real(mekfs[i].p[k]) && is_finite_real(mekfs[i].p_lo[k]);
    }
    return ok;
}

/// Element k of instance i's workspace.
fn wk(i: u32, k: u32) -> u32 {
    return k * lu.count + i;
}

#endif
#if kf|ekf
/// T P Tᵀ, the covariance of [δθ; δω] of a 7-state filter (ekf.rs `angle_rate_covariance`):
/// δθ = 2 Ξ(q̂)ᵀ δq.
fn run_angle_rate_cov(f: ptr<function, Filter7Gpu>) -> array<real, 36> {
    let qh = filter7_q(f);
    let v = qh.yzw;
    // T (6×7): rows 0..3 = 2 Ξᵀ on the quaternion columns, rows 3..6 = I on the rate columns;
    // Ξ (4×3): row 0 = −vᵀ, rows 1..4 = q0 I + [v×].
    // Short constant loops only (unrolled by the compiler: literal indices).
    var t: array<real, 42>;
    for (var r = 0u; r < 6u; r = r + 1u) {
        for (var c = 0u; c < 7u; c = c + 1u) {
            t[r * 7u + c] = 0.0;
        }
    }
    let sv = array<real, 9>(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0);
    for (var r = 0u; r < 3u; r = r + 1u) {
        t[r * 7u] = 2.0 * (-v[r]);
        for (var c = 0u; c < 3u; c = c + 1u) {
            let xi = select(real(0.0), qh.x, r == c) + sv[c * 3u + r];
            t[r * 7u + 1u + c] = 2.0 * xi;
        }
        t[(3u + r) * 7u + 4u + r] = 1.0;
    }
    return run_cov6(f, t);
}

/// NEES of a 7-state filter on [δθ; δω] with `cov` its covariance (run.rs `nees7`): δθ =
/// 2 Ξ(q̂)ᵀ (q_true − q̂) with the hemisphere matched.
fn run_nees7(f: ptr<function, Filter7Gpu>, cov: array<real, 36>, q_true: vec4<real>, w_true: vec3<real>) -> real {
    let qh = filter7_q(f);
    let dq = match_hemisphere(q_true, qh) - qh;
    let v = qh.yzw;
    // Ξᵀ dq = −v dq0 + q0 dqv − v × dqv.
    let dth = 2.0 * (-v * dq.x + qh.x * dq.yzw - cross3(v, dq.yzw));
    let dw = w_true - filter7_w(f);
    let e = array<real, 6>(dth.x, dth.y, dth.z, dw.x, dw.y, dw.z);
    return run_form6(cov, e);
}

/// The metrics of 7-state filter `e` (KF 0, EKF 1; run.rs `metrics_at`).
fn run_filter7_metrics(m: ptr<function, array<real, RUN_N_METRICS>>, e: u32, f: ptr<function, Filter7Gpu>, q_bl: vec4<real>, w_bi: vec3<real>) {
    let q_hat = quat_normalize(filter7_q(f));
    let cov = run_angle_rate_cov(f);
    (*m)[3u * e] = quat_angle_between(q_hat, q_bl) * ARCSEC_PER_RAD;
    (*m)[3u * e + 1u] = norm3(filter7_w(f) - w_bi) * real(DEG_PER_RAD * 3600.0);
    (*m)[3u * e + 2u] = run_nees7(f, cov, q_bl, w_bi);
    let err = quat_to_rotvec(quat_relative(q_hat, QUAT_ZERO, q_bl, QUAT_ZERO));
    run_put_axes(m, RUN_COL_AXES + 6u * e, err, vec3<real>(cov[0], cov[7], cov[14]), ARCSEC_PER_RAD);
}
#endif
#if mekf
/// Head h's part of the MEKF error vector at work[e …] (run.rs `metrics_at`): the misalignment
/// error against run.rs `true_misalignment`, rotvec(q_bias ⊗ q_mis) in sensor axes, and the
/// low-frequency oscillator error against the true (a, b) = A (sin, cos)(ω0 t + φ) (`lf_arg` =
/// ω0 t); returns the misalignment error (truth − estimate), rad. `h` is a literal at every call.
fn run_mekf_head_errors(i: u32, h: u32, head: HeadGpu, lf_arg: real) -> vec3<real> {
    let tm = quat_to_rotvec(quat_mul(v4(head.q_bias), v4(head.q_mis)));
    var dm = vec3<real>(0.0, 0.0, 0.0);
    for (var k = 0u; k < 3u; k = k + 1u) {
        dm[k] = (tm[k] - mekfs[i].mis[3u * h + k]) - mekfs[i].mis_lo[3u * h + k];
        work[wk(i, RUN_WORK_E + 9u + 3u * h + k)] = dm[k];
    }
    for (var k = 0u; k < 3u; k = k + 1u) {
        let sc = sincos_real(lf_arg + head.lf_phase[k]);
        let amp = head.lf_amplitude[k];
        work[wk(i, RUN_WORK_E + MEKF_LF0 + 6u * h + k)] = (amp * sc.x - mekfs[i].lf_a[3u * h + k]) - mekfs[i].lf_a_lo[3u * h + k];
        work[wk(i, RUN_WORK_E + MEKF_LF0 + 6u * h + 3u + k)] = (amp * sc.y - mekfs[i].lf_b[3u * h + k]) - mekfs[i].lf_b_lo[3u * h + k];
    }
    return dm;
}

/// P's diagonal at rows at, at + 1, at + 2 of instance i's MEKF.
fn run_mekf_var(i: u32, at: u32) -> vec3<real> {
    let d = MEKF_P_DIAG;
    return vec3<real>(mekfs[i].p[d[at]], mekfs[i].p[d[at + 1u]], mekfs[i].p[d[at + 2u]]);
}

#endif

/// The metric values of instance i at logged step `step` (run.rs `metrics_at`); NaN where not
/// defined, and for the estimators not run.
fn run_metrics(i: u32, p: TruthParamsGpu, c: TruthCarry, step: u32, nan: real) -> array<real, RUN_N_METRICS> {
    var m: array<real, RUN_N_METRICS>;
    for (var k = 0u; k < RUN_N_METRICS; k = k + 1u) {
        m[k] = nan;
    }
    let t = real(step) * p.dt;
    let q_bl = quat_mul(c.q, quat_conj(q_li(p, t)));
    let to_deg_h = real(DEG_PER_RAD * 3600.0);
    // run.rs `pointing_error_arcsec`: the angle of q_des⁻¹ ⊗ q_BL.
    m[RUN_N_METRICS - 1u] = quat_angle_between(v4(p.q_des), q_bl) * ARCSEC_PER_RAD;
#if kf
    var kf = filters[2u * i];
    run_filter7_metrics(&m, 0u, &kf, q_bl, c.w);
#endif
#if ekf
    var ekf = filters[2u * i + 1u];
    run_filter7_metrics(&m, 1u, &ekf, q_bl, c.w);
#endif
#if smo
    let smo = smos[i];
    m[9] = quat_angle_between(v4(smo.q), q_bl) * ARCSEC_PER_RAD;
    m[10] = norm3(v3(smo.w) - c.w) * to_deg_h;
    let smo_err = quat_to_rotvec(quat_relative(v4(smo.q), QUAT_ZERO, q_bl, QUAT_ZERO)) * ARCSEC_PER_RAD;
    for (var a = 0u; a < 3u; a = a + 1u) {
        m[RUN_COL_AXES + 18u + a] = smo_err[a];
    }
#endif
#if mekf
    if (mekfs[i].initialised != 0.0) {
        let kq = v4(mekfs[i].q);
        let rel = quat_relative(kq, v4(mekfs[i].q_lo), c.q, c.q_lo);
        m[6] = quat_angle(rel) * ARCSEC_PER_RAD;
        m[7] = norm3(v3(mekfs[i].w) - c.w) * to_deg_h;
        let dth = -quat_to_rotvec(rel);
        // Errors of the compensated pairs: (truth − hi) − lo (run.rs `metrics_at`).
        let db = (c.bias - v3(mekfs[i].bias)) - v3(mekfs[i].bias_lo);
        let dk = (v3(p.scale_factor) - v3(mekfs[i].scale)) - v3(mekfs[i].scale_lo);
        for (var k = 0u; k < MEKF_N; k = k + 1u) {
            work[wk(i, RUN_WORK_E + k)] = 0.0;
        }
        for (var k = 0u; k < 3u; k = k + 1u) {
            work[wk(i, RUN_WORK_E + k)] = dth[k];
            work[wk(i, RUN_WORK_E + 3u + k)] = db[k];
            work[wk(i, RUN_WORK_E + 6u + k)] = dk[k];
        }
        // The calibrated heads written out, each head index a literal: a run-time index
        // `p.heads[h]` makes naga copy the parameters into a local array that llvmpipe indexes
        // lane by lane (lavapipe f32 campaign 1.3 s with the loop, 0.35 s without).
        var mis_err = array<real, 2>(nan, nan);
        if (0u < MEKF_CAL_HEADS && 0u < u32(p.n_heads)) {
            let dm = run_mekf_head_errors(i, 0u, p.heads[0], p.lf_omega * t);
            mis_err[0] = norm3(dm) * ARCSEC_PER_RAD;
            run_put_axes(&m, RUN_COL_CAL + 12u, -dm, run_mekf_var(i, 9u), ARCSEC_PER_RAD);
        }
        if (1u < MEKF_CAL_HEADS && 1u < u32(p.n_heads)) {
            let dm = run_mekf_head_errors(i, 1u, p.heads[1], p.lf_omega * t);
            mis_err[1] = norm3(dm) * ARCSEC_PER_RAD;
            run_put_axes(&m, RUN_COL_CAL + 18u, -dm, run_mekf_var(i, 12u), ARCSEC_PER_RAD);
        }
        // Per axis, estimate − truth, with the diagonal of P.
        run_put_axes(&m, RUN_COL_AXES + 12u, -dth, run_mekf_var(i, 0u), ARCSEC_PER_RAD);
        run_put_axes(&m, RUN_COL_CAL, -db, run_mekf_var(i, 3u), to_deg_h);
        run_put_axes(&m, RUN_COL_CAL + 6u, -dk, run_mekf_var(i, 6u), 1e6);
        m[8] = run_form27_mekf(i);
        m[12] = norm3(db) * to_deg_h;
        m[13] = norm3(dk) * 1e6;
        m[14] = mis_err[0];
        m[15] = mis_err[1];
        // Attitude-only NEES on the leading 3×3 block of P.
        m[16] = run_form3_mekf(i, dth);
    }
#endif
    return m;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= lu.count) {
        return;
    }
    let p = params[i];
    let c = truth_load(states[i]);
    var acc = accs[i];
    // run.rs `RunAcc::note_finite`, then the metrics and `log_sample`.
#if kf
    var kf = filters[2u * i];
    if (!run_filter7_finite(&kf)) {
        acc.non_finite[0] = 1.0;
    }
#endif
#if ekf
    var ekf = filters[2u * i + 1u];
    if (!run_filter7_finite(&ekf)) {
        acc.non_finite[1] = 1.0;
    }
#endif
#if mekf
    if (!mekf_finite(i)) {
        acc.non_finite[2] = 1.0;
    }
#endif
#if smo
    if (!smo_finite(smos[i])) {
        acc.non_finite[3] = 1.0;
    }
#endif
    // The controller's flag (the estimator in its loop) is set by the host: run.rs
    // `RunAcc::note_finite` on the accumulators read back.
    let m = run_metrics(i, p, c, lu.step, ru.nan);
    run_log_sample(&acc, m, real(lu.step) * p.dt, lu.in_window != 0u, ru);
    for (var k = 0u; k < RUN_N_METRICS; k = k + 1u) {
        metrics[(lu.slot * RUN_N_METRICS + k) * lu.count + i] = m[k];
    }
    accs[i] = acc;
}
