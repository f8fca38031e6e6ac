//! Elementary functions built only from + − × ÷, comparisons and sqrt (SPEC §7, §8).
//!
//! WGSL's builtin `log`, `sin`, `cos`, `atan` carry no useful accuracy guarantee (and none at all
//! in f64), so everything that feeds the physics or the random normals goes through these
//! range-reduced polynomials instead. `shaders/shader/shared/mathfn.wgsl` is the line-by-line twin:
//! the same reduction, the same coefficients (from [`crate::constants`]), the same evaluation order,
//! so the f64 shaders agree with this module to rounding.

use crate::constants::*;

/// Natural logarithm of a positive finite `x` in [2^-63, 2^63] (SPEC §7, Box–Muller).
///
/// Range reduction by exact power-of-two scaling to m ∈ [√½, √2), then
/// ln m = 2 atanh s = 2s Σ s^2k/(2k+1) with s = (m−1)/(m+1), |s| ≤ 0.172, to s^24,
/// and e·ln 2 added in Cody–Waite form. Error below 2 ulp in f64 over the domain.
pub fn ln(x: f64) -> f64 {
    let mut m = x;
    let mut e = 0.0;
    if m >= 4294967296.0 {
        m *= 2.3283064365386963e-10;
        e += 32.0;
    }
    if m >= 65536.0 {
        m *= 1.52587890625e-5;
        e += 16.0;
    }
    if m >= 256.0 {
        m *= 0.00390625;
        e += 8.0;
    }
    if m >= 16.0 {
        m *= 0.0625;
        e += 4.0;
    }
    if m >= 4.0 {
        m *= 0.25;
        e += 2.0;
    }
    if m >= 2.0 {
        m *= 0.5;
        e += 1.0;
    }
    if m < 2.3283064365386963e-10 {
        m *= 4294967296.0;
        e -= 32.0;
    }
    if m < 1.52587890625e-5 {
        m *= 65536.0;
        e -= 16.0;
    }
    if m < 0.00390625 {
        m *= 256.0;
        e -= 8.0;
    }
    if m < 0.0625 {
        m *= 16.0;
        e -= 4.0;
    }
    if m < 0.25 {
        m *= 4.0;
        e -= 2.0;
    }
    if m < 0.5 {
        m *= 2.0;
        e -= 1.0;
    }
    // m ∈ [0.5, 2): centre it on 1.
    if m < SQRT_HALF {
        m *= 2.0;
        e -= 1.0;
    } else if m >= 2.0 * SQRT_HALF {
        m *= 0.5;
        e += 1.0;
    }
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let mut p = INV_25;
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
    e * LN2_HI + (e * LN2_LO + 2.0 * s * p)
}

/// sin r for |r| ≤ π/4: Taylor to r^17 (truncation below 1e-19).
fn sin_poly(r: f64) -> f64 {
    let z = r * r;
    let mut p = SIN_C17;
    p = p * z + SIN_C15;
    p = p * z + SIN_C13;
    p = p * z + SIN_C11;
    p = p * z + SIN_C9;
    p = p * z + SIN_C7;
    p = p * z + SIN_C5;
    p = p * z + SIN_C3;
    r + r * z * p
}

/// cos r for |r| ≤ π/4: Taylor to r^16 (truncation below 3e-18).
fn cos_poly(r: f64) -> f64 {
    let z = r * r;
    let mut p = COS_C16;
    p = p * z + COS_C14;
    p = p * z + COS_C12;
    p = p * z + COS_C10;
    p = p * z + COS_C8;
    p = p * z + COS_C6;
    p = p * z + COS_C4;
    p = p * z + COS_C2;
    1.0 + z * p
}

/// (sin, cos) of r reduced to |r| ≤ π/4, rotated by quadrant q ∈ {0,1,2,3}.
fn sincos_quadrant(r: f64, q: i32) -> (f64, f64) {
    let s = sin_poly(r);
    let c = cos_poly(r);
    match q & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(a + b, e)` with `a + b = s + e` exactly (Knuth's TwoSum, six additions, any magnitudes):
/// the rounding error of a sum, for compensated accumulation (SPEC §8). Twin: `two_sum4` and
/// `two_sum_real` in mathfn.wgsl, which hold each intermediate through `real_hold` so that no
/// shader compiler folds it.
pub fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `(hi, lo)` with `a = hi + lo` exactly, `hi` holding the upper half of the significand
/// (Veltkamp's split by [`VELTKAMP_SPLIT_F64`]), for [`two_product`]. Twin: `split_real`.
pub fn split(a: f64) -> (f64, f64) {
    let c = VELTKAMP_SPLIT_F64 * a;
    let hi = c - (c - a);
    (hi, a - hi)
}

/// `(a b, e)` with `a b = p + e` exactly (Dekker's TwoProduct from two splits: exact without a
/// fused multiply-add, which WGSL does not guarantee). Twin: `two_product_real`.
pub fn two_product(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

/// Σ aᵢ bᵢ over four terms as an unevaluated pair `(s, e)`, as accurate as if computed in
/// twice the precision (Ogita, Rump & Oishi 2005, Dot2: TwoProducts, a TwoSum cascade `s`, the
/// errors summed in `e`). For products whose rounding would otherwise be a bias (the star
/// tracker's q_S0←B ⊗ q_BI, docs/validation.md). Twin: `dot2_4`.
pub fn dot2_4(a: [f64; 4], b: [f64; 4]) -> (f64, f64) {
    let (p0, e0) = two_product(a[0], b[0]);
    let (p1, e1) = two_product(a[1], b[1]);
    let (p2, e2) = two_product(a[2], b[2]);
    let (p3, e3) = two_product(a[3], b[3]);
    let (s1, f1) = two_sum(p0, p1);
    let (s2, f2) = two_sum(s1, p2);
    let (s3, f3) = two_sum(s2, p3);
    (s3, ((e0 + e1) + (f1 + e2)) + ((f2 + e3) + f3))
}

/// (sin x, cos x) for |x| ≤ 200 rad (orbit phases, low-frequency sinusoids), SPEC §8.
///
/// Cody–Waite reduction by π/2 in three parts (each k·part exact for the stated range in f32),
/// then the polynomials above. Error about 1 ulp in f64 for |x| ≤ 200.
pub fn sincos(x: f64) -> (f64, f64) {
    let k = (x * TWO_OVER_PI + 0.5).floor();
    let r = ((x - k * HALF_PI_A) - k * HALF_PI_B) - k * HALF_PI_C;
    sincos_quadrant(r, k as i32)
}

/// (sin 2πt, cos 2πt) for an angle t in turns, |t| < 2^20; the reduction t − k/4 is exact.
///
/// Used by Box–Muller, whose angle is a uniform in (0, 1).
pub fn sincos_turns(t: f64) -> (f64, f64) {
    let k = (4.0 * t + 0.5).floor();
    let r = (t - 0.25 * k) * TWO_PI;
    sincos_quadrant(r, k as i32)
}

/// atan t for t ∈ [0, 1]: two half-angle reductions t ← t/(1+√(1+t²)) to t ≤ tan(π/16),
/// then the alternating series to t^25 (truncation below 1e-18).
fn atan_unit(t: f64) -> f64 {
    let t1 = t / (1.0 + (1.0 + t * t).sqrt());
    let u = t1 / (1.0 + (1.0 + t1 * t1).sqrt());
    let z = u * u;
    let mut p = INV_25;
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
    4.0 * (u * p)
}

/// atan2(y, x) for y ≥ 0, x ≥ 0 (first quadrant), the only case the models need: half-angles
/// of rotations with the quaternion in its q0 ≥ 0 hemisphere. Returns 0 for (0, 0).
pub fn atan2_pos(y: f64, x: f64) -> f64 {
    if y <= x { if x == 0.0 { 0.0 } else { atan_unit(y / x) } } else { HALF_PI - atan_unit(x / y) }
}

/// exp(−x) for x ≥ 0 (decay factors of the sliding-mode observer's exact discretisation).
///
/// x = k ln 2 + r with |r| ≤ ln2/2 (Cody–Waite), e^−r by Taylor to r^16, then the exact
/// scaling by 2^−k as products of powers of two. Returns 0 beyond x = 1000 and 1 for x ≤ 0.
pub fn exp_neg(x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x > 1000.0 {
        return 0.0;
    }
    let k = (x * INV_LN2 + 0.5).floor();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = EXP_C16;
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
    let mut v = 1.0 - r * p;
    // Multiply by 2^−k, k ≤ 1443, by binary decomposition (each factor exact).
    let mut kk = k as i32;
    let mut f = 0.5;
    while kk > 0 {
        if kk & 1 == 1 {
            v *= f;
        }
        f *= f;
        kk >>= 1;
    }
    v
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulp_err(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)).abs()
    }

    /// Largest relative error of our `ln` against libm, in ulps of the result.
    const LN_ULP: f64 = 4.0;
    /// Absolute error of sin/cos against libm: one ulp of an argument up to π (the libm side
    /// rounds 2πt once) plus one ulp of the result.
    const TRIG_ABS: f64 = 1e-15;
    /// Dot2's bound for the unevaluated pair over four terms, in units of u² Σ|aᵢbᵢ|: γ₄² with
    /// γ₄ ≈ 4u (Ogita, Rump & Oishi 2005), an error bound, not a measurement.
    pub(crate) const DOT2_PAIR_U2: f64 = 16.0;
    /// Absolute error of atan2 against libm: π/2 − atan(x/y) rounds at ulp(π/2) = 2.2e-16, plus
    /// the series' own rounding.
    const ATAN_ABS: f64 = 1e-15;

    #[test]
    fn ln_of_uniform_extremes() {
        let smallest = 0.5 * TWO_POW_M24;
        assert!(ulp_err(ln(smallest), smallest.ln()) < LN_ULP);
        assert_eq!(ln(1.0), 0.0);
        assert!(ulp_err(ln(2.0), std::f64::consts::LN_2) < LN_ULP);
    }

    proptest! {
        #[test]
        fn ln_matches_libm(x in 1e-18f64..1e18) {
            let want = x.ln();
            if want.abs() > 1e-3 {
                prop_assert!(ulp_err(ln(x), want) < LN_ULP, "x={x} {} vs {want}", ln(x));
            } else {
                prop_assert!((ln(x) - want).abs() < 1e-18 + LN_ULP * f64::EPSILON * want.abs());
            }
        }

        #[test]
        fn sincos_matches_libm(x in -200.0f64..200.0) {
            let (s, c) = sincos(x);
            prop_assert!((s - x.sin()).abs() < TRIG_ABS * x.abs().max(1.0));
            prop_assert!((c - x.cos()).abs() < TRIG_ABS * x.abs().max(1.0));
        }

        #[test]
        fn sincos_turns_matches_libm(t in 0.0f64..1.0) {
            let (s, c) = sincos_turns(t);
            // Reference angle reduced exactly (t − round(t) is exact) before libm sees it.
            let a = std::f64::consts::TAU * (t - t.round());
            prop_assert!((s - a.sin()).abs() < TRIG_ABS);
            prop_assert!((c - a.cos()).abs() < TRIG_ABS);
        }

        #[test]
        fn atan2_matches_libm(y in 0.0f64..10.0, x in 0.0f64..10.0) {
            prop_assert!((atan2_pos(y, x) - y.atan2(x)).abs() < ATAN_ABS);
        }
    }

    proptest! {
        /// Dekker's TwoProduct is exact: its error is the fused multiply-add's a b − p.
        #[test]
        fn two_product_is_exact(a in -1e6f64..1e6, b in -1e6f64..1e6) {
            let (p, e) = two_product(a, b);
            prop_assert_eq!(p, a * b);
            prop_assert_eq!(e, a.mul_add(b, -p));
        }

        /// Dot2's pair is the exact dot product to a few units of u² (Ogita, Rump & Oishi:
        /// γ₄² Σ|aᵢbᵢ| with γ₄ ≈ 4u), for full-precision inputs whose TwoProduct errors are
        /// not zero: the residual s + e − Σ aᵢbᵢ is formed exactly, as an expansion.
        #[test]
        fn dot2_is_the_dot_product_to_u_squared(
            a in proptest::array::uniform4(-1.0f64..1.0),
            b in proptest::array::uniform4(-1.0f64..1.0),
        ) {
            let (s, e) = dot2_4(a, b);
            let mag: f64 = (0..4).map(|i| (a[i] * b[i]).abs()).sum();
            let tol = DOT2_PAIR_U2 * f64::EPSILON * f64::EPSILON * mag + f64::MIN_POSITIVE;
            prop_assert!(dot_residual(a, b, s, e).abs() <= tol, "{s} + {e} for {a:?}·{b:?}");
        }
    }

    /// (s + e) − Σ aᵢbᵢ, exactly up to the final rounding: each product exact as a TwoProduct
    /// pair (`two_product_is_exact`), every term added to a nonoverlapping expansion by TwoSum
    /// (Shewchuk's grow-expansion), the expansion summed last.
    pub(crate) fn dot_residual(a: [f64; 4], b: [f64; 4], s: f64, e: f64) -> f64 {
        let mut terms = vec![s, e];
        for i in 0..4 {
            let (p, q) = two_product(a[i], b[i]);
            terms.push(-p);
            terms.push(-q);
        }
        let mut h: Vec<f64> = Vec::new();
        for x in terms {
            let mut q = x;
            let mut next = Vec::with_capacity(h.len() + 1);
            for &c in &h {
                let (t, err) = two_sum(q, c);
                if err != 0.0 {
                    next.push(err);
                }
                q = t;
            }
            next.push(q);
            h = next;
        }
        h.iter().sum()
    }

    /// The residual helper sees a plain dot product's rounding: the test above can fail.
    #[test]
    fn a_plain_dot_product_misses_by_more_than_u_squared() {
        let (a, b) = ([0.1, 0.2, 0.3, 0.4], [0.7, -0.3, 0.9, -0.6]);
        let plain: f64 = (0..4).map(|i| a[i] * b[i]).sum();
        let mag: f64 = (0..4).map(|i| (a[i] * b[i]).abs()).sum();
        assert!(dot_residual(a, b, plain, 0.0).abs() > DOT2_PAIR_U2 * f64::EPSILON * f64::EPSILON * mag);
    }

    #[test]
    fn exp_neg_matches_libm() {
        for i in 0..20000 {
            let x = f64::from(i) * 0.037;
            let want = (-x).exp();
            if want > 1e-300 {
                assert!(ulp_err(exp_neg(x), want) < 4.0, "x={x}: {} vs {want}", exp_neg(x));
            }
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-1.0), 1.0);
        assert_eq!(exp_neg(2000.0), 0.0);
    }

    #[test]
    fn atan2_small_angles_keep_relative_accuracy() {
        for &y in &[1e-12, 1e-9, 3e-6, 1e-3] {
            let got = atan2_pos(y, 1.0);
            assert!(ulp_err(got, y.atan2(1.0)) < 4.0, "{y}");
        }
    }
}
