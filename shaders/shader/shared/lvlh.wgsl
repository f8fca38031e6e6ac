// Analytic LVLH of a circular orbit (SPEC §1–§2). Twin of cpu-reference/src/lvlh.rs.
#import quaternion
#import params

/// ω_LI in LVLH axes (eq 2.40).
fn omega_li(p: TruthParamsGpu) -> vec3<real> {
    return vec3<real>(0.0, -p.omega0, 0.0);
}

/// q_LI(t) = [cos(ω0 t/2), 0, −sin(ω0 t/2), 0] ⊗ q_LI(0), with the project's own sincos.
fn q_li(p: TruthParamsGpu, t: real) -> vec4<real> {
    let sc = sincos_real(0.5 * p.omega0 * t);
    return quat_mul(vec4<real>(sc.y, 0.0, -sc.x, 0.0), v4(p.q_li0));
}
