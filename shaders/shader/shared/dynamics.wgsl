// Rigid-body dynamics and kinematics with RK4 (SPEC §2). Twin of cpu-reference/src/dynamics.rs.
#import lvlh
#import torques

/// Time derivatives of (q_BI, ω_BI): eq 2.34 and J ω̇ = −ω × (J ω) + T_dist + T_c.
struct Deriv {
    q: vec4<real>,
    w: vec3<real>,
}

fn derivatives(p: TruthParamsGpu, t: real, q_bi: vec4<real>, w_bi: vec3<real>, u: vec3<real>) -> Deriv {
    let qli = q_li(p, t);
    let q_bl = quat_mul(q_bi, quat_conj(qli));
    let t_dist = torque_total(p, q_bi, q_bl);
    let h = mat_vec(p.inertia, w_bi);
    let w_dot = mat_vec(p.inertia_inv, -cross3(w_bi, h) + t_dist + u);
    return Deriv(quat_derivative(q_bi, w_bi), w_dot);
}

/// The state after an RK4 step: the attitude as a compensated pair (q, q_lo), the rate.
struct Rk4State {
    q: vec4<real>,
    q_lo: vec4<real>,
    w: vec3<real>,
}

/// One RK4 step from t, the attitude increment added to the compensated pair (q, q_lo).
fn rk4_step(p: TruthParamsGpu, t: real, dt: real, q: vec4<real>, q_lo: vec4<real>, w: vec3<real>, u: vec3<real>) -> Rk4State {
    let half = 0.5 * dt;
    let k1 = derivatives(p, t, q, w, u);
    let k2 = derivatives(p, t + half, q + k1.q * half, w + k1.w * half, u);
    let k3 = derivatives(p, t + half, q + k2.q * half, w + k2.w * half, u);
    let k4 = derivatives(p, t + dt, q + k3.q * dt, w + k3.w * dt, u);
    let sixth = dt / 6.0;
    let q_sum = k1.q + 2.0 * k2.q + 2.0 * k3.q + k4.q;
    let qp = quat_add_compensated(q, q_lo, q_sum * sixth, p.unit);
    let w_new = w + (k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w) * sixth;
    return Rk4State(qp[0], qp[1], w_new);
}
