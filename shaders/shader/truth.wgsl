// The truth stage: advances each instance's truth state and sensors by n_steps steps in one
// dispatch, the state in registers inside the loop (SPEC §2–§3). Twin of
// cpu-reference/src/truth.rs (initial_state is built on the host).
#import truth_step

// The trace holds one truth record (truth_step.wgsl `truth_record`, TRACE_WIDTH reals) per
// instance and step.

@group(0) @binding(0) var<storage, read> u: TruthStepUniform;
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
            let rec = truth_record(c, inp);
            for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
                trace[base + r] = rec[r];
            }
        }
    }
    states[i] = truth_store(c);
}
