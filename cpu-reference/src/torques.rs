//! Environmental disturbance torques in body axes (SPEC §2 table, thesis §2.3).
//! Twin: `shaders/shader/shared/torques.wgsl`.

use crate::params::{BodyParams, OrbitParams, TorqueParams};
use crate::quaternion::Quat;
use nalgebra::Vector3;

/// Gravity gradient, eq 2.56: `3 ω0² n × (J n)`, n = nadir in body = A(q_BL) e3.
pub fn gravity_gradient(orbit: &OrbitParams, body: &BodyParams, q_bl: &Quat) -> Vector3<f64> {
    let n = q_bl.rotate(&Vector3::z());
    3.0 * orbit.omega0_rad_s * orbit.omega0_rad_s * n.cross(&(body.inertia * n))
}

/// Aerodynamic drag, eq 2.58: force ½ρCdAV² along −velocity (velocity = A(q_BL) e1),
/// torque r_cp × F.
pub fn drag(p: &TorqueParams, q_bl: &Quat) -> Vector3<f64> {
    let f = -p.drag_force_n * q_bl.rotate(&Vector3::x());
    p.drag_cp_m.cross(&f)
}

/// Solar radiation pressure, eq 2.59 worst case: force p A (1+r_f) along −sun, sun fixed in ECI.
pub fn solar_pressure(p: &TorqueParams, q_bi: &Quat) -> Vector3<f64> {
    let f = -p.srp_force_n * q_bi.rotate(&p.sun_eci);
    p.srp_cp_m.cross(&f)
}

/// Residual magnetic dipole, eq 2.61: D × B, B = −|B| Y_L (north, near-equatorial orbit).
pub fn magnetic(p: &TorqueParams, q_bl: &Quat) -> Vector3<f64> {
    let b = q_bl.rotate(&Vector3::new(0.0, -p.mag_field_t, 0.0));
    p.mag_dipole_am2.cross(&b)
}

/// Sum of the four disturbance torques (gravity gradient scaled by its multiplier).
pub fn total(
    orbit: &OrbitParams,
    body: &BodyParams,
    p: &TorqueParams,
    q_bi: &Quat,
    q_bl: &Quat,
) -> Vector3<f64> {
    p.gravity_gradient_scale * gravity_gradient(orbit, body, q_bl)
        + drag(p, q_bl)
        + solar_pressure(p, q_bi)
        + magnetic(p, q_bl)
}
