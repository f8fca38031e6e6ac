//! Sliding-mode observer (thesis §3.4.2, eq 3.54–3.59; SPEC §4). Twin: `shaders/shader/smo.wgsl`
//! (GPU engine issue).
//!
//! `ẋ̂ = f(x̂) + B u + H (y − ŷ) + K sat((y − ŷ)/φ)` with x = [ω_BI (3); q_BL (4)], f of eq 3.54
//! (Euler's equations and the kinematics of q_BL with the rate relative to LVLH, ω_BL =
//! ω_BI − A(q_BL) ω_LI: eq 3.54 writes ω for both, docs/model.md), B = [J⁻¹; 0], y the gyro rate
//! and the heads' mean q_BL, and the quaternion error taken multiplicatively (eq 3.59):
//! z = vec(q_m ⊗ q̂⁻¹).
//!
//! Discretisation (SPEC §4 on stiffness). Inside the boundary layer the injection gain is
//! H + K/φ ≈ 3333 s⁻¹ at the thesis gains, so explicit Euler at 0.1 s would need dt < 0.6 ms.
//! Each step is split: the model f + B u is integrated by RK4, then the injection is applied
//! as the *exact* flow of the scalar ODE ė = −h e − k sat(e/φ) over dt, per component, with the
//! measurement held over the step. That flow is monotone and never overshoots zero, so the
//! observer is stable for every h, k ≥ 0 and φ > 0 (a gain sweep cannot make it blow up), and
//! it equals the continuous observer's correction for the held measurement. The q0 gain is not
//! used: the multiplicative error has three independent components (z), whose gains are those of
//! q1..q3.

use crate::estimator::{StepInputs, all_finite, lvlh_model, mean_body_lvlh};
use crate::mathfn;
use crate::params::InstanceParams;
use crate::quaternion::{Quat, ZERO, relative_rotation};
use nalgebra::Vector3;

/// Observer state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Smo {
    /// Rate estimate, rad/s.
    pub w: Vector3<f64>,
    /// Attitude estimate q_BL.
    pub q: Quat,
}

impl Smo {
    /// Whether the state is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(self.w.as_slice()) && all_finite(&self.q.0)
    }
}

/// The exact solution at time t of ė = −h e − k sat(e/φ), e(0) = e0 (h, k ≥ 0, φ > 0).
pub fn relax(e0: f64, h: f64, k: f64, phi: f64, t: f64) -> f64 {
    let s = if e0 < 0.0 { -1.0 } else { 1.0 };
    let mut a = e0.abs();
    let mut t_left = t;
    if a > phi {
        // Outside the layer: ȧ = −h a − k until a reaches φ.
        if h > 0.0 {
            let c = k / h;
            let t_hit = mathfn::ln((a + c) / (phi + c)) / h;
            if t_hit >= t_left {
                return s * ((a + c) * mathfn::exp_neg(h * t_left) - c);
            }
            t_left -= t_hit;
        } else if k > 0.0 {
            let t_hit = (a - phi) / k;
            if t_hit >= t_left {
                return s * (a - k * t_left);
            }
            t_left -= t_hit;
        } else {
            return e0;
        }
        a = phi;
    }
    // Inside the layer: ȧ = −(h + k/φ) a.
    s * a * mathfn::exp_neg((h + k / phi) * t_left)
}

/// Eq 3.54 plus B u, the EKF's model ([`lvlh_model`]), as (ω̇, q̇).
fn model(p: &InstanceParams, w: &Vector3<f64>, q: &Quat, u: &Vector3<f64>) -> (Vector3<f64>, Quat) {
    let (qd, wd) = lvlh_model(p, q, w, u);
    (wd, qd)
}

/// One SMO step k → k+1.
pub fn step(p: &InstanceParams, o: &mut Smo, inputs: &StepInputs) {
    let g = &p.estimators.smo;
    let n = p.estimators.smo_substeps.max(1);
    let h = p.dt_s / f64::from(n);
    let u = inputs.control_nm;
    for _ in 0..n {
        let (a1, b1) = model(p, &o.w, &o.q, &u);
        let (a2, b2) = model(p, &(o.w + a1 * (0.5 * h)), &o.q.axpy(1.0, &b1, 0.5 * h), &u);
        let (a3, b3) = model(p, &(o.w + a2 * (0.5 * h)), &o.q.axpy(1.0, &b2, 0.5 * h), &u);
        let (a4, b4) = model(p, &(o.w + a3 * h), &o.q.axpy(1.0, &b3, h), &u);
        o.w += (a1 + 2.0 * a2 + 2.0 * a3 + a4) * (h / 6.0);
        let qs = b1.axpy(1.0, &b2, 2.0).axpy(1.0, &b3, 2.0).axpy(1.0, &b4, 1.0);
        o.q = o.q.axpy(1.0, &qs, h / 6.0).normalized();
    }
    let dt = p.dt_s;
    if let Some(w_m) = inputs.gyro {
        for i in 0..3 {
            let e = relax(w_m[i] - o.w[i], g.luenberger[i], g.switching[i], g.boundary_layer, dt);
            o.w[i] = w_m[i] - e;
        }
    }
    if let Some(q_m) = mean_body_lvlh(p, inputs, &o.q) {
        // z = vec(q_m ⊗ q̂⁻¹) in the q̃0 ≥ 0 hemisphere; relax it, then rebuild q̂ from q_m.
        let qt = relative_rotation(&q_m, &ZERO, &o.q, &ZERO);
        let mut z = qt.vector();
        for i in 0..3 {
            z[i] = relax(z[i], g.luenberger[4 + i], g.switching[4 + i], g.boundary_layer, dt);
        }
        let n2 = z.norm_squared().min(1.0);
        let qt_new = Quat::from_parts((1.0 - n2).sqrt(), z);
        o.q = qt_new.conj().mul(&q_m).normalized();
    }
}
