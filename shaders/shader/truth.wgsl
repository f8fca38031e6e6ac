// The truth stage: advances each instance's truth state and sensors by n_steps steps in one
// dispatch, the state in registers inside the loop (SPEC §2–§3). Twin of
// cpu-reference/src/truth.rs (initial_state is built on the host).
#import truth_step

// The trace holds TRACE_WIDTH reals per instance and step (a shared constant): q_bi (4),
// w_bi (3), gyro valid + rate (4), per head valid + q_SI (3 × 5).

@group(0) @binding(0) var<uniform> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read_write> states: array<TruthStateGpu>;
@group(0) @binding(3) var<storage, read_write> trace: array<real>;

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    var c = truth_load(states[i]);
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let inp = truth_advance(p, &c, u.step0 + j, u.key, u.run_base + i);
        if (u.trace != 0u) {
            let base = (i * u.n_steps + j) * TRACE_WIDTH;
            for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
                trace[base + r] = 0.0;
            }
            trace[base] = c.q.x;
            trace[base + 1u] = c.q.y;
            trace[base + 2u] = c.q.z;
            trace[base + 3u] = c.q.w;
            trace[base + 4u] = c.w.x;
            trace[base + 5u] = c.w.y;
            trace[base + 6u] = c.w.z;
            if (inp.has_gyro) {
                trace[base + 7u] = 1.0;
                trace[base + 8u] = inp.gyro.x;
                trace[base + 9u] = inp.gyro.y;
                trace[base + 10u] = inp.gyro.z;
            }
            for (var h = 0u; h < 3u; h = h + 1u) {
                if (inp.has_head[h]) {
                    trace[base + 11u + 5u * h] = 1.0;
                    trace[base + 12u + 5u * h] = inp.heads[h].x;
                    trace[base + 13u + 5u * h] = inp.heads[h].y;
                    trace[base + 14u + 5u * h] = inp.heads[h].z;
                    trace[base + 15u + 5u * h] = inp.heads[h].w;
                }
            }
        }
    }
    states[i] = truth_store(c);
}
