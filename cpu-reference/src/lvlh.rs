//! The analytic LVLH frame of a circular orbit (SPEC §1–§2, thesis §2.1, eq 2.1, 2.40).
//!
//! LVLH: X along the velocity, Z to nadir, Y = −orbit normal; it rotates relative to ECI at
//! `ω_LI = [0, −ω0, 0]` in its own axes. Twin: `shaders/shader/shared/lvlh.wgsl`.

use crate::mathfn;
use crate::params::OrbitParams;
use crate::quaternion::Quat;
use nalgebra::Vector3;

/// Orbital rate, speed and radius of a circular orbit at altitude `altitude_m` (SPEC §2):
/// ω0 = √(μ/r³), V = √(μ/r).
pub fn circular_orbit(mu_m3_s2: f64, earth_radius_m: f64, altitude_m: f64) -> (f64, f64, f64) {
    let r = earth_radius_m + altitude_m;
    ((mu_m3_s2 / (r * r * r)).sqrt(), (mu_m3_s2 / r).sqrt(), r)
}

/// `ω_LI` in LVLH axes (eq 2.40).
pub fn omega_li(orbit: &OrbitParams) -> Vector3<f64> {
    Vector3::new(0.0, -orbit.omega0_rad_s, 0.0)
}

/// q_LI(t): q_LI(0) followed by the rotation −ω0 t about LVLH's Y axis.
///
/// The half-angle is evaluated with the project's own `sincos` (SPEC §8), never a recurrence,
/// so the phase error does not grow with t.
pub fn q_li(orbit: &OrbitParams, t_s: f64) -> Quat {
    let (s, c) = mathfn::sincos(0.5 * orbit.omega0_rad_s * t_s);
    Quat([c, 0.0, -s, 0.0]).mul(&orbit.q_li0)
}

/// q_BL = q_BI ⊗ q_LI⁻¹ and ω_BL = ω_BI − A(q_BL) ω_LI (SPEC §2).
pub fn body_relative_to_lvlh(
    orbit: &OrbitParams,
    q_li: &Quat,
    q_bi: &Quat,
    w_bi: &Vector3<f64>,
) -> (Quat, Vector3<f64>) {
    let q_bl = q_bi.mul(&q_li.conj());
    let w_bl = w_bi - q_bl.rotate(&omega_li(orbit));
    (q_bl, w_bl)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constants::{EARTH_MU_M3_S2, EARTH_RADIUS_M};

    #[test]
    fn default_orbit_matches_spec_table() {
        let (w0, v, _) = circular_orbit(EARTH_MU_M3_S2, EARTH_RADIUS_M, 400e3);
        assert!((w0 - 1.13137e-3).abs() < 5e-9, "{w0}");
        assert!((v - 7668.6).abs() < 0.05, "{v}");
        assert!((std::f64::consts::TAU / w0 - 5553.6).abs() < 0.1);
    }

    #[test]
    fn lvlh_rotates_about_minus_orbit_normal() {
        let (w0, v, r) = circular_orbit(EARTH_MU_M3_S2, EARTH_RADIUS_M, 400e3);
        let orbit = OrbitParams { omega0_rad_s: w0, radius_m: r, speed_m_s: v, q_li0: Quat::IDENTITY };
        // A quarter orbit later, the velocity direction (LVLH X) has turned to where nadir (Z) was:
        // with X_I = initial velocity and Z_I = initial nadir, the orbit runs X → Z in ECI.
        let t = 0.25 * std::f64::consts::TAU / w0;
        let q = q_li(&orbit, t);
        let x_l_in_i = q.rotate_inv(&Vector3::x());
        assert!((x_l_in_i - Vector3::z()).norm() < 1e-12, "{x_l_in_i}");
        // The frame's rate from the quaternion's derivative equals ω_LI.
        let h = 1e-3;
        let dq = q_li(&orbit, t + h).mul(&q_li(&orbit, t - h).conj()).to_rotvec() / (2.0 * h);
        assert!((dq - omega_li(&orbit)).norm() < 1e-12);
    }
}
