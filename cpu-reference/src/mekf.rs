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
//! A constant head bias cannot be told from a misalignment: m_h estimates their composition.

use crate::constants::MAX_HEADS;
use crate::estimator::{StepInputs, all_finite, body_attitude};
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
    /// Error covariance.
    pub p: MN,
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
            p: MN::zeros(),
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

/// The non-identity parts of Φ: the 3×9 attitude block (rows δθ, columns δθ, δβ, δk) and the
/// oscillators' 2×2 rotation [[α, β], [−β, α]] (second order, as the dense Φ of [`transition`]).
pub fn transition_blocks(p: &InstanceParams, w: &Vector3<f64>, dt: f64) -> (SMatrix<f64, 3, 9>, f64, f64) {
    // F's attitude rows: [−[ω×], −I, −diag(ω)]; (F²) in those rows is −[ω×] times them.
    let f_tt = -skew(w);
    let mut f_rows = SMatrix::<f64, 3, 9>::zeros();
    f_rows.fixed_view_mut::<3, 3>(0, 0).copy_from(&f_tt);
    f_rows.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-Matrix3::identity()));
    f_rows.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-Matrix3::from_diagonal(w)));
    let mut blk = f_tt * f_rows * (0.5 * dt * dt) + f_rows * dt;
    for i in 0..3 {
        blk[(i, i)] += 1.0;
    }
    let w0 = p.star_tracker.lf_omega_rad_s;
    (blk, 1.0 - 0.5 * w0 * w0 * dt * dt, w0 * dt)
}

/// P += Q without forming Q (it is diagonal but for the attitude–bias cross terms).
pub fn add_process_noise(pm: &mut MN, p: &InstanceParams, dt: f64) {
    let g = &p.gyro;
    let (sv2, su2) = (g.sigma_v * g.sigma_v, g.sigma_u * g.sigma_u);
    let qm = p.estimators.mekf.q_misalignment * dt;
    for i in 0..3 {
        pm[(i, i)] += sv2 * dt + su2 * dt * dt * dt / 3.0;
        pm[(i, 3 + i)] += -0.5 * su2 * dt * dt;
        pm[(3 + i, i)] += -0.5 * su2 * dt * dt;
        pm[(3 + i, 3 + i)] += su2 * dt;
        for hh in 0..CALIBRATED_HEADS {
            pm[(9 + 3 * hh + i, 9 + 3 * hh + i)] += qm;
        }
    }
}

/// Φ P Φᵀ using Φ's structure: identity outside the attitude rows and the oscillator pairs, so
/// O(N²) instead of two dense O(N³) products. Same result as the dense product to rounding.
pub fn propagate_covariance(pm: &MN, blk: &SMatrix<f64, 3, 9>, alpha: f64, beta: f64) -> MN {
    let mut a = *pm;
    // Rows: A = Φ P.
    for r in 0..3 {
        for j in 0..N {
            let mut acc = 0.0;
            for c in 0..9 {
                acc += blk[(r, c)] * pm[(c, j)];
            }
            a[(r, j)] = acc;
        }
    }
    for hh in 0..CALIBRATED_HEADS {
        for i in 0..3 {
            let (ra, rb) = (LF0 + 6 * hh + i, LF0 + 6 * hh + 3 + i);
            for j in 0..N {
                let (pa, pb) = (pm[(ra, j)], pm[(rb, j)]);
                a[(ra, j)] = alpha * pa + beta * pb;
                a[(rb, j)] = alpha * pb - beta * pa;
            }
        }
    }
    // Columns: B = A Φᵀ.
    let mut b = a;
    for r in 0..3 {
        for i in 0..N {
            let mut acc = 0.0;
            for c in 0..9 {
                acc += a[(i, c)] * blk[(r, c)];
            }
            b[(i, r)] = acc;
        }
    }
    for hh in 0..CALIBRATED_HEADS {
        for k in 0..3 {
            let (ca, cb) = (LF0 + 6 * hh + k, LF0 + 6 * hh + 3 + k);
            for i in 0..N {
                let (xa, xb) = (b[(i, ca)], b[(i, cb)]);
                b[(i, ca)] = alpha * xa + beta * xb;
                b[(i, cb)] = alpha * xb - beta * xa;
            }
        }
    }
    b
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
    m.bias += Vector3::new(dx[3], dx[4], dx[5]);
    m.scale += Vector3::new(dx[6], dx[7], dx[8]);
    for hh in 0..CALIBRATED_HEADS {
        m.mis[hh] += Vector3::new(dx[9 + 3 * hh], dx[10 + 3 * hh], dx[11 + 3 * hh]);
        let a = LF0 + 6 * hh;
        m.lf[hh].0 += Vector3::new(dx[a], dx[a + 1], dx[a + 2]);
        m.lf[hh].1 += Vector3::new(dx[a + 3], dx[a + 4], dx[a + 5]);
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
    let z = relative_rotation(q_si, &ZERO, &predicted_head(p, m, h), &ZERO).to_rotvec();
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
        let (s, c) = crate::mathfn::sincos(p.star_tracker.lf_omega_rad_s * dt);
        for lf in m.lf.iter_mut() {
            *lf = (lf.0 * c + lf.1 * s, lf.1 * c - lf.0 * s);
        }
        let (blk, alpha, beta) = transition_blocks(p, &w, dt);
        m.p = propagate_covariance(&m.p, &blk, alpha, beta);
        add_process_noise(&mut m.p, p, dt);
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
        m.p = m.p - khp - khp.transpose() + k * s * k.transpose();
        m.p = 0.5 * (m.p + m.p.transpose());
        apply(m, &dx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Structured and dense products sum the same terms in other orders: rounding only.
    const STRUCTURED_REL: f64 = 1e-13;

    #[test]
    fn structured_propagation_equals_the_dense_product() {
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
        let (blk, a, b) = transition_blocks(&p, &w, dt);
        let mut fast = propagate_covariance(&pm, &blk, a, b);
        add_process_noise(&mut fast, &p, dt);
        let rel = (dense - fast).abs().max() / dense.abs().max();
        assert!(rel < STRUCTURED_REL, "{rel}");
    }
}
