// A run's summary accumulators and the steady-window part of a step: the `RunAcc` part of
// cpu-reference/src/run.rs (`add_residuals`, `add_step_errors`, `log_sample`, `note_finite`),
// shared by the `pipeline` stage (every window step) and the `run` stage (logged times).
#import estimator

/// Metrics per logged time (run.rs N_METRICS): per estimator (KF, EKF, MEKF, SMO) attitude
/// error ″, rate error °/h, NEES; then MEKF bias °/h, scale ppm, mis1 ″, mis2 ″, attitude NEES;
/// then the controller's true pointing error ″.

/// Settings of the metrics (run.rs RunSettings) for one campaign. Host twin:
/// attmc::gpu::RunUniformGpu.
struct RunUniformGpu {
    convergence_rad: real,
    /// A quiet NaN, written by the host (WGSL has no NaN literal).
    nan: real,
}

/// Per-instance accumulators of run.rs `RunAcc`, slot-major (KF, EKF, MEKF, SMO, the
/// controller; the residual and chattering sums for the four estimators only); flags and counts
/// as reals (exact up to 2^24 in f32). Host twin: attmc::gpu::RunAccGpu.
struct RunAccGpu {
    sum_sq: array<real, 5>,
    n_win: array<real, 5>,
    max_err: array<real, 5>,
    last_above: array<real, 5>,
    /// 1 when the latest logged error was at or above the convergence threshold (or NaN).
    above_now: array<real, 5>,
    /// 1 once the estimator's state was seen non-finite (the controller's: the estimator in
    /// its loop).
    non_finite: array<real, 5>,
    /// Σ of the thesis misalignment residual per estimator, head and axis ((e·2 + h)·3 + axis).
    mis_sum: array<real, 24>,
    /// Number of residuals per estimator and head (e·2 + h).
    mis_n: array<real, 8>,
    /// Σ |e_k − e_(k−1)|² of the attitude-error vector over consecutive window steps.
    chat_sum_sq: array<real, 4>,
    chat_n: array<real, 4>,
    /// The previous window step's attitude-error vector (e·3 + axis), valid where has_prev = 1.
    prev_err: array<real, 12>,
    has_prev: array<real, 4>,
}

/// NaN test that needs no NaN literal: a NaN is neither ≤ nor > anything.
fn is_nan_real(x: real) -> bool {
    return !(x <= REAL_MAX) && !(x > REAL_MAX);
}

/// |x| ≤ the largest finite value: false for NaN and ±∞ (f64::is_finite).
fn is_finite_real(x: real) -> bool {
    return abs(x) <= REAL_MAX;
}

/// Rust's f64::max: a NaN operand yields the other one.
fn max_like_rust(a: real, b: real) -> real {
    if (is_nan_real(a)) {
        return b;
    }
    if (is_nan_real(b)) {
        return a;
    }
    return max(a, b);
}

/// Head h's thesis misalignment residual for estimator e, summed (run.rs `add_residuals`).
fn run_window_residual(acc: ptr<function, RunAccGpu>, e: u32, h: u32, q_si: vec4<real>, q_s0b: vec4<real>, q_hat: vec4<real>) {
    let pred = quat_mul(q_s0b, q_hat);
    let r = quat_relative(q_si, QUAT_ZERO, pred, QUAT_ZERO).yzw * 2.0;
    let b = (e * 2u + h) * 3u;
    (*acc).mis_sum[b] = (*acc).mis_sum[b] + r.x;
    (*acc).mis_sum[b + 1u] = (*acc).mis_sum[b + 1u] + r.y;
    (*acc).mis_sum[b + 2u] = (*acc).mis_sum[b + 2u] + r.z;
    (*acc).mis_n[e * 2u + h] = (*acc).mis_n[e * 2u + h] + 1.0;
}

/// One estimator's part of a window step (run.rs `add_residuals` and `add_step_errors` for
/// estimator `e`): the thesis misalignment residual (eq 4.6)
/// 2 vec(canonical(q_SI,m ⊗ (q_S0←B ⊗ q̂_BI)⁻¹)) of every measured calibrated head, and the
/// chattering difference of e = rotvec(q_BI ⊗ q̂_BI⁻¹). `has` false: no estimate yet (the
/// difference chain restarts).
fn run_window_estimator(
    acc: ptr<function, RunAccGpu>,
    p: TruthParamsGpu,
    inp: StepInputs,
    q_true: vec4<real>,
    e: u32,
    q_hat: vec4<real>,
    has: bool,
) {
    if (!has) {
        (*acc).has_prev[e] = 0.0;
        return;
    }
    // The two calibrated heads written out, each head index a literal (see truth_advance).
    if (0u < u32(p.n_heads) && inp.has_head[0]) {
        run_window_residual(acc, e, 0u, inp.heads[0], v4(p.heads[0].q_s0b), q_hat);
    }
    if (1u < u32(p.n_heads) && inp.has_head[1]) {
        run_window_residual(acc, e, 1u, inp.heads[1], v4(p.heads[1].q_s0b), q_hat);
    }
    let err = quat_to_rotvec(quat_relative(q_true, QUAT_ZERO, quat_normalize(q_hat), QUAT_ZERO));
    if ((*acc).has_prev[e] != 0.0) {
        let d = err - vec3<real>((*acc).prev_err[3u * e], (*acc).prev_err[3u * e + 1u], (*acc).prev_err[3u * e + 2u]);
        (*acc).chat_sum_sq[e] = (*acc).chat_sum_sq[e] + (d.x * d.x + d.y * d.y + d.z * d.z);
        (*acc).chat_n[e] = (*acc).chat_n[e] + 1.0;
    }
    (*acc).prev_err[3u * e] = err.x;
    (*acc).prev_err[3u * e + 1u] = err.y;
    (*acc).prev_err[3u * e + 2u] = err.z;
    (*acc).has_prev[e] = 1.0;
}

/// Summary slot of metric column k (run.rs `metric_estimator`): 0–3 an estimator in bank
/// order, 4 the controller.
fn run_metric_slot(k: u32) -> u32 {
    if (k < 12u) {
        return k / 3u;
    }
    if (k < RUN_COL_AXES) {
        return 2u;
    }
    if (k < RUN_COL_CAL) {
        return (k - RUN_COL_AXES) / 6u;
    }
    return select(2u, 4u, k == RUN_N_METRICS - 1u);
}

/// Fold one logged sample's errors (metric row `m`, time `t`) in, of every slot: an
/// estimator's attitude error, the controller's pointing error (run.rs `RunAcc::log_sample`,
/// `error_column`).
fn run_log_sample(acc: ptr<function, RunAccGpu>, m: array<real, RUN_N_METRICS>, t: real, in_window: bool, ru: RunUniformGpu) {
    for (var i = 0u; i < 5u; i = i + 1u) {
        let err = m[select(i * 3u, RUN_N_METRICS - 1u, i == 4u)] / ARCSEC_PER_RAD;
        let above = is_nan_real(err) || err >= ru.convergence_rad;
        (*acc).above_now[i] = select(real(0.0), real(1.0), above);
        if (above) {
            (*acc).last_above[i] = t;
        }
        if (in_window) {
            (*acc).sum_sq[i] = (*acc).sum_sq[i] + err * err;
            (*acc).n_win[i] = (*acc).n_win[i] + 1.0;
            if (is_nan_real(err)) {
                (*acc).max_err[i] = ru.nan;
            } else {
                (*acc).max_err[i] = max_like_rust((*acc).max_err[i], err);
            }
        }
    }
}
