//! Rigid-body dynamics and kinematics, integrated with RK4 (SPEC §2, eq 2.34–2.42).
//! Twin: `shaders/shader/shared/dynamics.wgsl`.

use crate::lvlh;
use crate::params::InstanceParams;
use crate::quaternion::{Quat, add_compensated};
use crate::torques;
use nalgebra::Vector3;

/// Time derivatives of (q_BI, ω_BI) at time t: eq 2.34 and eq 2.42 without wheels,
/// `J ω̇ = −ω × (J ω) + T_gg + T_drag + T_srp + T_mag + T_c`.
pub fn derivatives(
    p: &InstanceParams,
    t_s: f64,
    q_bi: &Quat,
    w_bi: &Vector3<f64>,
    control_nm: &Vector3<f64>,
) -> (Quat, Vector3<f64>) {
    let q_li = lvlh::q_li(&p.orbit, t_s);
    let q_bl = q_bi.mul(&q_li.conj());
    let t_dist = torques::total(&p.orbit, &p.body, &p.torques, q_bi, &q_bl);
    let h = p.body.inertia * w_bi;
    let w_dot = p.body.inertia_inv * (-w_bi.cross(&h) + t_dist + control_nm);
    (q_bi.derivative(w_bi), w_dot)
}

/// One classical RK4 step of length `dt` from time t (stages at t, t+dt/2, t+dt), the stages
/// evaluated at the high part of the attitude and its increment added to the compensated pair
/// (q, q_lo) by [`add_compensated`], which also holds |q| at 1 (RK4 does not by itself). In f32
/// the rounding of a renormalised quaternion walked the truth by ~6e-8 rad a step, a motion the
/// gyro measured but ω_BI did not have: 2–5 % on every estimator's rate-error statistics.
pub fn rk4_step(
    p: &InstanceParams,
    t_s: f64,
    dt: f64,
    q: &Quat,
    q_lo: &Quat,
    w: &Vector3<f64>,
    control_nm: &Vector3<f64>,
) -> (Quat, Quat, Vector3<f64>) {
    let half = 0.5 * dt;
    let (kq1, kw1) = derivatives(p, t_s, q, w, control_nm);
    let (kq2, kw2) = derivatives(p, t_s + half, &q.axpy(1.0, &kq1, half), &(w + kw1 * half), control_nm);
    let (kq3, kw3) = derivatives(p, t_s + half, &q.axpy(1.0, &kq2, half), &(w + kw2 * half), control_nm);
    let (kq4, kw4) = derivatives(p, t_s + dt, &q.axpy(1.0, &kq3, dt), &(w + kw3 * dt), control_nm);
    let sixth = dt / 6.0;
    let q_sum = kq1.axpy(1.0, &kq2, 2.0).axpy(1.0, &kq3, 2.0).axpy(1.0, &kq4, 1.0);
    let (mut hi, mut lo) = (*q, *q_lo);
    add_compensated(&mut hi, &mut lo, &Quat(q_sum.0.map(|c| c * sixth)));
    let w_new = w + (kw1 + 2.0 * kw2 + 2.0 * kw3 + kw4) * sixth;
    (hi, lo, w_new)
}
