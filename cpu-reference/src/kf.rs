//! Linear Kalman filter on x = [q (4); ω (3)] (thesis §3.3.1; SPEC §4).
//! Twin: `shaders/shader/kf.wgsl` (GPU engine issue).
//!
//! F of eq 3.7 frozen at the operating point q = identity, ω = 0, *without* the orbital-rate
//! term: q̇ = ½ Ξ(1) ω = ½ [0; ω], ω̇ = J⁻¹ T_c. F² = 0, so Φ = I + F dt is exact. Measurements
//! y = [ω_gyro; q_BL,m], H = I7 (eq 3.60): the filter takes the gyro's inertial rate for the
//! LVLH-relative rate its kinematics need, the model simplification the thesis's KF makes.
//! Joseph update (eq 3.22), q renormalised.

use crate::ekf::{Filter7, M7, V7, process_noise};
use crate::estimator::StepInputs;
use crate::params::InstanceParams;
use nalgebra::Vector3;

/// Φ = I + F dt with F frozen at (q = 1, ω = 0).
pub fn transition(dt: f64) -> M7 {
    let mut phi = M7::identity();
    for i in 0..3 {
        phi[(1 + i, 4 + i)] = 0.5 * dt;
    }
    phi
}

/// One KF step: x⁻ = Φ x + Γ u (u held), P⁻ = Φ P Φᵀ + Q, then the H = I7 updates.
pub fn step(p: &InstanceParams, f: &mut Filter7, inputs: &StepInputs) {
    let tuning = &p.estimators.kf;
    let dt = p.dt_s;
    let phi = transition(dt);
    let a: Vector3<f64> = p.body.inertia_inv * inputs.control_nm;
    let mut gu = V7::zeros();
    for i in 0..3 {
        gu[1 + i] = 0.25 * a[i] * dt * dt;
        gu[4 + i] = a[i] * dt;
    }
    f.x = phi * f.x + gu;
    f.renormalise();
    f.p = phi * f.p * phi.transpose() + process_noise(tuning, dt);
    f.update_all(p, tuning, inputs);
}
