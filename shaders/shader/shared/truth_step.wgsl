// One truth step k → k+1 with its sensor samples, shared by the `truth` and `pipeline` stages.
// Twin of cpu-reference/src/truth.rs `step` and `control_torque`.
#import dynamics
#import control
#import gyro
#import star_tracker
#import estimator

/// Per-dispatch uniform of the truth and pipeline stages. Host twin:
/// attmc::gpu::TruthStepUniform.
struct TruthStepUniform {
    key: vec2<u32>,
    /// Run index of instance 0 (instance i is run run_base + i).
    run_base: u32,
    /// Step index at the start of this dispatch.
    step0: u32,
    n_steps: u32,
    /// Number of instances.
    count: u32,
    /// Non-zero: write every step's trace.
    trace: u32,
    /// First step of the steady-state window (pipeline stage; u32 max: none).
    window_start: u32,
    /// What the pipeline stage's controller is fed: 0 the truth, 1 + the estimator's index
    /// (KF 1, EKF 2, MEKF 3, SMO 4).
    feedback: u32,
    pad: u32,
}

/// The truth state carried in registers through a dispatch.
struct TruthCarry {
    q: vec4<real>,
    w: vec3<real>,
    bias: vec3<real>,
    q_gyro: vec4<real>,
    q_lo: vec4<real>,
    q_gyro_lo: vec4<real>,
}

fn truth_load(s: TruthStateGpu) -> TruthCarry {
    return TruthCarry(v4(s.q_bi), v3(s.w_bi), v3(s.gyro_bias), v4(s.q_bi_gyro), v4(s.q_bi_lo), v4(s.q_bi_gyro_lo));
}

fn truth_store(c: TruthCarry) -> TruthStateGpu {
    return TruthStateGpu(a4(c.q), a3(c.w), a3(c.bias), a4(c.q_gyro), a4(c.q_lo), a4(c.q_gyro_lo));
}

/// The PD torque from the true state at step k (truth.rs `control_torque` fed the truth).
fn truth_control(p: TruthParamsGpu, c: TruthCarry, k: u32) -> vec3<real> {
    let qli = q_li(p, real(k) * p.dt);
    let q_bl = quat_mul(c.q, quat_conj(qli));
    let w_bl = c.w - quat_rotate(q_bl, omega_li(p));
    return pd_torque(p, q_bl, w_bl);
}

/// Advance from step k with the controller fed the true state (the `truth` stage).
fn truth_advance(p: TruthParamsGpu, c: ptr<function, TruthCarry>, k: u32, key: vec2<u32>, run: u32) -> StepInputs {
    return truth_advance_with(p, c, k, key, run, truth_control(p, *c, k));
}

/// Advance from step k: the control torque held over the step, RK4, then the gyro and
/// star-tracker samples due at k + 1 (random draws addressed by step k + 1). Returns what the
/// estimators are fed.
fn truth_advance_with(
    p: TruthParamsGpu,
    c: ptr<function, TruthCarry>,
    k: u32,
    key: vec2<u32>,
    run: u32,
    torque: vec3<real>,
) -> StepInputs {
    let t = real(k) * p.dt;
    let next = rk4_step(p, t, p.dt, (*c).q, (*c).q_lo, (*c).w, torque);
    (*c).q = next.q;
    (*c).q_lo = next.q_lo;
    (*c).w = next.w;
    let k1 = k + 1u;
    var inp: StepInputs;
    inp.t = real(k1) * p.dt;
    inp.control = torque;
    inp.has_gyro = false;
    inp.gyro = vec3<real>(0.0, 0.0, 0.0);
    for (var h = 0u; h < 3u; h = h + 1u) {
        inp.has_head[h] = false;
        inp.heads[h] = vec4<real>(1.0, 0.0, 0.0, 0.0);
    }
    let gyro_period = u32(p.gyro_period_steps);
    if (k1 % gyro_period == 0u) {
        let interval = real(gyro_period) * p.dt;
        let ctx = StreamCtx(key, run, STREAM_GYRO);
        let gs = gyro_sample(p, interval, gyro_mean_rate((*c).q, (*c).q_lo, (*c).q_gyro, (*c).q_gyro_lo, interval), (*c).bias, ctx, k1);
        (*c).bias = gs.bias;
        (*c).q_gyro = (*c).q;
        (*c).q_gyro_lo = (*c).q_lo;
        inp.has_gyro = true;
        inp.gyro = gs.w_m;
    }
    if (k1 % u32(p.str_period_steps) == 0u) {
        let rate = norm3((*c).w);
        if (p.max_rate < 0.0 || rate <= p.max_rate) {
            // One measurement site for every head (the Dot2 product is large); the head's
            // parameters are picked by literal indices: a run-time h makes naga copy `p.heads`
            // to a local array indexed lane by lane on llvmpipe (docs/gpu.md).
            let nh = min(u32(p.n_heads), 3u);
            for (var h = 0u; h < nh; h = h + 1u) {
                var hd = p.heads[0];
                if (h == 1u) {
                    hd = p.heads[1];
                }
                if (h == 2u) {
                    hd = p.heads[2];
                }
                inp.has_head[h] = true;
                inp.heads[h] = str_measure(p, hd, (*c).q, (*c).q_lo, rate, inp.t, StreamCtx(key, run, STREAM_STR_HEAD0 + h), k1);
            }
        }
    }
    return inp;
}

/// The truth record of one step for a trace (TRACE_WIDTH reals at the shared TR_* offsets;
/// host twin and decoder attmc::output::trace): q_BI (4), ω_BI (3), gyro valid + rate (4), per
/// head valid + q_SI (MAX_HEADS × 5), gyro bias (3), control torque applied over the step (3).
/// Sensor fields are zero where no sample was produced.
fn truth_record(c: TruthCarry, inp: StepInputs) -> array<real, TRACE_WIDTH> {
    var r: array<real, TRACE_WIDTH>;
    r[TR_Q_BI] = c.q.x;
    r[TR_Q_BI + 1u] = c.q.y;
    r[TR_Q_BI + 2u] = c.q.z;
    r[TR_Q_BI + 3u] = c.q.w;
    r[TR_W_BI] = c.w.x;
    r[TR_W_BI + 1u] = c.w.y;
    r[TR_W_BI + 2u] = c.w.z;
    if (inp.has_gyro) {
        r[TR_GYRO_VALID] = 1.0;
        r[TR_GYRO] = inp.gyro.x;
        r[TR_GYRO + 1u] = inp.gyro.y;
        r[TR_GYRO + 2u] = inp.gyro.z;
    }
    for (var h = 0u; h < MAX_HEADS; h = h + 1u) {
        if (inp.has_head[h]) {
            let b = TR_HEAD0 + TR_HEAD_STRIDE * h;
            r[b] = 1.0;
            r[b + 1u] = inp.heads[h].x;
            r[b + 2u] = inp.heads[h].y;
            r[b + 3u] = inp.heads[h].z;
            r[b + 4u] = inp.heads[h].w;
        }
    }
    r[TR_GYRO_BIAS] = c.bias.x;
    r[TR_GYRO_BIAS + 1u] = c.bias.y;
    r[TR_GYRO_BIAS + 2u] = c.bias.z;
    r[TR_CONTROL] = inp.control.x;
    r[TR_CONTROL + 1u] = inp.control.y;
    r[TR_CONTROL + 2u] = inp.control.z;
    return r;
}
