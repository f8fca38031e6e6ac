
// All four estimators from the recorded inputs (the fused pipeline without its truth).
@group(0) @binding(4) var<storage, read_write> filters: array<Filter7Gpu>;
@group(0) @binding(5) var<storage, read_write> smos: array<SmoGpu>;
@group(0) @binding(6) var<storage, read_write> mekfs: array<MekfGpu>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let e = est_params[i];
    var kf = filters[2u * i];
    var ekf = filters[2u * i + 1u];
    var smo = smos[i];
    var mk = mekfs[i];
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let inp = recorded_inputs(p, i, j);
        kf_step(&kf, p, e, inp);
        ekf_step(&ekf, p, e, inp);
        mekf_step(&mk, p, e, inp);
        smo_step(&smo, p, e, inp);
    }
    filters[2u * i] = kf;
    filters[2u * i + 1u] = ekf;
    smos[i] = smo;
    mekfs[i] = mk;
}
