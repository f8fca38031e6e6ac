// PD control (eq 2.47–2.48, SPEC §2). Twin of cpu-reference/src/control.rs.
#import quaternion
#import params

/// T_c = −Kp∘q_v,err·sign(q0,err) − Kd∘ω_BL, q_err = q_des⁻¹ ⊗ q_BL, sign(0) = +1.
fn pd_torque(p: TruthParamsGpu, q_bl: vec4<real>, w_bl: vec3<real>) -> vec3<real> {
    let q_err = quat_mul(quat_conj(v4(p.q_des)), q_bl);
    var sgn: real = 1.0;
    if (q_err.x < 0.0) {
        sgn = -1.0;
    }
    var t = -v3(p.kp) * q_err.yzw * sgn - v3(p.kd) * w_bl;
    if (p.saturate != 0.0) {
        let s = v3(p.saturation);
        // Clamp by comparisons (exact in f64 too).
        t = select(t, s, t > s);
        t = select(t, -s, t < -s);
    }
    return t;
}
