// Elementary functions from + − × ÷, comparisons and sqrt (SPEC §7, §8).
// Twin of cpu-reference/src/mathfn.rs: same reduction, same coefficients, same order.
// `real` is f32 or f64, chosen when the shader is composed; constants come from constants.rs.

/// Natural logarithm of a positive finite x in [2^-63, 2^63]: exact power-of-two reduction to
/// [√½, √2), then 2 atanh s = 2s Σ s^2k/(2k+1) to s^24, plus e·ln2 in Cody–Waite form.
fn ln_real(x: real) -> real {
    var m = x;
    var e: real = 0.0;
    if (m >= 4294967296.0) { m = m * 2.3283064365386963e-10; e = e + 32.0; }
    if (m >= 65536.0) { m = m * 1.52587890625e-5; e = e + 16.0; }
    if (m >= 256.0) { m = m * 0.00390625; e = e + 8.0; }
    if (m >= 16.0) { m = m * 0.0625; e = e + 4.0; }
    if (m >= 4.0) { m = m * 0.25; e = e + 2.0; }
    if (m >= 2.0) { m = m * 0.5; e = e + 1.0; }
    if (m < 2.3283064365386963e-10) { m = m * 4294967296.0; e = e - 32.0; }
    if (m < 1.52587890625e-5) { m = m * 65536.0; e = e - 16.0; }
    if (m < 0.00390625) { m = m * 256.0; e = e - 8.0; }
    if (m < 0.0625) { m = m * 16.0; e = e - 4.0; }
    if (m < 0.25) { m = m * 4.0; e = e - 2.0; }
    if (m < 0.5) { m = m * 2.0; e = e - 1.0; }
    if (m < real(SQRT_HALF)) {
        m = m * 2.0;
        e = e - 1.0;
    } else if (m >= 2.0 * real(SQRT_HALF)) {
        m = m * 0.5;
        e = e + 1.0;
    }
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    var p: real = INV_25;
    p = p * z + INV_23;
    p = p * z + INV_21;
    p = p * z + INV_19;
    p = p * z + INV_17;
    p = p * z + INV_15;
    p = p * z + INV_13;
    p = p * z + INV_11;
    p = p * z + INV_9;
    p = p * z + INV_7;
    p = p * z + INV_5;
    p = p * z + INV_3;
    p = p * z + 1.0;
    return e * LN2_HI + (e * LN2_LO + 2.0 * s * p);
}

/// sin r for |r| ≤ π/4, Taylor to r^17.
fn sin_poly(r: real) -> real {
    let z = r * r;
    var p: real = SIN_C17;
    p = p * z + SIN_C15;
    p = p * z + SIN_C13;
    p = p * z + SIN_C11;
    p = p * z + SIN_C9;
    p = p * z + SIN_C7;
    p = p * z + SIN_C5;
    p = p * z + SIN_C3;
    return r + r * z * p;
}

/// cos r for |r| ≤ π/4, Taylor to r^16.
fn cos_poly(r: real) -> real {
    let z = r * r;
    var p: real = COS_C16;
    p = p * z + COS_C14;
    p = p * z + COS_C12;
    p = p * z + COS_C10;
    p = p * z + COS_C8;
    p = p * z + COS_C6;
    p = p * z + COS_C4;
    p = p * z + COS_C2;
    return 1.0 + z * p;
}

/// (sin, cos) of the reduced angle r rotated by quadrant q.
fn sincos_quadrant(r: real, q: i32) -> vec2<real> {
    let s = sin_poly(r);
    let c = cos_poly(r);
    switch (q & 3) {
        case 0: { return vec2<real>(s, c); }
        case 1: { return vec2<real>(c, -s); }
        case 2: { return vec2<real>(-s, -c); }
        default: { return vec2<real>(-c, s); }
    }
}

/// (a + b, e) with a + b = s + e exactly (Knuth's TwoSum), per component. `unit` is 1.0 read
/// from a buffer, and each intermediate passes through `real_hold4` (the composer's prelude),
/// which the driver cannot see through: without it Mesa's NIR rewrites (a + b) − a as b and
/// the error term comes out 0 (measured: with a plain multiply by `unit` as the only guard,
/// `two_sum_real(0.5520916, −0.05041077)` returned 0 for −2.2e-8 when its operands were
/// themselves sums of products). Twin of mathfn::two_sum.
fn two_sum4(a: vec4<real>, b: vec4<real>, unit: real) -> array<vec4<real>, 2> {
    let s = real_hold4(a + b, unit);
    let bb = real_hold4(s - a, unit);
    return array<vec4<real>, 2>(s, (a - real_hold4(s - bb, unit)) + (b - bb));
}

/// two_sum4 for one real: (a + b, e) as a vec2; the same guard against folding.
fn two_sum_real(a: real, b: real, unit: real) -> vec2<real> {
    let s = real_hold(a + b, unit);
    let bb = real_hold(s - a, unit);
    return vec2<real>(s, (a - real_hold(s - bb, unit)) + (b - bb));
}

/// (hi, lo) with a = hi + lo exactly, hi the upper half of the significand (Veltkamp's split
/// by REAL_SPLIT, each step held against folding). Twin of mathfn::split.
fn split_real(a: real, unit: real) -> vec2<real> {
    let c = real_hold(REAL_SPLIT * a, unit);
    let hi = real_hold(c - real_hold(c - a, unit), unit);
    return vec2<real>(hi, a - hi);
}

/// (a b, e) with a b = p + e exactly (Dekker's TwoProduct: WGSL's fma need not be fused).
/// Twin of mathfn::two_product.
fn two_product_real(a: real, b: real, unit: real) -> vec2<real> {
    let p = real_hold(a * b, unit);
    let x = split_real(a, unit);
    let y = split_real(b, unit);
    let e1 = real_hold(x.x * y.x - p, unit);
    let e2 = real_hold(e1 + x.x * y.y, unit);
    let e3 = real_hold(e2 + x.y * y.x, unit);
    return vec2<real>(p, e3 + x.y * y.y);
}

/// a · b over four terms as an unevaluated pair (s, e), as accurate as if computed in twice the
/// precision (Dot2: the TwoProducts, a TwoSum cascade, the errors summed in the reference's
/// order). Twin of mathfn::dot2_4.
fn dot2_4(a: vec4<real>, b: vec4<real>, unit: real) -> vec2<real> {
    let p0 = two_product_real(a.x, b.x, unit);
    let p1 = two_product_real(a.y, b.y, unit);
    let p2 = two_product_real(a.z, b.z, unit);
    let p3 = two_product_real(a.w, b.w, unit);
    let s1 = two_sum_real(p0.x, p1.x, unit);
    let s2 = two_sum_real(s1.x, p2.x, unit);
    let s3 = two_sum_real(s2.x, p3.x, unit);
    return vec2<real>(s3.x, ((p0.y + p1.y) + (s1.y + p2.y)) + ((s2.y + p3.y) + s3.y));
}

/// (sin x, cos x) for |x| ≤ 200 rad: Cody–Waite reduction by π/2 in three parts.
fn sincos_real(x: real) -> vec2<real> {
    let k = floor(x * TWO_OVER_PI + 0.5);
    let r = ((x - k * HALF_PI_A) - k * HALF_PI_B) - k * HALF_PI_C;
    return sincos_quadrant(r, i32(k));
}

/// (sin 2πt, cos 2πt) for an angle in turns; the reduction t − k/4 is exact.
fn sincos_turns(t: real) -> vec2<real> {
    let k = floor(4.0 * t + 0.5);
    let r = (t - 0.25 * k) * TWO_PI;
    return sincos_quadrant(r, i32(k));
}

/// atan t for t ∈ [0, 1]: two half-angle reductions, then the series to t^25.
fn atan_unit(t: real) -> real {
    let t1 = t / (1.0 + sqrt(1.0 + t * t));
    let u = t1 / (1.0 + sqrt(1.0 + t1 * t1));
    let z = u * u;
    var p: real = INV_25;
    p = INV_23 - z * p;
    p = INV_21 - z * p;
    p = INV_19 - z * p;
    p = INV_17 - z * p;
    p = INV_15 - z * p;
    p = INV_13 - z * p;
    p = INV_11 - z * p;
    p = INV_9 - z * p;
    p = INV_7 - z * p;
    p = INV_5 - z * p;
    p = INV_3 - z * p;
    p = 1.0 - z * p;
    return 4.0 * (u * p);
}

/// atan2(y, x) for y ≥ 0, x ≥ 0; 0 for (0, 0).
fn atan2_pos(y: real, x: real) -> real {
    if (y <= x) {
        if (x == 0.0) { return 0.0; }
        return atan_unit(y / x);
    }
    return HALF_PI - atan_unit(x / y);
}

/// exp(−x) for x ≥ 0: Cody–Waite by ln 2, Taylor to r^16, exact scaling by 2^−k.
fn exp_neg(x: real) -> real {
    if (x <= 0.0) {
        return 1.0;
    }
    if (x > 1000.0) {
        return 0.0;
    }
    let k = floor(x * INV_LN2 + 0.5);
    let r = (x - k * LN2_HI) - k * LN2_LO;
    var p: real = EXP_C16;
    p = EXP_C15 - r * p;
    p = EXP_C14 - r * p;
    p = EXP_C13 - r * p;
    p = EXP_C12 - r * p;
    p = EXP_C11 - r * p;
    p = EXP_C10 - r * p;
    p = EXP_C9 - r * p;
    p = EXP_C8 - r * p;
    p = EXP_C7 - r * p;
    p = EXP_C6 - r * p;
    p = EXP_C5 - r * p;
    p = EXP_C4 - r * p;
    p = EXP_C3 - r * p;
    p = EXP_C2 - r * p;
    p = 1.0 - r * p;
    var v = 1.0 - r * p;
    var kk = i32(k);
    var f: real = 0.5;
    while (kk > 0) {
        if ((kk & 1) == 1) {
            v = v * f;
        }
        f = f * f;
        kk = kk >> 1u;
    }
    return v;
}
