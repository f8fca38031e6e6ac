// The full per-instance pipeline: truth, sensors and the four estimators side by side, n_steps
// steps per dispatch with every state in registers inside the loop (SPEC §2–§4).
// Twin of cpu-reference/src/bank.rs and run.rs (the metrics reduction comes next).
#import dynamics
#import control
#import gyro
#import star_tracker
#import kf
#import smo
#import mekf

/// Host twin: attmc::gpu_truth::TruthStepUniform (shared with the truth stage).
struct TruthStepUniform {
    key: vec2<u32>,
    run_base: u32,
    step0: u32,
    n_steps: u32,
    count: u32,
    trace: u32,
    pad: u32,
}

/// Reals per instance and step in the trace: q (4) and ω (3) of KF, EKF, SMO and MEKF, then the
/// MEKF's initialised flag.
const PIPELINE_TRACE_WIDTH: u32 = 29u;

@group(0) @binding(0) var<uniform> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read> est_params: array<EstimatorParamsGpu>;
@group(0) @binding(3) var<storage, read_write> states: array<TruthStateGpu>;
/// KF of instance i at 2i, EKF at 2i + 1.
@group(0) @binding(4) var<storage, read_write> filters: array<Filter7Gpu>;
@group(0) @binding(5) var<storage, read_write> smos: array<SmoGpu>;
@group(0) @binding(6) var<storage, read_write> mekfs: array<MekfGpu>;
@group(0) @binding(7) var<storage, read_write> trace: array<real>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let e = est_params[i];
    let st = states[i];
    var q = v4(st.q_bi);
    var w = v3(st.w_bi);
    var bias = v3(st.gyro_bias);
    var q_gyro = v4(st.q_bi_gyro);
    var kf = filters[2u * i];
    var ekf = filters[2u * i + 1u];
    var smo = smos[i];
    var mk = mekfs[i];
    let run = u.run_base + i;
    let gyro_ctx = StreamCtx(u.key, run, STREAM_GYRO);
    let gyro_period = u32(p.gyro_period_steps);
    let str_period = u32(p.str_period_steps);
    let n_heads = u32(p.n_heads);
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let k = u.step0 + j;
        let t = real(k) * p.dt;
        let qli = q_li(p, t);
        let q_bl = quat_mul(q, quat_conj(qli));
        let w_bl = w - quat_rotate(q_bl, omega_li(p));
        let torque = pd_torque(p, q_bl, w_bl);
        let next = rk4_step(p, t, p.dt, q, w, torque);
        q = next.q;
        w = next.w;
        let k1 = k + 1u;
        let t1 = real(k1) * p.dt;
        var inp: StepInputs;
        inp.t = t1;
        inp.control = torque;
        inp.has_gyro = false;
        inp.gyro = vec3<real>(0.0, 0.0, 0.0);
        for (var h = 0u; h < 3u; h = h + 1u) {
            inp.has_head[h] = false;
            inp.heads[h] = vec4<real>(1.0, 0.0, 0.0, 0.0);
        }
        if (k1 % gyro_period == 0u) {
            let interval = real(gyro_period) * p.dt;
            let gs = gyro_sample(p, interval, gyro_mean_rate(q, q_gyro, interval), bias, gyro_ctx, k1);
            bias = gs.bias;
            q_gyro = q;
            inp.has_gyro = true;
            inp.gyro = gs.w_m;
        }
        if (k1 % str_period == 0u) {
            let rate = norm3(w);
            if (p.max_rate < 0.0 || rate <= p.max_rate) {
                for (var h = 0u; h < n_heads; h = h + 1u) {
                    let ctx = StreamCtx(u.key, run, STREAM_STR_HEAD0 + h);
                    inp.has_head[h] = true;
                    inp.heads[h] = str_measure(p, h, q, rate, t1, ctx, k1);
                }
            }
        }
        kf_step(&kf, p, e, inp);
        ekf_step(&ekf, p, e, inp);
        mekf_step(&mk, p, e, inp);
        smo_step(&smo, p, e, inp);
        if (u.trace != 0u) {
            let base = (i * u.n_steps + j) * PIPELINE_TRACE_WIDTH;
            for (var c = 0u; c < 7u; c = c + 1u) {
                trace[base + c] = kf.x[c];
                trace[base + 7u + c] = ekf.x[c];
            }
            for (var c = 0u; c < 4u; c = c + 1u) {
                trace[base + 14u + c] = smo.q[c];
                trace[base + 21u + c] = mk.q[c];
            }
            for (var c = 0u; c < 3u; c = c + 1u) {
                trace[base + 18u + c] = smo.w[c];
                trace[base + 25u + c] = mk.w[c];
            }
            trace[base + 28u] = mk.initialised;
        }
    }
    states[i] = TruthStateGpu(a4(q), a3(w), a3(bias), a4(q_gyro));
    filters[2u * i] = kf;
    filters[2u * i + 1u] = ekf;
    smos[i] = smo;
    mekfs[i] = mk;
}
