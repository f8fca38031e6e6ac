
// The MEKF alone from the recorded inputs.
@group(0) @binding(4) var<storage, read_write> mekfs: array<MekfGpu>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let e = est_params[i];
    var mk = mekfs[i];
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        mekf_step(&mk, p, e, recorded_inputs(p, i, j));
    }
    mekfs[i] = mk;
}
