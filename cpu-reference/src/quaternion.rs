//! Quaternion algebra in the SPEC §1 convention: scalar first, passive attitude matrix
//! (eq 2.32), product of eq 2.30 so that `A(q ⊗ p) = A(q) A(p)`, and `q_C←A = q_C←B ⊗ q_B←A`.
//! Twin: `shaders/shader/shared/quaternion.wgsl`.

use crate::constants::{
    ASIN_C3, ASIN_C5, ASIN_C7, ASIN_C9, COS_C2, COS_C4, COS_C6, SIN_C3, SIN_C5, SIN_C7, SMALL_ROTATION_MAX_SQ,
};
use crate::mathfn;
use nalgebra::{Matrix3, Vector3};

/// A quaternion `[q0, q1, q2, q3]`, scalar first (SPEC §1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat(pub [f64; 4]);

/// Skew matrix `[v×]` with `[v×] w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat([1.0, 0.0, 0.0, 0.0]);

    /// From scalar part and vector part.
    pub fn from_parts(q0: f64, v: Vector3<f64>) -> Self {
        Quat([q0, v.x, v.y, v.z])
    }

    /// Scalar part q0.
    pub fn scalar(&self) -> f64 {
        self.0[0]
    }

    /// Vector part [q1, q2, q3].
    pub fn vector(&self) -> Vector3<f64> {
        Vector3::new(self.0[1], self.0[2], self.0[3])
    }

    /// Euclidean norm |q|.
    pub fn norm(&self) -> f64 {
        let q = &self.0;
        (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt()
    }

    /// q / |q|.
    pub fn normalized(&self) -> Self {
        let n = self.norm();
        Quat(self.0.map(|c| c / n))
    }

    /// Conjugate = inverse for a unit quaternion: [q0, −v].
    pub fn conj(&self) -> Self {
        let q = &self.0;
        Quat([q[0], -q[1], -q[2], -q[3]])
    }

    /// −q (the same attitude).
    pub fn neg(&self) -> Self {
        Quat(self.0.map(|c| -c))
    }

    /// The same attitude with q0 ≥ 0 (reporting and residual hemisphere only, SPEC §1).
    pub fn canonical(&self) -> Self {
        if self.0[0] < 0.0 { self.neg() } else { *self }
    }

    /// Product of eq 2.30: `q ⊗ p = [q0 p0 − v·w ; q0 w + p0 v − v × w]`.
    pub fn mul(&self, p: &Quat) -> Quat {
        let (q0, v) = (self.scalar(), self.vector());
        let (p0, w) = (p.scalar(), p.vector());
        Quat::from_parts(q0 * p0 - v.dot(&w), q0 * w + p0 * v - v.cross(&w))
    }

    /// [`Quat::mul`] as an unevaluated pair `(hi, lo)`, each component a [`mathfn::dot2_4`]: the
    /// product as if computed in twice the precision. Where a plain f32 product's rounding does
    /// not average out (docs/validation.md): the star tracker's q_S0←B ⊗ q_BI and the MEKF's
    /// prediction of it. Twin: `quat_mul_dot2`.
    pub fn mul_dot2(&self, p: &Quat) -> (Quat, Quat) {
        let [q0, q1, q2, q3] = self.0;
        let b = p.0;
        let r = [
            mathfn::dot2_4([q0, -q1, -q2, -q3], b),
            mathfn::dot2_4([q1, q0, q3, -q2], b),
            mathfn::dot2_4([q2, -q3, q0, q1], b),
            mathfn::dot2_4([q3, q2, -q1, q0], b),
        ];
        (Quat(r.map(|c| c.0)), Quat(r.map(|c| c.1)))
    }

    /// Passive attitude matrix of eq 2.32: `A(q) = (q0² − |v|²) I + 2 v vᵀ − 2 q0 [v×]`.
    pub fn to_matrix(&self) -> Matrix3<f64> {
        let (q0, v) = (self.scalar(), self.vector());
        Matrix3::identity() * (q0 * q0 - v.dot(&v)) + 2.0 * v * v.transpose() - 2.0 * q0 * skew(&v)
    }

    /// `A(q) x`: a vector's components in the target frame, from those in the source frame.
    pub fn rotate(&self, x: &Vector3<f64>) -> Vector3<f64> {
        let (q0, v) = (self.scalar(), self.vector());
        (q0 * q0 - v.dot(&v)) * x + 2.0 * v.dot(x) * v - 2.0 * q0 * v.cross(x)
    }

    /// `A(q)ᵀ x`: components in the source frame from those in the target frame.
    pub fn rotate_inv(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.conj().rotate(x)
    }

    /// Rotation by angle |φ| about φ/|φ|, as the frame change `A = exp(−[φ×])` (so that
    /// `δq(φ) ≈ [1, φ/2]`); exact for any |φ| ≤ 200 rad.
    pub fn from_rotvec(phi: &Vector3<f64>) -> Quat {
        let angle = phi.norm();
        if angle == 0.0 {
            return Quat::IDENTITY;
        }
        let (s, c) = mathfn::sincos(0.5 * angle);
        Quat::from_parts(c, phi * (s / angle))
    }

    /// The rotation vector of q, taken in the q0 ≥ 0 hemisphere (inverse of `from_rotvec`).
    pub fn to_rotvec(&self) -> Vector3<f64> {
        let q = self.canonical();
        let v = q.vector();
        let n = v.norm();
        if n == 0.0 {
            return Vector3::zeros();
        }
        v * (2.0 * mathfn::atan2_pos(n, q.scalar()) / n)
    }

    /// The rotation vector of a rotation quaternion (unit, any hemisphere) as two parts (2v,
    /// 2v·δ), δ = θ/(2|v|) − 1, whose sum is [`Quat::to_rotvec`]. 2v is exact; δ (|v|²/6 for a
    /// small rotation) comes from the series of asin x / x − 1 below
    /// [`SMALL_ROTATION_MAX_SQ`] instead of a factor 2θ/(2|v|) ≈ 2 rounded whole: for a slowly
    /// varying rotation (a gyro's interval during a slew) that factor's rounding stays put from
    /// sample to sample, in f32 a scale error of up to 6e-8 that the MEKF read as a
    /// scale-factor and misalignment offset common to every run (docs/validation.md). Twin:
    /// `quat_rotvec_parts` in quaternion.wgsl.
    pub fn rotvec_parts(&self) -> (Vector3<f64>, Vector3<f64>) {
        let q = self.canonical();
        let v = q.vector();
        let n2 = v.norm_squared();
        let main = v * 2.0;
        let d = if n2 < SMALL_ROTATION_MAX_SQ {
            n2 * (ASIN_C3 + n2 * (ASIN_C5 + n2 * (ASIN_C7 + n2 * ASIN_C9)))
        } else {
            let n = n2.sqrt();
            mathfn::atan2_pos(n, q.scalar()) / n - 1.0
        };
        (main, main * d)
    }

    /// Kinematics, eq 2.34–2.36: `q̇ = ½ Ω(ω) q = ½ [0; ω] ⊗ q`, ω in the body (target) axes.
    pub fn derivative(&self, omega: &Vector3<f64>) -> Quat {
        let w = Quat::from_parts(0.0, *omega);
        Quat(w.mul(self).0.map(|c| 0.5 * c))
    }

    /// Rotation angle between two attitudes, `2 atan2(|v|, |q0|)` of `self ⊗ other⁻¹`, rad.
    pub fn angle_to(&self, other: &Quat) -> f64 {
        relative_rotation(self, &ZERO, other, &ZERO).angle()
    }

    /// The rotation angle `2 atan2(|v|, q0)` of a quaternion with q0 ≥ 0, rad.
    pub fn angle(&self) -> f64 {
        2.0 * mathfn::atan2_pos(self.vector().norm(), self.scalar())
    }

    /// Componentwise a·self + b·other (RK4 stage combination).
    pub fn axpy(&self, a: f64, other: &Quat, b: f64) -> Quat {
        Quat(std::array::from_fn(|i| a * self.0[i] + b * other.0[i]))
    }
}

/// Zero: the low part of an attitude held as one quaternion.
pub const ZERO: Quat = Quat([0.0; 4]);

/// (a + a_lo) ⊗ (b + b_lo)⁻¹ in the q0 ≥ 0 hemisphere, for nearby attitudes a and b (an
/// estimate and the truth, a measurement and its prediction, two gyro samples), each given as a
/// compensated pair (low part [`ZERO`] for a plain quaternion). Its vector part is taken from
/// the difference, vec(a ⊗ b⁻¹) = vec((a − b) ⊗ b⁻¹) (vec(b ⊗ b⁻¹) = 0 for any b), and a − b of
/// nearby quaternions is exact in floating point, so a small rotation keeps its relative
/// precision instead of an ulp of a unit quaternion's components (6e-8 rad in f32: as large as
/// the gyro's ARW over a 0.1-s sample, 0.6 % of an MEKF's 2″ error). The scalar part is |a·b|
/// (it only needs its relative precision). Twin: `quat_relative` in quaternion.wgsl.
pub fn relative_rotation(a: &Quat, a_lo: &Quat, b: &Quat, b_lo: &Quat) -> Quat {
    let (x, y) = (&a.0, &b.0);
    let s = x[0] * y[0] + x[1] * y[1] + x[2] * y[2] + x[3] * y[3];
    let sign = if s < 0.0 { -1.0 } else { 1.0 };
    let d = Quat(std::array::from_fn(|i| (sign * x[i] - y[i]) + (sign * a_lo.0[i] - b_lo.0[i])));
    Quat::from_parts(s.abs(), d.mul(&b.conj()).vector())
}

/// A rotation near the identity as `[δ, v]`, the quaternion (1 − δ, v) with δ = |v|²/(1 + q0):
/// the scalar's distance from 1 to full relative precision. For the star tracker's chain of
/// small rotations, applied as a small correction to the accurate mount product (in f32 a plain
/// cos(θ/2) of a 212″-per-axis misalignment, |θ| ≈ 1.8e-3 rad, lies 7 ulps below 1 and the noise
/// moves it by less than an ulp, so each plain product with it is rounded alike at every step).
/// Twin: `quat_near`.
pub fn near_identity(q: &Quat) -> [f64; 4] {
    let v = q.vector();
    [v.dot(&v) / (1.0 + q.0[0]), v.x, v.y, v.z]
}

/// a ⊗ b of two rotations in [`near_identity`]'s form, in that form:
/// δ = δa + δb − δa δb + va·vb, v = va + vb − δa vb − δb va − va × vb. Twin: `quat_near_mul`.
pub fn near_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    let va = Vector3::new(a[1], a[2], a[3]);
    let vb = Vector3::new(b[1], b[2], b[3]);
    let v = ((va + vb) - (a[0] * vb + b[0] * va)) - va.cross(&vb);
    [(a[0] + b[0]) - (a[0] * b[0] - va.dot(&vb)), v.x, v.y, v.z]
}

/// (hi, lo) ← hi + lo + δ for a small increment δ, the attitude held as the unevaluated sum of
/// two quaternions (`lo` below half an ulp of `hi`), added per component by TwoSum
/// ([`mathfn::two_sum`]) so that the rounding of `hi` is kept in `lo` instead of walking the
/// attitude. The norm is held at 1 by adding −½(|q|² − 1) q, a radial term that rotates
/// nothing however coarsely |q|² is rounded. Used for the truth's RK4 step and the MEKF's
/// compositions ([`rotate_compensated`]). Twin: `quat_add_compensated` in quaternion.wgsl.
pub fn add_compensated(hi: &mut Quat, lo: &mut Quat, delta: &Quat) {
    let (h, l) = (hi.0, lo.0);
    let n2 = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2] + h[3] * h[3] - 1.0)
        + 2.0 * (h[0] * l[0] + h[1] * l[1] + h[2] * l[2] + h[3] * l[3]);
    let radial = -0.5 * n2;
    for i in 0..4 {
        let (s, e) = mathfn::two_sum(h[i], l[i] + (delta.0[i] + radial * h[i]));
        hi.0[i] = s;
        lo.0[i] = e;
    }
}

/// δq(φ) ⊗ (hi + lo) for a small rotation φ, the attitude a compensated pair: written as q + Δ
/// with Δ = [c−1; s u] ⊗ q (c − 1 = −2 sin²(|φ|/4), so it keeps its relative precision) and
/// added by [`add_compensated`], the composition loses nothing to the rounding of `hi`. In f32
/// that rounding walk is what moved the MEKF's ensemble statistics by 4–15 % from f64 (a
/// 1e-7-rad correction is below half an ulp of a component of 0.5); with this form they agree
/// to a few 1e-3 (docs/validation.md). Twin: `quat_rotate_compensated` in quaternion.wgsl.
pub fn rotate_compensated(hi: &mut Quat, lo: &mut Quat, phi: &Vector3<f64>) {
    // δq(φ) = [1 + (c − 1); ½φ + kφ], k = sin(|φ|/2)/|φ| − ½: the exact ½φ and the small kφ
    // enter the increment apart. Rounded together, s u = ½φ(1 − |φ|²/24) is ½φ plus a few ulps
    // whose fraction hardly changes between gyro samples of a slew, a rotation 5e-8 too large in
    // f32 at 3.5e-3 rad a step; kept apart, 3e-9.
    let a2 = phi.norm_squared();
    let (k, cm1) = if a2 < SMALL_ROTATION_MAX_SQ {
        let x2 = 0.25 * a2;
        (0.5 * x2 * (SIN_C3 + x2 * (SIN_C5 + x2 * SIN_C7)), x2 * (COS_C2 + x2 * (COS_C4 + x2 * COS_C6)))
    } else {
        let a = a2.sqrt();
        let (s4, c4) = mathfn::sincos(0.25 * a);
        (2.0 * s4 * c4 / a - 0.5, -2.0 * s4 * s4)
    };
    let delta = |q: &Quat, sv: &Vector3<f64>, cm1: f64| {
        let (q0, w) = (q.scalar(), q.vector());
        Quat::from_parts(cm1 * q0 - sv.dot(&w), w * cm1 + sv * q0 - sv.cross(&w))
    };
    let half = phi * 0.5;
    let (dh, dl, dk) = (delta(hi, &half, cm1), delta(lo, &half, cm1), delta(hi, &(phi * k), 0.0));
    add_compensated(hi, lo, &Quat(std::array::from_fn(|i| (dh.0[i] + dl.0[i]) + dk.0[i])));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strategies::{rotvec, unit_quat};
    use proptest::prelude::*;

    /// Identities below hold to rounding: a few ulps of unit-sized quantities.
    const ALGEBRA_EPS: f64 = 1e-14;

    /// The compensated composition equals δq(φ) ⊗ q to the rounding of the plain product
    /// (a few ulps of unit-sized components).
    const PAIR_EPS: f64 = 1e-15;

    proptest! {
        #[test]
        fn relative_rotation_is_the_canonical_product(a in unit_quat(), b in unit_quat()) {
            let want = a.mul(&b.conj()).canonical();
            let got = relative_rotation(&a, &ZERO, &b, &ZERO);
            prop_assert!((0..4).all(|i| (got.0[i] - want.0[i]).abs() < ALGEBRA_EPS), "{got:?} {want:?}");
        }

        #[test]
        fn compensated_rotation_is_the_product(q in unit_quat(), phi in rotvec(0.1)) {
            let want = Quat::from_rotvec(&phi).mul(&q);
            let (mut hi, mut lo) = (q, ZERO);
            rotate_compensated(&mut hi, &mut lo, &phi);
            prop_assert!((0..4).all(|i| (hi.0[i] + lo.0[i] - want.0[i]).abs() < PAIR_EPS), "{hi:?} {want:?}");
            prop_assert!((0..4).all(|i| lo.0[i].abs() <= 0.5 * f64::EPSILON * hi.0[i].abs().max(f64::MIN_POSITIVE) + 1e-300));
        }
    }

    /// near_mul's vector part against the plain product's: both round terms of the size of the
    /// small rotations (≤ 4e-3 rad here), so a few ulps of those, 1e-17.
    const NEAR_VEC_EPS: f64 = 1e-17;
    /// near_mul's δ against 2 sin²(θ/4): a sum of terms of the size of δa + δb that may cancel,
    /// so a few ulps of (|a| + |b|)²/8: 8 ulps.
    const NEAR_DELTA_ULPS: f64 = 8.0;

    proptest! {
        /// The near-identity form composes as the quaternion product, and keeps 1 − q0 to its
        /// own relative precision where the plain product's scalar has only an absolute one.
        #[test]
        fn near_identity_products_are_the_product(a in rotvec(2e-3), b in rotvec(2e-3)) {
            let (qa, qb) = (Quat::from_rotvec(&a), Quat::from_rotvec(&b));
            let want = qa.mul(&qb);
            let d = near_mul(&near_identity(&qa), &near_identity(&qb));
            prop_assert!((1..4).all(|i| (d[i] - want.0[i]).abs() < NEAR_VEC_EPS), "{d:?} {want:?}");
            // 1 − q0 = 2 sin²(θ/4), from the angle of the product; δ is a sum of terms of
            // the size of δa + δb that may cancel, so its error is a few ulps of those.
            let theta = want.to_rotvec().norm();
            let delta = 2.0 * (0.25 * theta).sin().powi(2);
            let scale = (a.norm() + b.norm()).powi(2) / 8.0;
            prop_assert!((d[0] - delta).abs() <= NEAR_DELTA_ULPS * f64::EPSILON * scale, "{} vs {delta}", d[0]);
        }

        /// mul_dot2's pair is the exact product to Dot2's bound (each component's residual
        /// formed exactly), its rows those of `mul`.
        #[test]
        fn dot2_product_is_the_product(q in unit_quat(), p in unit_quat()) {
            let want = q.mul(&p);
            let (hi, lo) = q.mul_dot2(&p);
            prop_assert!((0..4).all(|i| (hi.0[i] + lo.0[i] - want.0[i]).abs() < PAIR_EPS), "{hi:?} {want:?}");
            let [q0, q1, q2, q3] = q.0;
            let rows = [[q0, -q1, -q2, -q3], [q1, q0, q3, -q2], [q2, -q3, q0, q1], [q3, q2, -q1, q0]];
            for (c, row) in rows.iter().enumerate() {
                let r = crate::mathfn::tests::dot_residual(*row, p.0, hi.0[c], lo.0[c]);
                // Σ|aᵢbᵢ| ≤ 4 for unit factors.
                let tol = crate::mathfn::tests::DOT2_PAIR_U2 * f64::EPSILON * f64::EPSILON * 4.0;
                prop_assert!(r.abs() <= tol, "component {c}: {r:e}");
            }
            // The pair is not normalised (Dot2's cascade): lo is the roundings of terms ≤ 1.
            prop_assert!((0..4).all(|i| lo.0[i].abs() <= 4.0 * f64::EPSILON));
        }
    }

    /// Rotations far below an ulp of the components: 10⁵ steps of 1e-17 rad about z. Composed
    /// as plain quaternions each is rounded away (the attitude does not move); as a compensated
    /// pair their sum, 1e-12 rad, is kept to the precision of the steps.
    #[test]
    fn compensated_composition_keeps_rotations_below_an_ulp() {
        let q0 = Quat([0.5, 0.5, 0.5, 0.5]);
        let step = Vector3::new(0.0, 0.0, 1e-17);
        let (mut hi, mut lo, mut plain) = (q0, ZERO, q0);
        for _ in 0..100_000 {
            rotate_compensated(&mut hi, &mut lo, &step);
            plain = Quat::from_rotvec(&step).mul(&plain).normalized();
        }
        let total = relative_rotation(&hi, &lo, &q0, &ZERO).to_rotvec();
        // Measured: 2.0e-16 relative on z, exactly 0 on x and y.
        assert!((total.z - 1e-12).abs() < 1e-12 * 1e-15 && total.xy().norm() == 0.0, "{total}");
        assert_eq!(relative_rotation(&plain, &ZERO, &q0, &ZERO).to_rotvec().norm(), 0.0);
    }

    proptest! {
        #[test]
        fn matrix_of_product_is_product_of_matrices(q in unit_quat(), p in unit_quat()) {
            let lhs = q.mul(&p).to_matrix();
            let rhs = q.to_matrix() * p.to_matrix();
            prop_assert!((lhs - rhs).abs().max() < ALGEBRA_EPS);
        }

        #[test]
        fn negated_quaternion_is_the_same_attitude(q in unit_quat()) {
            prop_assert!((q.neg().to_matrix() - q.to_matrix()).abs().max() < ALGEBRA_EPS);
        }

        #[test]
        fn product_with_inverse_is_identity(q in unit_quat()) {
            let e = q.mul(&q.conj());
            prop_assert!((e.0[0] - 1.0).abs() < ALGEBRA_EPS);
            prop_assert!(e.vector().norm() < ALGEBRA_EPS);
            let e = q.conj().mul(&q);
            prop_assert!((e.0[0] - 1.0).abs() < ALGEBRA_EPS && e.vector().norm() < ALGEBRA_EPS);
        }

        #[test]
        fn matrix_is_orthonormal_and_rotate_agrees(q in unit_quat(), x in rotvec(10.0)) {
            let a = q.to_matrix();
            prop_assert!((a * a.transpose() - Matrix3::identity()).abs().max() < ALGEBRA_EPS);
            prop_assert!((a.determinant() - 1.0).abs() < ALGEBRA_EPS);
            prop_assert!((q.rotate(&x) - a * x).norm() < ALGEBRA_EPS * 10.0);
            prop_assert!((q.rotate_inv(&x) - a.transpose() * x).norm() < ALGEBRA_EPS * 10.0);
        }

        #[test]
        // |φ| < π (1.8·√3 = 3.12), where the rotation vector is unique.
        fn rotvec_round_trip(phi in rotvec(1.8)) {
            let q = Quat::from_rotvec(&phi);
            prop_assert!((q.norm() - 1.0).abs() < ALGEBRA_EPS);
            prop_assert!((q.to_rotvec() - phi).norm() < 1e-13);
        }

        /// The two parts sum to the rotation vector on both sides of SMALL_ROTATION_MAX_SQ
        /// (|v| = 0.01, θ ≈ 0.02 rad): rotvec(0.02) reaches |φ| = 0.035, past it.
        #[test]
        fn rotvec_parts_sum_to_the_rotation_vector(phi in rotvec(0.02), big in rotvec(1.8)) {
            for phi in [phi, big] {
                let q = Quat::from_rotvec(&phi);
                let (main, small) = q.rotvec_parts();
                prop_assert_eq!(main, q.canonical().vector() * 2.0);
                let want = q.to_rotvec();
                prop_assert!((main + small - want).norm() <= ALGEBRA_EPS * want.norm().max(1e-300), "{} {}", main + small, want);
            }
        }

        /// Eq 3.61's composition order: each factor is applied after the one on its right, so
        /// q_C←A = q_C←B ⊗ q_B←A maps A-components to C-components through B.
        #[test]
        fn composition_order_of_eq_3_61(q_ba in unit_quat(), q_cb in unit_quat(), x in rotvec(5.0)) {
            let q_ca = q_cb.mul(&q_ba);
            let through_b = q_cb.rotate(&q_ba.rotate(&x));
            prop_assert!((q_ca.rotate(&x) - through_b).norm() < ALGEBRA_EPS * 10.0);
        }
    }

    #[test]
    fn small_rotation_is_passive_about_its_axis() {
        // A frame rotated by +θ about z sees a fixed x-vector at −θ: A = Rz(θ)ᵀ-passive.
        let th = 0.3f64;
        let q = Quat::from_rotvec(&Vector3::new(0.0, 0.0, th));
        let x = q.rotate(&Vector3::x());
        assert!((x - Vector3::new(th.cos(), -th.sin(), 0.0)).norm() < 1e-15);
    }

    #[test]
    fn derivative_matches_omega_matrix_of_eq_2_36() {
        let q = Quat([0.5, 0.5, -0.5, 0.5]);
        let w = Vector3::new(0.1, -0.2, 0.3);
        // Eq 2.36: q̇0 = −½ ωᵀ v, v̇ = ½ (q0 ω − ω × v).
        let d = q.derivative(&w);
        let v = q.vector();
        assert!((d.0[0] + 0.5 * w.dot(&v)).abs() < 1e-16);
        assert!((d.vector() - 0.5 * (q.0[0] * w - w.cross(&v))).norm() < 1e-16);
    }
}
