//! PD attitude control (eq 2.47–2.48, SPEC §2). Twin: `shaders/shader/shared/control.wgsl`.
//!
//! The torque is *added* to the dynamics with the signs of eq 2.47 (eq 2.42's extra minus would
//! be positive feedback; SPEC §2).

use crate::params::ControlParams;
use crate::quaternion::Quat;
use nalgebra::Vector3;

/// `T_c = −Kp∘q_v,err·sign(q0,err) − Kd∘ω_BL`, `q_err = q_des⁻¹ ⊗ q_BL` (eq 2.47, 2.48),
/// with sign(0) = +1 and the optional per-axis saturation.
pub fn pd_torque(p: &ControlParams, q_bl: &Quat, w_bl: &Vector3<f64>) -> Vector3<f64> {
    let q_err = p.q_des.conj().mul(q_bl);
    let sign = if q_err.scalar() < 0.0 { -1.0 } else { 1.0 };
    let mut t = -p.kp.component_mul(&q_err.vector()) * sign - p.kd.component_mul(w_bl);
    if p.saturate {
        for i in 0..3 {
            t[i] = t[i].clamp(-p.saturation_nm[i], p.saturation_nm[i]);
        }
    }
    t
}

/// Default gains of SPEC §2: Kp = 2 J ωn², Kd = 2 ζ ωn J per axis (J the diagonal).
pub fn default_gains(inertia_diag: &Vector3<f64>, wn_rad_s: f64, zeta: f64) -> (Vector3<f64>, Vector3<f64>) {
    (inertia_diag * (2.0 * wn_rad_s * wn_rad_s), inertia_diag * (2.0 * zeta * wn_rad_s))
}
