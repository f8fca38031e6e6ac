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

/// quat_mul as an unevaluated pair (hi, lo), each component a dot2_4 (as if in twice the
/// precision), where a plain product's rounding does not average out. Twin of Quat::mul_dot2.
fn quat_mul_dot2(q: vec4<real>, p: vec4<real>, unit: real) -> array<vec4<real>, 2> {
    let r0 = dot2_4(vec4<real>(q.x, -q.y, -q.z, -q.w), p, unit);
    let r1 = dot2_4(vec4<real>(q.y, q.x, q.w, -q.z), p, unit);
    let r2 = dot2_4(vec4<real>(q.z, -q.w, q.x, q.y), p, unit);
    let r3 = dot2_4(vec4<real>(q.w, q.z, -q.y, q.x), p, unit);
    return array<vec4<real>, 2>(vec4<real>(r0.x, r1.x, r2.x, r3.x), vec4<real>(r0.y, r1.y, r2.y, r3.y));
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

/// A rotation near the identity as (δ, v), the quaternion (1 − δ, v) with δ = |v|²/(1 + q0):
/// the scalar's distance from 1 to full relative precision, for small rotations applied as a
/// correction to an accurate product (in f32 a plain cos(θ/2) of a 212″-per-axis misalignment
/// lies 7 ulps below 1 and the noise moves it by less than an ulp, so each plain product with it
/// is rounded alike at every step). Twin of quaternion::near_identity.
fn quat_near(q: vec4<real>) -> vec4<real> {
    return vec4<real>(dot(q.yzw, q.yzw) / (1.0 + q.x), q.yzw);
}

/// a ⊗ b of two near-identity rotations (quat_near's form), in that form:
/// δ = δa + δb − δa δb + va·vb, v = va + vb − δa vb − δb va − va × vb. Twin of quaternion::near_mul.
fn quat_near_mul(a: vec4<real>, b: vec4<real>) -> vec4<real> {
    let va = a.yzw;
    let vb = b.yzw;
    return vec4<real>((a.x + b.x) - (a.x * b.x - dot(va, vb)), ((va + vb) - (a.x * vb + b.x * va)) - cross3(va, vb));
}

/// The low part of an attitude held as one quaternion (quaternion::ZERO).
const QUAT_ZERO = vec4<real>(0.0, 0.0, 0.0, 0.0);

/// [c−1; s u] ⊗ q: what composing with δq(φ) adds to q.
fn quat_small_delta(q: vec4<real>, sv: vec3<real>, cm1: real) -> vec4<real> {
    let w = q.yzw;
    return vec4<real>(cm1 * q.x - dot(sv, w), cm1 * w + q.x * sv - cross3(sv, w));
}

/// δq(φ) ⊗ (hi + lo), the attitude held as an unevaluated pair (hi, lo) and added by TwoSum,
/// so the rounding of hi never walks it; returns (hi, lo). Twin of
/// quaternion::rotate_compensated.
fn quat_rotate_compensated(hi: vec4<real>, lo: vec4<real>, phi: vec3<real>, unit: real) -> array<vec4<real>, 2> {
    // δq(φ) = [1 + (c − 1); ½φ + kφ], k = sin(|φ|/2)/|φ| − ½, the exact ½φ and the small kφ
    // apart (quaternion::rotate_compensated says why).
    let a2 = dot(phi, phi);
    var k: real;
    var cm1: real;
    if (a2 < SMALL_ROTATION_MAX_SQ) {
        let x2 = 0.25 * a2;
        k = 0.5 * x2 * (SIN_C3 + x2 * (SIN_C5 + x2 * SIN_C7));
        cm1 = x2 * (COS_C2 + x2 * (COS_C4 + x2 * COS_C6));
    } else {
        let a = sqrt(a2);
        let sc = sincos_real(0.25 * a);
        k = 2.0 * sc.x * sc.y / a - 0.5;
        cm1 = -2.0 * sc.x * sc.x;
    }
    let half = 0.5 * phi;
    let delta = (quat_small_delta(hi, half, cm1) + quat_small_delta(lo, half, cm1)) + quat_small_delta(hi, phi * k, 0.0);
    return quat_add_compensated(hi, lo, delta, unit);
}

/// (hi, lo) + δ for a small increment δ, added by TwoSum with the norm held by a radial term;
/// returns (hi, lo). Twin of quaternion::add_compensated.
fn quat_add_compensated(hi: vec4<real>, lo: vec4<real>, delta: vec4<real>, unit: real) -> array<vec4<real>, 2> {
    let n2 = (hi.x * hi.x + hi.y * hi.y + hi.z * hi.z + hi.w * hi.w - 1.0)
        + 2.0 * (hi.x * lo.x + hi.y * lo.y + hi.z * lo.z + hi.w * lo.w);
    let radial = -0.5 * n2;
    return two_sum4(hi, lo + (delta + radial * hi), unit);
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

/// The rotation vector of a rotation quaternion as (2v, 2v δ), δ = θ/(2|v|) − 1 from the series
/// of asin x / x − 1 for a small rotation. Twin of Quat::rotvec_parts (which says why).
fn quat_rotvec_parts(q_in: vec4<real>) -> array<vec3<real>, 2> {
    let q = quat_canonical(q_in);
    let v = q.yzw;
    let n2 = dot(v, v);
    var d: real;
    if (n2 < SMALL_ROTATION_MAX_SQ) {
        d = n2 * (ASIN_C3 + n2 * (ASIN_C5 + n2 * (ASIN_C7 + n2 * ASIN_C9)));
    } else {
        let n = sqrt(n2);
        d = atan2_pos(n, q.x) / n - 1.0;
    }
    let main = 2.0 * v;
    return array<vec3<real>, 2>(main, main * d);
}

/// Kinematics eq 2.34: q̇ = ½ [0; ω] ⊗ q.
fn quat_derivative(q: vec4<real>, w: vec3<real>) -> vec4<real> {
    return 0.5 * quat_mul(vec4<real>(0.0, w), q);
}

/// (a + a_lo) ⊗ (b + b_lo)⁻¹ with q0 ≥ 0, its vector part from the difference (a − b) ⊗ b⁻¹ so
/// a small rotation keeps its relative precision. Twin of quaternion::relative_rotation.
fn quat_relative(a: vec4<real>, a_lo: vec4<real>, b: vec4<real>, b_lo: vec4<real>) -> vec4<real> {
    let s = a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w;
    var sign: real = 1.0;
    if (s < 0.0) {
        sign = -1.0;
    }
    let d = (sign * a - b) + (sign * a_lo - b_lo);
    return vec4<real>(abs(s), quat_mul(d, quat_conj(b)).yzw);
}

/// 2 atan2(|v|, q0) of a quaternion with q0 ≥ 0.
fn quat_angle(d: vec4<real>) -> real {
    return 2.0 * atan2_pos(norm3(d.yzw), d.x);
}

/// Rotation angle between two attitudes: 2 atan2(|v|, |q0|) of a ⊗ b⁻¹.
fn quat_angle_between(a: vec4<real>, b: vec4<real>) -> real {
    return quat_angle(quat_relative(a, QUAT_ZERO, b, QUAT_ZERO));
}
