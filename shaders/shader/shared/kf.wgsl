// Linear KF: F of eq 3.7 frozen at q = 1, ω = 0, no orbital-rate term (thesis §3.3.1).
// Twin of cpu-reference/src/kf.rs.
#import ekf

/// One KF step: x⁻ = Φ x + Γ u, P⁻ = Φ P Φᵀ + Q, then the H = I7 updates.
fn kf_step(f: ptr<function, Filter7Gpu>, p: TruthParamsGpu, e: EstimatorParamsGpu, inp: StepInputs) {
    let dt = p.dt;
    var phi: array<real, 49>;
    for (var i = 0u; i < 49u; i = i + 1u) {
        phi[i] = select(real(0.0), real(1.0), i % 8u == 0u);
    }
    for (var i = 0u; i < 3u; i = i + 1u) {
        phi[(1u + i) * 7u + 4u + i] = 0.5 * dt;
    }
    let a = mat_vec(p.inertia_inv, inp.control);
    var x = (*f).x;
    var xn: array<real, 7>;
    for (var i = 0u; i < 7u; i = i + 1u) {
        var acc: real = 0.0;
        for (var j = 0u; j < 7u; j = j + 1u) {
            acc = acc + phi[i * 7u + j] * x[j];
        }
        xn[i] = acc;
    }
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
