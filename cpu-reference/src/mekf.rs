//! Multiplicative extended Kalman filter with star-tracker calibration (Markley & Crassidis 2014
//! ch. 6–7; beyond the thesis, SPEC §4). Twin: `shaders/shader/mekf.wgsl` (GPU engine issue).
//!
//! Error state (27): δθ (attitude, body axes), δβ (gyro bias), δk (gyro scale factors), the
//! misalignment m_h of heads 0 and 1 (rotation vectors in sensor axes; a third head is used with
//! its nominal mount and not calibrated), and each calibrated head's low-frequency error as a
//! harmonic oscillator at the orbital rate per sensor axis, (a, b) with ȧ = ω0 b, ḃ = −ω0 a,
//! a being the error (Table 3.1's error is exactly such a sinusoid). Without those 12 states the
//! slow error, treated as white, made the filter overconfident: ensemble NEES of the 15 other
//! states 130–340 instead of 15 (case 2, 24 runs); with them it is consistent. The gyro is the propagation model:
//! ω̂ = (ω_m − β̂) ⊘ (1 + k̂), q̂ ← δq(ω̂ Δt) ⊗ q̂, with the sample taken as the mean rate over the
//! step (SPEC §3); every composition of q̂ (propagation and correction) is compensated, the
//! attitude held as a pair of quaternions, so that f32 keeps it to the precision of the small
//! rotations, not of a unit quaternion's components. δθ̇ = −[ω̂×] δθ − δβ − diag(ω̂) δk − η_v, δβ̇ = η_u.
//! Each head gives a 3-component update: z = rotvec(q_SI,m ⊗ (δq(m̂_h) ⊗ q_S0←B ⊗ q̂_BI)⁻¹)
//! ≈ A(q_S0←B) δθ + δm_h + δa_h + noise, with R from the rate-dependent noise table; the
//! misalignment states may carry a random walk (default 0). The covariance update is the
//! Joseph form written as P − KHP − (KHP)ᵀ + K S Kᵀ (identical for any K, O(n²m)).
//! The covariance, like the attitude, is a compensated pair P = p + p_lo: propagation
//! (Φ P Φᵀ + Q − P = E + Eᵀ + E Dᵀ + Q with D = Φ − I, E = D P) and each Joseph update are
//! computed as increments on the upper triangle, added by TwoSum and mirrored, so the rounding
//! of p is never a step's error. In f32 that rounding, repeated 10⁵ times an hour, walked the
//! weakly observable misalignment combinations until P lost positive definiteness (27-state
//! NEES off by a factor up to 300 after an hour of case 1). The calibration states (bias,
//! scale factors, misalignments, oscillators) are pairs as well, and the oscillators rotate by
//! increments with c − 1 kept to its precision (docs/validation.md, the f32 table).
//! A constant head bias cannot be told from a misalignment: m_h estimates their composition.

use crate::constants::MAX_HEADS;
use crate::estimator::{StepInputs, all_finite, body_attitude};
use crate::mathfn::two_sum;
use crate::params::InstanceParams;
use crate::quaternion::{Quat, ZERO, relative_rotation, rotate_compensated, skew};
use crate::star_tracker;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Number of error states (shared constant MEKF_N).
pub const N: usize = crate::constants::MEKF_N as usize;
/// First low-frequency state of head h: a at LF0 + 6h, b at LF0 + 6h + 3 (MEKF_LF0).
pub const LF0: usize = crate::constants::MEKF_LF0 as usize;
/// Heads whose misalignment is estimated (MEKF_CAL_HEADS).
pub const CALIBRATED_HEADS: usize = crate::constants::MEKF_CAL_HEADS as usize;
/// N×N.
pub type MN = SMatrix<f64, N, N>;
/// N-vector.
pub type VN = SVector<f64, N>;

/// MEKF state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mekf {
    /// Whether it has been initialised (at the first star-tracker measurement).
    pub initialised: bool,
    /// q̂_BI: the high part of the attitude, q̂ = q + q_lo ([`crate::quaternion::rotate_compensated`]).
    pub q: Quat,
    /// The attitude's low part: the rounding the compositions of `q` left, below half an ulp of it.
    pub q_lo: Quat,
    /// Gyro bias estimate, rad/s.
    pub bias: Vector3<f64>,
    /// Scale-factor estimate.
    pub scale: Vector3<f64>,
    /// Misalignment estimate of each calibrated head (sensor axes, rad).
    pub mis: [Vector3<f64>; CALIBRATED_HEADS],
    /// Low-frequency error oscillator of each calibrated head: (a, b) per sensor axis, rad.
    pub lf: [(Vector3<f64>, Vector3<f64>); CALIBRATED_HEADS],
    /// Low parts of bias, scale, misalignments and oscillators: each of those states is a
    /// compensated pair, hi + lo, every increment added by TwoSum (module doc).
    pub bias_lo: Vector3<f64>,
    /// Scale factors' low part.
    pub scale_lo: Vector3<f64>,
    /// Misalignments' low parts.
    pub mis_lo: [Vector3<f64>; CALIBRATED_HEADS],
    /// Oscillators' low parts.
    pub lf_lo: [(Vector3<f64>, Vector3<f64>); CALIBRATED_HEADS],
    /// Error covariance: the high part of P = p + p_lo (symmetric; what the metrics read).
    pub p: MN,
    /// The covariance's low part: the rounding the increments of `p` left (symmetric).
    pub p_lo: MN,
    /// Last corrected rate ω̂, rad/s.
    pub w: Vector3<f64>,
}

impl Default for Mekf {
    fn default() -> Self {
        Self {
            initialised: false,
            q: Quat::IDENTITY,
            q_lo: ZERO,
            bias: Vector3::zeros(),
            scale: Vector3::zeros(),
            mis: [Vector3::zeros(); CALIBRATED_HEADS],
            lf: [(Vector3::zeros(), Vector3::zeros()); CALIBRATED_HEADS],
            bias_lo: Vector3::zeros(),
            scale_lo: Vector3::zeros(),
            mis_lo: [Vector3::zeros(); CALIBRATED_HEADS],
            lf_lo: [(Vector3::zeros(), Vector3::zeros()); CALIBRATED_HEADS],
            p: MN::zeros(),
            p_lo: MN::zeros(),
            w: Vector3::zeros(),
        }
    }
}

impl Mekf {
    /// Whether state and covariance are finite.
    pub fn is_finite(&self) -> bool {
        all_finite(&self.q.0)
            && all_finite(self.bias.as_slice())
            && all_finite(self.scale.as_slice())
            && all_finite(self.p.as_slice())
            && all_finite(self.p_lo.as_slice())
    }

    /// Initialise from the first measurement of any head (attitude from its nominal mount).
    fn initialise(&mut self, p: &InstanceParams, inputs: &StepInputs) {
        let Some(h) = (0..p.star_tracker.n_heads as usize).find(|&h| inputs.heads[h].is_some()) else {
            return;
        };
        let t = &p.estimators.mekf;
        self.q = body_attitude(p, h, &inputs.heads[h].unwrap()).normalized();
        self.q_lo = ZERO;
        self.p = MN::zeros();
        self.p_lo = MN::zeros();
        for i in 0..3 {
            self.p[(i, i)] = t.p0_attitude_rad * t.p0_attitude_rad;
            self.p[(3 + i, 3 + i)] = t.p0_bias_rad_s * t.p0_bias_rad_s;
            self.p[(6 + i, 6 + i)] = t.p0_scale_factor * t.p0_scale_factor;
            for hh in 0..CALIBRATED_HEADS {
                let s = t.p0_misalignment_rad[hh];
                self.p[(9 + 3 * hh + i, 9 + 3 * hh + i)] = s * s;
                let v = t.lf_variance[hh][i];
                self.p[(LF0 + 6 * hh + i, LF0 + 6 * hh + i)] = v;
                self.p[(LF0 + 6 * hh + 3 + i, LF0 + 6 * hh + 3 + i)] = v;
            }
        }
        self.initialised = true;
    }
}

/// Transition matrix and process noise over dt at the corrected rate ω̂ (second-order Φ), dense.
pub fn transition(p: &InstanceParams, w: &Vector3<f64>, dt: f64) -> (MN, MN) {
    (transition_dense(p, w, dt), process_noise(p, dt))
}

/// Dense second-order Φ = I + F dt + ½ F² dt² (the definition; tests compare against it).
pub fn transition_dense(p: &InstanceParams, w: &Vector3<f64>, dt: f64) -> MN {
    let mut f = MN::zeros();
    f.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(w)));
    f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-Matrix3::identity()));
    f.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-Matrix3::from_diagonal(w)));
    let w0 = p.star_tracker.lf_omega_rad_s;
    for hh in 0..CALIBRATED_HEADS {
        let a = LF0 + 6 * hh;
        f.fixed_view_mut::<3, 3>(a, a + 3).copy_from(&(Matrix3::identity() * w0));
        f.fixed_view_mut::<3, 3>(a + 3, a).copy_from(&(Matrix3::identity() * -w0));
    }
    MN::identity() + f * dt + f * f * (0.5 * dt * dt)
}

/// Discrete process noise over dt: ARW/RRW on attitude and bias, random walk on misalignments.
pub fn process_noise(p: &InstanceParams, dt: f64) -> MN {
    let g = &p.gyro;
    let t = &p.estimators.mekf;
    let (sv2, su2) = (g.sigma_v * g.sigma_v, g.sigma_u * g.sigma_u);
    let mut q = MN::zeros();
    for i in 0..3 {
        q[(i, i)] = sv2 * dt + su2 * dt * dt * dt / 3.0;
        q[(i, 3 + i)] = -0.5 * su2 * dt * dt;
        q[(3 + i, i)] = -0.5 * su2 * dt * dt;
        q[(3 + i, 3 + i)] = su2 * dt;
        for hh in 0..CALIBRATED_HEADS {
            q[(9 + 3 * hh + i, 9 + 3 * hh + i)] = t.q_misalignment * dt;
        }
    }
    q
}

/// The non-zero parts of D = Φ − I: the 3×9 attitude block (rows δθ, columns δθ, δβ, δk) and
/// the oscillators' 2×2 [[α − 1, β], [−β, α − 1]] (second order, as the dense Φ of
/// [`transition`]); returned as (D's block, α − 1, β), each computed without the 1 so that it
/// keeps its relative precision.
pub fn transition_blocks(p: &InstanceParams, w: &Vector3<f64>, dt: f64) -> (SMatrix<f64, 3, 9>, f64, f64) {
    // F's attitude rows: [−[ω×], −I, −diag(ω)]; (F²) in those rows is −[ω×] times them.
    let f_tt = -skew(w);
    let mut f_rows = SMatrix::<f64, 3, 9>::zeros();
    f_rows.fixed_view_mut::<3, 3>(0, 0).copy_from(&f_tt);
    f_rows.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-Matrix3::identity()));
    f_rows.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-Matrix3::from_diagonal(w)));
    let dblk = f_tt * f_rows * (0.5 * dt * dt) + f_rows * dt;
    let w0 = p.star_tracker.lf_omega_rad_s;
    (dblk, -0.5 * w0 * w0 * dt * dt, w0 * dt)
}

pub use crate::constants::{
    mekf_moved_by_propagation as moved_by_propagation, mekf_propagation_touches as propagation_touches,
};

/// The increment Φ P Φᵀ + Q − P, using Φ's structure (D = Φ − I non-zero only in the attitude
/// rows and the oscillator pairs): with E = D P, the increment is E + Eᵀ + E Dᵀ + Q, O(N²).
/// Computed on the upper triangle (i ≤ j) and mirrored; zero where
/// [`propagation_touches`] is false. `dblk, am1, beta` from [`transition_blocks`].
pub fn propagation_increment(
    pm: &MN,
    dblk: &SMatrix<f64, 3, 9>,
    am1: f64,
    beta: f64,
    p: &InstanceParams,
    dt: f64,
) -> MN {
    // E = D P, rows D moves (zero elsewhere).
    let mut e = MN::zeros();
    for r in 0..3 {
        for j in 0..N {
            let mut acc = 0.0;
            for c in 0..9 {
                acc += dblk[(r, c)] * pm[(c, j)];
            }
            e[(r, j)] = acc;
        }
    }
    for hh in 0..CALIBRATED_HEADS {
        for i in 0..3 {
            let (ra, rb) = (LF0 + 6 * hh + i, LF0 + 6 * hh + 3 + i);
            for j in 0..N {
                e[(ra, j)] = am1 * pm[(ra, j)] + beta * pm[(rb, j)];
                e[(rb, j)] = am1 * pm[(rb, j)] - beta * pm[(ra, j)];
            }
        }
    }
    // (E Dᵀ)(i, j) for rows i, j that D moves.
    let edt = |i: usize, j: usize| -> f64 {
        if j < 3 {
            let mut acc = 0.0;
            for c in 0..9 {
                acc += e[(i, c)] * dblk[(j, c)];
            }
            acc
        } else if (j - LF0) % 6 < 3 {
            am1 * e[(i, j)] + beta * e[(i, j + 3)]
        } else {
            am1 * e[(i, j)] - beta * e[(i, j - 3)]
        }
    };
    let g = &p.gyro;
    let (sv2, su2) = (g.sigma_v * g.sigma_v, g.sigma_u * g.sigma_u);
    let qm = p.estimators.mekf.q_misalignment * dt;
    let mut d = MN::zeros();
    for i in 0..N {
        for j in i..N {
            if !propagation_touches(i, j) {
                continue;
            }
            let mut v = e[(i, j)] + e[(j, i)];
            if moved_by_propagation(i) && moved_by_propagation(j) {
                v += edt(i, j);
            }
            if i < 3 && j == i {
                v += sv2 * dt + su2 * dt * dt * dt / 3.0;
            }
            if i < 3 && j == 3 + i {
                v += -0.5 * su2 * dt * dt;
            }
            if (3..6).contains(&i) && j == i {
                v += su2 * dt;
            }
            if (9..LF0).contains(&i) && j == i {
                v += qm;
            }
            d[(i, j)] = v;
            d[(j, i)] = v;
        }
    }
    d
}

/// (p, p_lo) += d at the upper-triangle entries `touched` names, each by TwoSum, mirrored:
/// the covariance as a compensated pair (module doc).
pub fn add_increment(m: &mut Mekf, d: &MN, touched: impl Fn(usize, usize) -> bool) {
    for i in 0..N {
        for j in i..N {
            if !touched(i, j) {
                continue;
            }
            let (s, e) = two_sum(m.p[(i, j)], m.p_lo[(i, j)] + d[(i, j)]);
            m.p[(i, j)] = s;
            m.p_lo[(i, j)] = e;
            m.p[(j, i)] = s;
            m.p_lo[(j, i)] = e;
        }
    }
}

/// The estimated head errors δq(â_h) ⊗ δq(m̂_h) (identity for an uncalibrated head).
fn head_correction(m: &Mekf, h: usize) -> Quat {
    if h < CALIBRATED_HEADS {
        Quat::from_rotvec(&m.lf[h].0).mul(&Quat::from_rotvec(&m.mis[h]))
    } else {
        Quat::IDENTITY
    }
}

/// Predicted q_SI of head h: δq(â_h) ⊗ δq(m̂_h) ⊗ q_S0←B ⊗ q̂_BI (the order of eq 3.61).
pub fn predicted_head(p: &InstanceParams, m: &Mekf, h: usize) -> Quat {
    head_correction(m, h).mul(&p.star_tracker.heads[h].q_s0b).mul(&m.q)
}

/// Apply an error-state correction and reset it.
fn apply(m: &mut Mekf, dx: &VN) {
    let dth = Vector3::new(dx[0], dx[1], dx[2]);
    rotate_compensated(&mut m.q, &mut m.q_lo, &dth);
    let d3 = |k: usize| Vector3::new(dx[k], dx[k + 1], dx[k + 2]);
    add_compensated3(&mut m.bias, &mut m.bias_lo, &d3(3));
    add_compensated3(&mut m.scale, &mut m.scale_lo, &d3(6));
    for hh in 0..CALIBRATED_HEADS {
        add_compensated3(&mut m.mis[hh], &mut m.mis_lo[hh], &d3(9 + 3 * hh));
        let a = LF0 + 6 * hh;
        add_compensated3(&mut m.lf[hh].0, &mut m.lf_lo[hh].0, &d3(a));
        add_compensated3(&mut m.lf[hh].1, &mut m.lf_lo[hh].1, &d3(a + 3));
    }
}

/// (hi, lo) += d per component by TwoSum: a state held as a compensated pair.
pub fn add_compensated3(hi: &mut Vector3<f64>, lo: &mut Vector3<f64>, d: &Vector3<f64>) {
    for i in 0..3 {
        let (s, e) = two_sum(hi[i], lo[i] + d[i]);
        hi[i] = s;
        lo[i] = e;
    }
}

/// The oscillators' rotation over one gyro period by θ = ω0 Δt: (a, b) += ((c − 1) a + s b,
/// (c − 1) b − s a), compensated, with c − 1 = −2 sin²(θ/2) so that it keeps its precision (in
/// f32, cos θ rounds to 1 for θ ≈ 1e-4 and the amplitude grew by θ²/2 per step).
pub fn rotate_oscillators(m: &mut Mekf, theta: f64) {
    let (sh, ch) = crate::mathfn::sincos(0.5 * theta);
    let (s, cm1) = (2.0 * sh * ch, -2.0 * sh * sh);
    for hh in 0..CALIBRATED_HEADS {
        let (a, b) = m.lf[hh];
        add_compensated3(&mut m.lf[hh].0, &mut m.lf_lo[hh].0, &(a * cm1 + b * s));
        add_compensated3(&mut m.lf[hh].1, &mut m.lf_lo[hh].1, &(b * cm1 - a * s));
    }
}

/// The residual, measurement matrix and noise of head h's measurement `q_si`.
pub fn head_update_terms(
    p: &InstanceParams,
    m: &Mekf,
    h: usize,
    q_si: &Quat,
    rate_rad_s: f64,
) -> (Vector3<f64>, SMatrix<f64, 3, N>, Matrix3<f64>) {
    // z = rotvec(q_SI ⊗ (corr ⊗ mount ⊗ q̂)⁻¹), formed as rotvec(r₀ ⊗ corr⁻¹) with
    // r₀ = q_SI ⊗ (mount ⊗ q̂)⁻¹ from the difference (q̂'s low part included): two small
    // rotations, so no rounding of the slowly varying corr ⊗ mount (an f32 ulp, 3e-8 rad, that
    // stays put between steps and biased the misalignment estimates) enters the residual.
    // mount ⊗ q̂ is a Dot2 pair: a plain f32 product's rounding stays put in nadir hold too.
    let mount = p.star_tracker.heads[h].q_s0b;
    let (pred, pred_lo) = mount.mul_dot2(&m.q);
    let pred_lo = Quat(std::array::from_fn(|i| pred_lo.0[i] + mount.mul(&m.q_lo).0[i]));
    let r0 = relative_rotation(q_si, &ZERO, &pred, &pred_lo);
    let z = r0.mul(&head_correction(m, h).conj()).to_rotvec();
    let mut hm = SMatrix::<f64, 3, N>::zeros();
    let mount = p.star_tracker.heads[h].q_s0b;
    hm.fixed_view_mut::<3, 3>(0, 0).copy_from(&head_correction(m, h).mul(&mount).to_matrix());
    if h < CALIBRATED_HEADS {
        hm.fixed_view_mut::<3, 3>(0, 9 + 3 * h).copy_from(&Matrix3::identity());
        hm.fixed_view_mut::<3, 3>(0, LF0 + 6 * h).copy_from(&Matrix3::identity());
    }
    let st = &p.star_tracker;
    let sigma = star_tracker::noise_sigma(st, &st.heads[h], rate_rad_s);
    let r = Matrix3::from_diagonal(&sigma.component_mul(&sigma));
    (z, hm, r)
}

/// One MEKF step k → k+1: propagate with the gyro sample, then one update per head.
pub fn step(p: &InstanceParams, m: &mut Mekf, inputs: &StepInputs) {
    if !m.initialised {
        m.initialise(p, inputs);
        return;
    }
    let dt = p.dt_s * f64::from(p.gyro.period_steps);
    if let Some(w_m) = inputs.gyro {
        let w = (w_m - m.bias).component_div(&(Vector3::repeat(1.0) + m.scale));
        m.w = w;
        rotate_compensated(&mut m.q, &mut m.q_lo, &(w * dt));
        rotate_oscillators(m, p.star_tracker.lf_omega_rad_s * dt);
        let (dblk, am1, beta) = transition_blocks(p, &w, dt);
        let d = propagation_increment(&m.p, &dblk, am1, beta, p, dt);
        add_increment(m, &d, propagation_touches);
    }
    let rate = m.w.norm();
    for h in 0..(p.star_tracker.n_heads as usize).min(MAX_HEADS as usize) {
        let Some(q_si) = inputs.heads[h] else { continue };
        let (z, hm, r) = head_update_terms(p, m, h, &q_si, rate);
        let s = hm * m.p * hm.transpose() + r;
        let Some(s_inv) = s.try_inverse() else { continue };
        let pht = m.p * hm.transpose();
        let k = pht * s_inv;
        let dx = k * z;
        let khp = k * pht.transpose();
        let d = -khp - khp.transpose() + k * s * k.transpose();
        add_increment(m, &d, |_, _| true);
        apply(m, &dx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Structured increment and dense product sum the same terms in other orders: rounding only.
    const STRUCTURED_REL: f64 = 1e-13;

    #[test]
    fn the_structured_increment_equals_the_dense_product() {
        let mut p = crate::params::tests_support::instance();
        p.star_tracker.lf_omega_rad_s = 1.1e-3;
        let w = Vector3::new(0.1, -0.2, 0.3);
        let dt = 0.1;
        // A full, symmetric positive definite covariance.
        let l = MN::from_fn(|i, j| {
            if j <= i { ((i * 7 + j * 3) % 11) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 } } else { 0.0 }
        });
        let pm = l * l.transpose();
        let (phi, q) = transition(&p, &w, dt);
        let dense = phi * pm * phi.transpose() + q;
        let (dblk, am1, beta) = transition_blocks(&p, &w, dt);
        let fast = pm + propagation_increment(&pm, &dblk, am1, beta, &p, dt);
        let rel = (dense - fast).abs().max() / dense.abs().max();
        assert!(rel < STRUCTURED_REL, "{rel}");
    }
}
