// Quaternion algebra, SPEC §1 (scalar first: q.x = q0, q.yzw = vector part).
// Twin of cpu-reference/src/quaternion.rs.
#import mathfn

/// a × b from products and differences (no builtin, SPEC §8).
fn cross3(a: vec3<real>, b: vec3<real>) -> vec3<real> {
    return vec3<real>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

/// |v| as sqrt(v·v).
fn norm3(v: vec3<real>) -> real {
    return sqrt(dot(v, v));
}

/// Product of eq 2.30: q ⊗ p = [q0 p0 − v·w ; q0 w + p0 v − v × w].
fn quat_mul(q: vec4<real>, p: vec4<real>) -> vec4<real> {
    let v = q.yzw;
    let w = p.yzw;
    return vec4<real>(q.x * p.x - dot(v, w), q.x * w + p.x * v - cross3(v, w));
}

/// Conjugate (inverse of a unit quaternion).
fn quat_conj(q: vec4<real>) -> vec4<real> {
    return vec4<real>(q.x, -q.yzw);
}

/// q / |q|.
fn quat_normalize(q: vec4<real>) -> vec4<real> {
    let n = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    return q / n;
}

/// The same attitude with q0 ≥ 0.
fn quat_canonical(q: vec4<real>) -> vec4<real> {
    if (q.x < 0.0) {
        return -q;
    }
    return q;
}

/// A(q) x of eq 2.32: (q0² − |v|²) x + 2 (v·x) v − 2 q0 v × x.
fn quat_rotate(q: vec4<real>, x: vec3<real>) -> vec3<real> {
    let v = q.yzw;
    return (q.x * q.x - dot(v, v)) * x + 2.0 * dot(v, x) * v - 2.0 * q.x * cross3(v, x);
}

/// A(q)ᵀ x.
fn quat_rotate_inv(q: vec4<real>, x: vec3<real>) -> vec3<real> {
    return quat_rotate(quat_conj(q), x);
}

/// The frame change exp(−[φ×]) as a quaternion, δq ≈ [1, φ/2].
fn quat_from_rotvec(phi: vec3<real>) -> vec4<real> {
    let angle = norm3(phi);
    if (angle == 0.0) {
        return vec4<real>(1.0, 0.0, 0.0, 0.0);
    }
    let sc = sincos_real(0.5 * angle);
    return vec4<real>(sc.y, phi * (sc.x / angle));
}

/// Rotation vector of q in its q0 ≥ 0 hemisphere.
fn quat_to_rotvec(q_in: vec4<real>) -> vec3<real> {
    let q = quat_canonical(q_in);
    let v = q.yzw;
    let n = norm3(v);
    if (n == 0.0) {
        return vec3<real>(0.0, 0.0, 0.0);
    }
    return v * (2.0 * atan2_pos(n, q.x) / n);
}

/// Kinematics eq 2.34: q̇ = ½ [0; ω] ⊗ q.
fn quat_derivative(q: vec4<real>, w: vec3<real>) -> vec4<real> {
    return 0.5 * quat_mul(vec4<real>(0.0, w), q);
}

/// Rotation angle between two attitudes: 2 atan2(|v|, |q0|) of a ⊗ b⁻¹.
fn quat_angle_between(a: vec4<real>, b: vec4<real>) -> real {
    let d = quat_canonical(quat_mul(a, quat_conj(b)));
    return 2.0 * atan2_pos(norm3(d.yzw), d.x);
}
