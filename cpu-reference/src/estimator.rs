//! What every estimator is fed at a step, and the measurement preprocessing they share (SPEC §4):
//! star-tracker quaternions mapped to the body with the nominal mount, the hemisphere of each
//! measured quaternion chosen to match the prediction before a residual is formed.

use crate::constants::MAX_HEADS;
use crate::lvlh;
use crate::params::InstanceParams;
use crate::quaternion::Quat;
use nalgebra::Vector3;

/// The inputs of one estimator step k → k+1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInputs {
    /// Time at the end of the step, s.
    pub t_s: f64,
    /// Control torque commanded over the step (known to every estimator), body axes, N m.
    pub control_nm: Vector3<f64>,
    /// Gyro sample at the end of the step (mean rate over its interval), rad/s.
    pub gyro: Option<Vector3<f64>>,
    /// Measured q_SI of each head at the end of the step.
    pub heads: [Option<Quat>; MAX_HEADS as usize],
}

/// The model the EKF and the SMO propagate (eq 3.54 with B u, SPEC §4), as (q̇_BL, ω̇_BI):
/// Euler's equations with the known control torque, J ω̇ = −ω × (J ω) + u, and the kinematics
/// of q_BL with the rate relative to LVLH, q̇ = ½[0; ω_BI] ⊗ q − ½ q ⊗ [0; ω_LI]
/// (= ½[0; ω_BL] ⊗ q with ω_BL = ω_BI − A(q_BL) ω_LI). Twin: `lvlh_model` in estimator.wgsl.
pub fn lvlh_model(
    p: &InstanceParams,
    q: &Quat,
    w: &Vector3<f64>,
    control_nm: &Vector3<f64>,
) -> (Quat, Vector3<f64>) {
    let w_li = Quat::from_parts(0.0, lvlh::omega_li(&p.orbit));
    let qd = q.derivative(w).axpy(1.0, &q.mul(&w_li), -0.5);
    let j = &p.body.inertia;
    (qd, p.body.inertia_inv * (-w.cross(&(j * w)) + control_nm))
}

/// A head's measurement mapped to the body with its nominal mount: q_BI,m = q_S0←B⁻¹ ⊗ q_SI,m.
pub fn body_attitude(p: &InstanceParams, head: usize, q_si: &Quat) -> Quat {
    p.star_tracker.heads[head].q_s0b.conj().mul(q_si)
}

/// The same, relative to LVLH at time t: q_BL,m = q_BI,m ⊗ q_LI(t)⁻¹.
pub fn body_lvlh_attitude(p: &InstanceParams, head: usize, q_si: &Quat, t_s: f64) -> Quat {
    body_attitude(p, head, q_si).mul(&lvlh::q_li(&p.orbit, t_s).conj())
}

/// `q` or `−q`, whichever lies in the hemisphere of `reference` (4-vector dot product ≥ 0).
pub fn match_hemisphere(q: &Quat, reference: &Quat) -> Quat {
    let d: f64 = (0..4).map(|i| q.0[i] * reference.0[i]).sum();
    if d < 0.0 { q.neg() } else { *q }
}

/// Mean of the available heads' q_BL measurements (hemisphere-aligned to `reference`,
/// normalised), for estimators that take one attitude measurement per step.
pub fn mean_body_lvlh(p: &InstanceParams, inputs: &StepInputs, reference: &Quat) -> Option<Quat> {
    let mut sum = [0.0; 4];
    let mut n = 0;
    for h in 0..p.star_tracker.n_heads as usize {
        if let Some(q) = inputs.heads[h] {
            let m = match_hemisphere(&body_lvlh_attitude(p, h, &q, inputs.t_s), reference);
            for i in 0..4 {
                sum[i] += m.0[i];
            }
            n += 1;
        }
    }
    (n > 0).then(|| Quat(sum).normalized())
}

/// Whether every component is finite.
pub fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}
