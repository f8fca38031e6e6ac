// Environmental disturbance torques in body axes (SPEC §2). Twin of cpu-reference/src/torques.rs.
#import quaternion
#import params

/// Gravity gradient, eq 2.56: 3 ω0² n × (J n), n = A(q_BL) e3.
fn torque_gravity_gradient(p: TruthParamsGpu, q_bl: vec4<real>) -> vec3<real> {
    let n = quat_rotate(q_bl, vec3<real>(0.0, 0.0, 1.0));
    return 3.0 * p.omega0 * p.omega0 * cross3(n, mat_vec(p.inertia, n));
}

/// Drag, eq 2.58: r_cp × (−F A(q_BL) e1).
fn torque_drag(p: TruthParamsGpu, q_bl: vec4<real>) -> vec3<real> {
    let f = -p.drag_force * quat_rotate(q_bl, vec3<real>(1.0, 0.0, 0.0));
    return cross3(v3(p.drag_cp), f);
}

/// Solar pressure, eq 2.59: r_cp × (−F A(q_BI) s).
fn torque_solar_pressure(p: TruthParamsGpu, q_bi: vec4<real>) -> vec3<real> {
    let f = -p.srp_force * quat_rotate(q_bi, v3(p.sun_eci));
    return cross3(v3(p.srp_cp), f);
}

/// Magnetic, eq 2.61: D × A(q_BL) (−|B| e2).
fn torque_magnetic(p: TruthParamsGpu, q_bl: vec4<real>) -> vec3<real> {
    let b = quat_rotate(q_bl, vec3<real>(0.0, -p.mag_field, 0.0));
    return cross3(v3(p.mag_dipole), b);
}

/// Sum of the four, gravity gradient scaled.
fn torque_total(p: TruthParamsGpu, q_bi: vec4<real>, q_bl: vec4<real>) -> vec3<real> {
    return p.gg_scale * torque_gravity_gradient(p, q_bl)
        + torque_drag(p, q_bl)
        + torque_solar_pressure(p, q_bi)
        + torque_magnetic(p, q_bl);
}
