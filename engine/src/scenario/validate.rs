//! Scenario validation: every rule names the field and says why (never a panic).

use super::param::quaternion_problem;
use super::{FieldError, Sampler, Scenario, ScenarioError, num};
use attmc_reference::constants::MAX_HEADS;
use attmc_reference::nalgebra::Matrix3;

/// Most steps an interval may span (a step count is a u32; `duration_s` has the same limit).
const MAX_STEPS: f64 = (u32::MAX - 1) as f64;

/// The inverse of `m` if it is a rigid body's inertia: finite, symmetric (to 1e-9 of its
/// largest entry), positive definite, with a finite inverse, its principal moments obeying the
/// triangle inequality. Else what is wrong, as a predicate ("is not positive definite").
pub(super) fn inertia_inverse(m: &Matrix3<f64>) -> Result<Matrix3<f64>, String> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err("has a non-finite entry".into());
    }
    let asym = (m - m.transpose()).abs().max();
    if asym > 1e-9 * m.abs().max() {
        return Err(format!("is not symmetric (largest |J − Jᵀ| entry {})", num(asym)));
    }
    if m.cholesky().is_none() {
        return Err("is not positive definite".into());
    }
    // nalgebra inverts a 3×3 through its determinant: entries of 1e-150 give none, of 1e103
    // an infinite one and NaN entries.
    let inv = match m.try_inverse() {
        Some(inv) if inv.iter().all(|v| v.is_finite()) => inv,
        _ => {
            return Err(format!(
                "has no finite inverse in double precision (determinant {}): its entries are too small or too large",
                num(m.determinant())
            ));
        }
    };
    // A rigid body's principal moments obey the triangle inequality.
    let e = m.symmetric_eigenvalues();
    let (a, b, d) = (e[0], e[1], e[2]);
    if a + b < d || a + d < b || b + d < a {
        return Err(format!(
            "has principal moments [{}, {}, {}] violating the triangle inequality (no rigid body has them)",
            num(a),
            num(b),
            num(d)
        ));
    }
    Ok(inv)
}

/// Largest star-tracker noise accepted, arcsec 3σ: half a turn. Beyond it a sample
/// carries no attitude information, and values far beyond it overflow the statistics (a 1e30″
/// noise gave an infinite NEES std).
pub const MAX_STR_NOISE_ARCSEC_3SIGMA: f64 = 648_000.0;

/// Relative slack allowed when an interval must be a whole number of steps (decimal inputs
/// such as 0.1 s are not exact in binary).
const WHOLE_STEPS_REL: f64 = 1e-9;

struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    fn err(&mut self, field: &str, reason: impl Into<String>) {
        self.errors.push(FieldError { field: field.to_string(), reason: reason.into() });
    }

    fn finite(&mut self, field: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.err(field, format!("{v} is not finite"));
            false
        }
    }

    fn positive(&mut self, field: &str, v: f64) {
        if self.finite(field, v) && v <= 0.0 {
            self.err(field, format!("{} must be > 0", num(v)));
        }
    }

    fn nonneg(&mut self, field: &str, v: f64) {
        if self.finite(field, v) && v < 0.0 {
            self.err(field, format!("{} must be ≥ 0", num(v)));
        }
    }

    fn quaternion(&mut self, field: &str, q: &[f64; 4]) {
        if let Some(reason) = quaternion_problem(q) {
            self.err(field, reason);
        }
    }

    fn direction(&mut self, field: &str, v: &[f64; 3]) {
        let n2 = v.iter().map(|c| c * c).sum::<f64>();
        if v.iter().any(|c| !c.is_finite()) {
            self.err(field, format!("{v:?} is not finite"));
        } else if !n2.is_finite() {
            self.err(
                field,
                format!("{v:?} is too large to normalise (its squared norm overflows); scale it down"),
            );
        } else if n2.sqrt() < 1e-12 {
            self.err(field, format!("{v:?} is a zero vector, not a direction"));
        }
    }

    /// `interval_s / dt` must be a whole number ≥ 1 of steps, at most [`MAX_STEPS`].
    fn whole_steps(&mut self, field: &str, interval_s: f64, dt: f64, what: &str) {
        let n = interval_s / dt;
        let k = n.round();
        if n.is_nan() || n > MAX_STEPS {
            self.err(
                field,
                format!(
                    "{what} {} s is {} steps of dt = {} s, more than 2^32 − 2",
                    num(interval_s),
                    num(n),
                    num(dt)
                ),
            );
        } else if k < 1.0 || (n - k).abs() > WHOLE_STEPS_REL * n.max(1.0) {
            self.err(
                field,
                format!(
                    "{what} {} s is not a whole number of steps of dt = {} s ({} steps)",
                    num(interval_s),
                    num(dt),
                    num(n)
                ),
            );
        }
    }
}

impl Scenario {
    /// Check every rule; all problems are reported together.
    pub fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        let mut c = Checker { errors: Vec::new() };
        if self.name.trim().is_empty() {
            c.err("name", "must not be empty");
        }
        c.positive("dt_s", self.dt_s);
        let dt_ok = self.dt_s.is_finite() && self.dt_s > 0.0;
        if c.finite("duration_s", self.duration_s) && dt_ok {
            if self.duration_s < self.dt_s {
                c.err(
                    "duration_s",
                    format!("{} s is shorter than dt = {} s", num(self.duration_s), num(self.dt_s)),
                );
            } else if self.duration_s / self.dt_s > f64::from(u32::MAX - 1) {
                c.err("duration_s", "more than 2^32 − 2 steps");
            } else {
                c.whole_steps("duration_s", self.duration_s, self.dt_s, "duration");
            }
        }
        if c.finite("log_interval_s", self.log_interval_s) && dt_ok {
            c.positive("log_interval_s", self.log_interval_s);
            if self.log_interval_s > 0.0 {
                c.whole_steps("log_interval_s", self.log_interval_s, self.dt_s, "log interval");
            }
            if self.duration_s.is_finite() && self.log_interval_s > self.duration_s {
                c.err(
                    "log_interval_s",
                    format!(
                        "{} s is longer than duration_s = {} s: no sample would be logged",
                        num(self.log_interval_s),
                        num(self.duration_s)
                    ),
                );
            }
        }

        let run = &self.estimators.run;
        if run.is_empty() {
            c.err("estimators.run", "names no estimator (choose from kf, ekf, mekf, smo)");
        }
        for (i, e) in run.iter().enumerate() {
            if run[..i].contains(e) {
                c.err("estimators.run", format!("names `{}` twice", attmc_reference::bank::NAMES[e.index()]));
            }
        }
        if let Some(f) = self.control.feedback.estimator()
            && !run.contains(&f)
        {
            let name = attmc_reference::bank::NAMES[f.index()];
            c.err(
                "control.feedback",
                format!("`{name}` is not among the estimators run (estimators.run; --estimators)"),
            );
        }

        let o = &self.orbit;
        c.positive("orbit.altitude_km", o.altitude_km);
        c.positive("orbit.earth_mu_m3_s2", o.earth_mu_m3_s2);
        c.positive("orbit.earth_radius_km", o.earth_radius_km);
        c.quaternion("orbit.q_lvlh_eci_initial", &o.q_lvlh_eci_initial);

        let j = &self.spacecraft.inertia_kg_m2;
        if let Err(why) = inertia_inverse(&Matrix3::from_fn(|i, k| j[i][k])) {
            c.err("spacecraft.inertia_kg_m2", why);
        }
        // The scaled inertia (fixed scales here, every run's draw in `Scenario::instance`) is
        // checked by the walk below.

        let ctl = &self.control;
        c.nonneg("control.natural_frequency_rad_s", ctl.natural_frequency_rad_s);
        c.nonneg("control.damping_ratio", ctl.damping_ratio);
        if let Some(kp) = &ctl.kp_n_m {
            for (i, v) in kp.iter().enumerate() {
                c.nonneg(&format!("control.kp_n_m[{i}]"), *v);
            }
        }
        if let Some(kd) = &ctl.kd_n_m_s {
            for (i, v) in kd.iter().enumerate() {
                c.nonneg(&format!("control.kd_n_m_s[{i}]"), *v);
            }
        }
        if let Some(sat) = &ctl.saturation_n_m {
            for (i, v) in sat.iter().enumerate() {
                c.positive(&format!("control.saturation_n_m[{i}]"), *v);
            }
        }
        c.quaternion("control.q_desired_lvlh", &ctl.q_desired_lvlh);

        let sp = &self.torques.solar_pressure;
        c.direction("torques.solar_pressure.sun_direction_eci", &sp.sun_direction_eci);
        let mg = &self.torques.magnetic;
        c.nonneg("torques.magnetic.earth_dipole_t_m3", mg.earth_dipole_t_m3);
        c.finite("torques.magnetic.latitude_factor", mg.latitude_factor);

        let g = &self.gyro;
        c.positive("gyro.rate_hz", g.rate_hz);
        if g.rate_hz.is_finite() && g.rate_hz > 0.0 && dt_ok {
            c.whole_steps(
                "gyro.rate_hz",
                1.0 / g.rate_hz,
                self.dt_s,
                &format!("gyro sample period 1/({} Hz) =", num(g.rate_hz)),
            );
        }
        c.nonneg("gyro.arw_rad_per_sqrt_s", g.arw_rad_per_sqrt_s);
        c.nonneg("gyro.rrw_rad_per_s_3_2", g.rrw_rad_per_s_3_2);

        let st = &self.star_tracker;
        c.positive("star_tracker.rate_hz", st.rate_hz);
        if st.rate_hz.is_finite() && st.rate_hz > 0.0 && dt_ok {
            c.whole_steps(
                "star_tracker.rate_hz",
                1.0 / st.rate_hz,
                self.dt_s,
                &format!("star-tracker sample period 1/({} Hz) =", num(st.rate_hz)),
            );
        }
        if let Some(m) = st.max_rate_deg_s {
            c.positive("star_tracker.max_rate_deg_s", m);
        }
        let r = &st.noise_rates_deg_s;
        if r.iter().any(|v| !v.is_finite() || *v < 0.0) {
            c.err("star_tracker.noise_rates_deg_s", format!("{r:?} must be finite and ≥ 0"));
        } else if r.windows(2).any(|w| w[1] <= w[0]) {
            c.err("star_tracker.noise_rates_deg_s", format!("{r:?} must be strictly increasing"));
        }
        for (name, t) in [
            ("star_tracker.noise_x_arcsec_3sigma", &st.noise_x_arcsec_3sigma),
            ("star_tracker.noise_y_arcsec_3sigma", &st.noise_y_arcsec_3sigma),
            ("star_tracker.noise_z_arcsec_3sigma", &st.noise_z_arcsec_3sigma),
        ] {
            if t.iter().any(|v| !v.is_finite() || *v < 0.0) {
                c.err(name, format!("{t:?}: noise must be finite and ≥ 0"));
            } else if t.iter().any(|v| *v > MAX_STR_NOISE_ARCSEC_3SIGMA) {
                c.err(
                    name,
                    format!(
                        "{t:?}: a 3σ noise above {MAX_STR_NOISE_ARCSEC_3SIGMA}″ (half a turn) is no star-tracker measurement"
                    ),
                );
            }
        }
        if st.heads.is_empty() || st.heads.len() > MAX_HEADS as usize {
            c.err(
                "star_tracker.heads",
                format!("{} heads given; 1 to {MAX_HEADS} are supported", st.heads.len()),
            );
        }
        for (h, head) in st.heads.iter().enumerate().take(MAX_HEADS as usize) {
            c.quaternion(&format!("star_tracker.heads[{h}].mount_q_sensor_body"), &head.mount_q_sensor_body);
        }

        let e = &self.estimators;
        c.quaternion("estimators.initial_q_body_lvlh", &e.initial_q_body_lvlh);
        for (i, w) in e.initial_rate_rad_s.iter().enumerate() {
            c.finite(&format!("estimators.initial_rate_rad_s[{i}]"), *w);
        }
        c.positive("estimators.initial_covariance", e.initial_covariance);
        c.nonneg("estimators.unmodelled_torque_n_m", e.unmodelled_torque_n_m);
        c.nonneg("estimators.quaternion_process_noise_per_s", e.quaternion_process_noise_per_s);
        for (i, v) in e.smo.luenberger_gain.iter().enumerate() {
            c.nonneg(&format!("estimators.smo.luenberger_gain[{i}]"), *v);
        }
        for (i, v) in e.smo.switching_gain.iter().enumerate() {
            c.nonneg(&format!("estimators.smo.switching_gain[{i}]"), *v);
        }
        c.positive("estimators.smo.boundary_layer", e.smo.boundary_layer);
        if e.smo.substeps == 0 || e.smo.substeps > 1000 {
            c.err("estimators.smo.substeps", format!("{} must be 1 to 1000", e.smo.substeps));
        }
        c.nonneg(
            "estimators.mekf.misalignment_random_walk_arcsec_per_sqrt_h",
            e.mekf.misalignment_random_walk_arcsec_per_sqrt_h,
        );

        // Every dispersible parameter's declaration, through the same walk as sampling.
        if c.errors.is_empty() {
            let mut sm = Sampler::new(0, 0);
            let _ = self.build(&mut sm);
            c.errors.extend(sm.errors);
        }
        if c.errors.is_empty() {
            Ok(())
        } else {
            Err(ScenarioError { source_name: source_name.to_string(), errors: c.errors })
        }
    }
}
