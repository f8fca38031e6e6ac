// Linear KF: F of eq 3.7 frozen at q = 1, ω = 0, no orbital-rate term (thesis §3.3.1).
// Twin of cpu-reference/src/kf.rs.
#import ekf

/// One KF step: x⁻ = Φ x + Γ u, P⁻ = Φ P Φᵀ + Q, then the H = I7 updates.
fn kf_step(f: ptr<function, Filter7Gpu>, p: TruthParamsGpu, e: EstimatorParamsGpu, inp: StepInputs) {
    let dt = p.dt;
    var phi = kf_phi(dt);
    let a = mat_vec(p.inertia_inv, inp.control);
    var xn = mat_vec7(&phi, (*f).x);
    for (var i = 0u; i < 3u; i = i + 1u) {
        xn[1u + i] = xn[1u + i] + 0.25 * a[i] * dt * dt;
        xn[4u + i] = xn[4u + i] + a[i] * dt;
    }
    (*f).x = xn;
    filter7_renormalise(f);
    var pp = (*f).p;
    (*f).p = sandwich7(&phi, &pp);
    filter7_add_q(f, e.kf, dt);
    filter7_update_all(f, p, e.kf, inp);
}
