// The truth stage: advances each instance's truth state and sensors by n_steps steps in one
// dispatch, the state in registers inside the loop (SPEC §2–§3). Twin of
// cpu-reference/src/truth.rs (step, initial_state is built on the host).
#import dynamics
#import control
#import gyro
#import star_tracker

/// Host twin: attmc::gpu_truth::TruthStepUniform.
struct TruthStepUniform {
    key: vec2<u32>,
    /// Run index of instance 0 (instance i is run run_base + i).
    run_base: u32,
    /// Step index at the start of this dispatch.
    step0: u32,
    n_steps: u32,
    /// Number of instances.
    count: u32,
    /// Non-zero: write every step's truth and measurements to `trace`.
    trace: u32,
    pad: u32,
}

/// Reals per instance and step in the trace: q_bi (4), w_bi (3), gyro valid + rate (4),
/// per head valid + q_SI (3 × 5).
const TRACE_WIDTH: u32 = 26u;

@group(0) @binding(0) var<uniform> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read_write> states: array<TruthStateGpu>;
@group(0) @binding(3) var<storage, read_write> trace: array<real>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let st = states[i];
    var q = v4(st.q_bi);
    var w = v3(st.w_bi);
    var bias = v3(st.gyro_bias);
    var q_gyro = v4(st.q_bi_gyro);
    let run = u.run_base + i;
    let gyro_ctx = StreamCtx(u.key, run, STREAM_GYRO);
    let gyro_period = u32(p.gyro_period_steps);
    let str_period = u32(p.str_period_steps);
    let n_heads = u32(p.n_heads);
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let k = u.step0 + j;
        let t = real(k) * p.dt;
        // Controller fed the true state (thesis §4.1), held over the step.
        let qli = q_li(p, t);
        let q_bl = quat_mul(q, quat_conj(qli));
        let w_bl = w - quat_rotate(q_bl, omega_li(p));
        let torque = pd_torque(p, q_bl, w_bl);
        let next = rk4_step(p, t, p.dt, q, w, torque);
        q = next.q;
        w = next.w;
        let k1 = k + 1u;
        let t1 = real(k1) * p.dt;
        var rec: array<real, 26>;
        for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
            rec[r] = 0.0;
        }
        if (k1 % gyro_period == 0u) {
            let interval = real(gyro_period) * p.dt;
            let gs = gyro_sample(p, interval, gyro_mean_rate(q, q_gyro, interval), bias, gyro_ctx, k1);
            bias = gs.bias;
            q_gyro = q;
            rec[7] = 1.0;
            rec[8] = gs.w_m.x;
            rec[9] = gs.w_m.y;
            rec[10] = gs.w_m.z;
        }
        if (k1 % str_period == 0u) {
            let rate = norm3(w);
            if (p.max_rate < 0.0 || rate <= p.max_rate) {
                for (var h = 0u; h < n_heads; h = h + 1u) {
                    let ctx = StreamCtx(u.key, run, STREAM_STR_HEAD0 + h);
                    let m = str_measure(p, h, q, rate, t1, ctx, k1);
                    rec[11u + 5u * h] = 1.0;
                    rec[12u + 5u * h] = m.x;
                    rec[13u + 5u * h] = m.y;
                    rec[14u + 5u * h] = m.z;
                    rec[15u + 5u * h] = m.w;
                }
            }
        }
        if (u.trace != 0u) {
            rec[0] = q.x;
            rec[1] = q.y;
            rec[2] = q.z;
            rec[3] = q.w;
            rec[4] = w.x;
            rec[5] = w.y;
            rec[6] = w.z;
            let base = (i * u.n_steps + j) * TRACE_WIDTH;
            for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
                trace[base + r] = rec[r];
            }
        }
    }
    states[i] = TruthStateGpu(a4(q), a3(w), a3(bias), a4(q_gyro));
}
