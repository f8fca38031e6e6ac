//! Scenarios: the serde/TOML schema of everything in SPEC §2, §3 and §6, with units in the
//! field names, dispersion declarations per parameter, validation that names the field and the
//! reason, and the per-run sampling into the reference's [`InstanceParams`].

mod param;
mod path;
mod presets;
mod schema;
mod validate;

pub use param::{AttitudeParam, Param, normal, path_id};
pub use path::ParamPath;
pub use presets::{PRESETS, Preset, preset};
pub use schema::*;

use attmc_reference::constants::{ARCSEC_PER_RAD, MAX_HEADS, STREAM_DISPERSION};
use attmc_reference::nalgebra::{Matrix3, Vector3};
use attmc_reference::params::*;
use attmc_reference::rng::StreamCtx;
use attmc_reference::{Quat, control, lvlh};
use serde::Deserialize;
use std::fmt;

/// A scenario problem: the field (dotted path) and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the field, e.g. `gyro.rate_hz` (empty for the whole file).
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

/// One or more scenario problems.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct ScenarioError {
    /// Where the scenario came from (file name or preset).
    pub source_name: String,
    /// The problems, in field order.
    pub errors: Vec<FieldError>,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid scenario {}:", self.source_name)?;
        for e in &self.errors {
            if e.field.is_empty() {
                write!(f, "\n  {}", e.reason)?;
            } else {
                write!(f, "\n  `{}`: {}", e.field, e.reason)?;
            }
        }
        Ok(())
    }
}

impl ScenarioError {
    fn one(source_name: &str, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            source_name: source_name.to_string(),
            errors: vec![FieldError { field: field.into(), reason: reason.into() }],
        }
    }

    /// Whether some error names exactly `field`.
    pub fn names(&self, field: &str) -> bool {
        self.errors.iter().any(|e| e.field == field)
    }
}

/// Sample counts and intervals derived from a validated scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// Truth steps per run.
    pub steps: u32,
    /// Steps per gyro sample.
    pub gyro_period_steps: u32,
    /// Steps per star-tracker sample.
    pub str_period_steps: u32,
    /// Steps per logged sample.
    pub log_period_steps: u32,
}

/// The values one run drew for each dispersed parameter: (path, value in the file's units).
pub type Draws = Vec<(String, f64)>;

/// A number for a message: as `{}` writes it for ordinary magnitudes, in exponent form when very
/// large or small (`1e308`, `5e-324`, not 300 digits).
/// A distribution's parameter for the report, to 7 significant digits (6.283185, 6.666667).
fn short(v: f64) -> String {
    let s = format!("{:.6e}", v);
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let e: i32 = e.parse().unwrap_or(0);
    if (-4..7).contains(&e) {
        let d = (6 - e).max(0) as usize;
        let t = format!("{v:.d$}");
        if t.contains('.') { t.trim_end_matches('0').trim_end_matches('.').to_string() } else { t }
    } else {
        format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
    }
}

fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-5..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Every array of the file (`input`) whose length differs from the same array in the parsed
/// scenario (`parsed`, serialised back): fixed-length fields (`[f64; N]`) silently drop extra
/// elements, unread and unchecked. Paths as serde_path_to_error writes them
/// (`star_tracker.heads[0].bias_arcsec`); keys the parsed tree lacks (`three_sigma`, which
/// parses to `std`) and values of another kind (`{ dist = "fixed", value = 1.0 }`, which
/// parses to a number) are not compared.
fn array_lengths(input: &toml::Value, parsed: &toml::Value, path: &str, out: &mut Vec<FieldError>) {
    use toml::Value::{Array, Table};
    match (input, parsed) {
        (Table(a), Table(b)) => {
            for (k, v) in a {
                if let Some(w) = b.get(k) {
                    let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    array_lengths(v, w, &p, out);
                }
            }
        }
        (Array(a), Array(b)) if a.len() != b.len() => out.push(FieldError {
            field: path.to_string(),
            reason: format!("{} elements, expected {}", a.len(), b.len()),
        }),
        (Array(a), Array(b)) => {
            for (i, (v, w)) in a.iter().zip(b).enumerate() {
                array_lengths(v, w, &format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

impl Scenario {
    /// Parse and validate a TOML scenario; `source_name` is used in error messages.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let de = toml::Deserializer::parse(text).map_err(|e| {
            ScenarioError::one(source_name, "", format!("TOML syntax: {}", e.to_string().trim()))
        })?;
        let mut s: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { String::new() } else { field };
            let inner = e.into_inner();
            ScenarioError::one(source_name, field, inner.message().trim().to_string())
        })?;
        // serde's `[T; N]` reads N elements and the TOML deserializer ignores the rest: compare
        // every array's length in the file with the parsed scenario's.
        let mut errors = Vec::new();
        // The text parsed above, so it parses as a table too.
        if let (Ok(input), Ok(parsed)) =
            (toml::Deserializer::parse(text).and_then(toml::Table::deserialize), toml::Value::try_from(&s))
        {
            array_lengths(&toml::Value::Table(input), &parsed, "", &mut errors);
        }
        s.estimators.run.sort_by_key(|e| e.index());
        let validated = s.validate(source_name);
        if !errors.is_empty() {
            errors.extend(validated.err().map(|e| e.errors).unwrap_or_default());
            return Err(ScenarioError { source_name: source_name.to_string(), errors });
        }
        validated?;
        Ok(s)
    }

    /// Load a scenario from a preset name or a TOML file path.
    pub fn load(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some(p) = preset(name_or_path) {
            return Scenario::from_toml_str(p.toml, p.name);
        }
        let path = std::path::Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
            return Err(ScenarioError::one(
                name_or_path,
                "",
                format!("no preset of that name and no such file (presets: {})", names.join(", ")),
            ));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::one(name_or_path, "", format!("cannot read: {e}")))?;
        Scenario::from_toml_str(&text, name_or_path)
    }

    /// The scenario as TOML (loads back to an equal scenario).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a validated scenario always serialises")
    }

    /// The estimators the scenario runs (`estimators.run`, kept in the bank's order KF, EKF,
    /// MEKF, SMO however it was written, so that equal sets are equal scenarios).
    pub fn estimator_set(&self) -> attmc_reference::bank::EstimatorSet {
        attmc_reference::bank::EstimatorSet::of(self.estimators.run.iter().map(|e| e.index()))
    }

    /// The scenario running the estimators of the comma list `list` instead (`--estimators`),
    /// validated again (a feedback estimator left out is an error naming `control.feedback`).
    pub fn with_estimators(&self, list: &str) -> Result<Scenario, ScenarioError> {
        let mut run = Vec::new();
        for name in list.split(',').map(str::trim) {
            let e = match name {
                "kf" => EstimatorName::Kf,
                "ekf" => EstimatorName::Ekf,
                "mekf" => EstimatorName::Mekf,
                "smo" => EstimatorName::Smo,
                "" => continue,
                other => {
                    return Err(ScenarioError::one(
                        &self.name,
                        "--estimators",
                        format!("`{other}` is not an estimator (choose from kf, ekf, mekf, smo)"),
                    ));
                }
            };
            run.push(e);
        }
        let mut s = self.clone();
        run.sort_by_key(|e| e.index());
        s.estimators.run = run;
        s.validate(&format!("{} with --estimators {list}", self.name))?;
        Ok(s)
    }

    /// Step counts; valid only after validation.
    pub fn timing(&self) -> Timing {
        let steps_of = |interval_s: f64| (interval_s / self.dt_s).round() as u32;
        Timing {
            steps: steps_of(self.duration_s),
            gyro_period_steps: steps_of(1.0 / self.gyro.rate_hz),
            str_period_steps: steps_of(1.0 / self.star_tracker.rate_hz),
            log_period_steps: steps_of(self.log_interval_s),
        }
    }

    /// Each dispersed parameter's path and distribution ("normal, mean 0, σ 5"), in the order
    /// runs draw them (a quaternion's four columns as one entry): the report's dispersion table.
    pub fn dispersions(&self) -> Vec<(String, String)> {
        let mut sampler = Sampler::new(0, 0);
        self.build(&mut sampler);
        sampler.dispersions
    }

    /// Every dispersed parameter's path, in sampling order (the columns of `runs.csv`).
    pub fn dispersed_paths(&self) -> Vec<String> {
        let mut sampler = Sampler::new(0, 0);
        self.build(&mut sampler);
        sampler.draws.into_iter().map(|(p, _)| p).collect()
    }

    /// The parameters of run `run` under campaign seed `seed`, and the values it drew for each
    /// dispersed parameter. Errors name the field when a draw is physically impossible (a
    /// non-positive inertia scale, say).
    pub fn instance(&self, seed: u64, run: u32) -> Result<(InstanceParams, Draws), ScenarioError> {
        let mut sampler = Sampler::new(seed, run);
        let p = self.build(&mut sampler);
        if !sampler.errors.is_empty() {
            return Err(ScenarioError {
                source_name: format!("{} (run {run})", self.name),
                errors: sampler.errors,
            });
        }
        Ok((p, sampler.draws))
    }

    /// Build one instance's parameters, drawing every parameter through `sm` (which also
    /// records declaration errors, so validation and sampling walk the same fields).
    fn build(&self, sm: &mut Sampler) -> InstanceParams {
        let timing = self.timing();

        // Orbit.
        let o = &self.orbit;
        let (w0, v, r) = lvlh::circular_orbit(o.earth_mu_m3_s2, o.earth_radius_km * 1e3, o.altitude_km * 1e3);
        let orbit = OrbitParams {
            omega0_rad_s: w0,
            radius_m: r,
            speed_m_s: v,
            q_li0: Quat(o.q_lvlh_eci_initial).normalized(),
        };

        // Body.
        let scales = &self.spacecraft.inertia_scale;
        let scale = sm.vec3("spacecraft.inertia_scale", scales, 1.0);
        let mut scale_ok = true;
        for i in 0..3 {
            if scale[i].is_nan() || scale[i] <= 0.0 {
                scale_ok = false;
                if scales[i].check().is_none() {
                    sm.error(
                        format!("spacecraft.inertia_scale[{i}]"),
                        format!("drew {} (must be > 0)", num(scale[i])),
                    );
                }
            }
        }
        let j0 = Matrix3::from_fn(|i, k| self.spacecraft.inertia_kg_m2[i][k]);
        let d = Matrix3::from_diagonal(&scale.map(f64::sqrt));
        let inertia = d * j0 * d;
        // The scaled inertia must be a rigid body's as the file's must (validate::inertia_inverse).
        let inertia_inv = match validate::inertia_inverse(&inertia) {
            Ok(inv) => inv,
            Err(why) => {
                if let Err(own) = validate::inertia_inverse(&j0) {
                    sm.error("spacecraft.inertia_kg_m2", own);
                } else if scale_ok {
                    let s = format!("[{}, {}, {}]", num(scale[0]), num(scale[1]), num(scale[2]));
                    let reason = if scales.iter().any(Param::is_dispersed) {
                        format!("drew {s}: the scaled inertia J' = D J D {why}")
                    } else {
                        format!("{s} scales spacecraft.inertia_kg_m2 to J' = D J D, which {why}")
                    };
                    sm.error("spacecraft.inertia_scale", reason);
                }
                Matrix3::identity()
            }
        };
        let body = BodyParams { inertia, inertia_inv };

        // Torques.
        let t = &self.torques;
        let on = |e: bool| if e { 1.0 } else { 0.0 };
        let gg = on(t.gravity_gradient.enabled)
            * sm.nonneg("torques.gravity_gradient.scale", &t.gravity_gradient.scale);
        let dr = &t.drag;
        let drag_force_n = on(dr.enabled)
            * sm.nonneg("torques.drag.scale", &dr.scale)
            * 0.5
            * sm.nonneg("torques.drag.density_kg_m3", &dr.density_kg_m3)
            * sm.nonneg("torques.drag.drag_coefficient", &dr.drag_coefficient)
            * sm.nonneg("torques.drag.area_m2", &dr.area_m2)
            * v
            * v;
        let drag_cp_m = sm.vec3("torques.drag.cp_offset_m", &dr.cp_offset_m, 1.0);
        let sp = &t.solar_pressure;
        let srp_force_n = on(sp.enabled)
            * sm.nonneg("torques.solar_pressure.scale", &sp.scale)
            * sm.nonneg("torques.solar_pressure.pressure_n_m2", &sp.pressure_n_m2)
            * sm.nonneg("torques.solar_pressure.area_m2", &sp.area_m2)
            * (1.0 + sm.within("torques.solar_pressure.reflectance", &sp.reflectance, 0.0, 1.0));
        let srp_cp_m = sm.vec3("torques.solar_pressure.cp_offset_m", &sp.cp_offset_m, 1.0);
        let sun = Vector3::from(sp.sun_direction_eci);
        let mg = &t.magnetic;
        let mag_field_t = on(mg.enabled)
            * sm.nonneg("torques.magnetic.scale", &mg.scale)
            * 2.0
            * mg.earth_dipole_t_m3
            * mg.latitude_factor
            / (r * r * r);
        let mag_dipole_am2 = sm.vec3("torques.magnetic.residual_dipole_a_m2", &mg.residual_dipole_a_m2, 1.0);
        let torques = TorqueParams {
            gravity_gradient_scale: gg,
            drag_force_n,
            drag_cp_m,
            srp_force_n,
            srp_cp_m,
            sun_eci: sun.normalize(),
            mag_field_t,
            mag_dipole_am2,
        };

        // Control (gains from the dispersed inertia's diagonal).
        let c = &self.control;
        let (kp, kd) =
            control::default_gains(&inertia.diagonal(), c.natural_frequency_rad_s, c.damping_ratio);
        let control = ControlParams {
            kp: c.kp_n_m.map(Vector3::from).unwrap_or(kp),
            kd: c.kd_n_m_s.map(Vector3::from).unwrap_or(kd),
            q_des: Quat(c.q_desired_lvlh).normalized(),
            saturation_nm: c.saturation_n_m.map(Vector3::from).unwrap_or(Vector3::zeros()),
            saturate: c.saturation_n_m.is_some(),
        };

        // Gyro.
        let g = &self.gyro;
        let deg_h = std::f64::consts::PI / 180.0 / 3600.0;
        let gyro = GyroParams {
            period_steps: timing.gyro_period_steps,
            sigma_v: g.arw_rad_per_sqrt_s,
            sigma_u: g.rrw_rad_per_s_3_2,
            scale_factor: sm.vec3("gyro.scale_factor_ppm", &g.scale_factor_ppm, 1e-6),
            bias0_rad_s: sm.vec3("gyro.initial_bias_deg_h", &g.initial_bias_deg_h, deg_h),
        };

        // Star trackers.
        let st = &self.star_tracker;
        let as_rad = 1.0 / ARCSEC_PER_RAD;
        let sigma = |t3: &[f64; 4]| t3.map(|x| x / 3.0 * as_rad);
        let unused = HeadParams {
            q_s0b: Quat::IDENTITY,
            q_mis: Quat::IDENTITY,
            q_bias: Quat::IDENTITY,
            lf_amplitude_rad: Vector3::zeros(),
            lf_phase_rad: Vector3::zeros(),
            noise_sigma_rad: [[0.0; 4]; 3],
        };
        let mut heads = [unused; MAX_HEADS as usize];
        for (h, head) in st.heads.iter().enumerate() {
            let b = format!("star_tracker.heads[{h}]");
            let mis = sm.vec3(&format!("{b}.misalignment_arcsec"), &head.misalignment_arcsec, as_rad);
            let bias = sm.vec3(&format!("{b}.bias_arcsec"), &head.bias_arcsec, as_rad);
            let lf_sigma = sm.vec3_nonneg(
                &format!("{b}.low_frequency_arcsec_3sigma"),
                &head.low_frequency_arcsec_3sigma,
                as_rad / 3.0,
            );
            let lf_phase =
                sm.vec3(&format!("{b}.low_frequency_phase_rad"), &head.low_frequency_phase_rad, 1.0);
            heads[h] = HeadParams {
                q_s0b: Quat(head.mount_q_sensor_body).normalized(),
                q_mis: Quat::from_rotvec(&mis),
                q_bias: Quat::from_rotvec(&bias),
                lf_amplitude_rad: lf_sigma * std::f64::consts::SQRT_2,
                lf_phase_rad: lf_phase,
                noise_sigma_rad: [
                    sigma(&st.noise_x_arcsec_3sigma),
                    sigma(&st.noise_y_arcsec_3sigma),
                    sigma(&st.noise_z_arcsec_3sigma),
                ],
            };
        }
        let star_tracker = StarTrackerParams {
            period_steps: timing.str_period_steps,
            n_heads: st.heads.len() as u32,
            heads,
            noise_rates_rad_s: st.noise_rates_deg_s.map(f64::to_radians),
            max_rate_rad_s: st.max_rate_deg_s.map(f64::to_radians),
            lf_omega_rad_s: w0,
        };

        // Initial state.
        let rate = sm.vec3("initial.rate_body_lvlh_rad_s", &self.initial.rate_body_lvlh_rad_s, 1.0);
        let q_bl = sm.attitude("initial.q_body_lvlh", &self.initial.q_body_lvlh);
        let initial = InitialState { q_bl, rate_bl_rad_s: rate };

        let estimators = self.estimator_params(&gyro, &star_tracker, &inertia);
        InstanceParams {
            dt_s: self.dt_s,
            orbit,
            body,
            torques,
            control,
            gyro,
            star_tracker,
            initial,
            estimators,
        }
    }

    /// Estimator tuning: R from the sensor models, priors from the dispersion declarations.
    fn estimator_params(
        &self,
        gyro: &GyroParams,
        st: &StarTrackerParams,
        inertia: &Matrix3<f64>,
    ) -> EstimatorParams {
        let e = &self.estimators;
        let as_rad = 1.0 / ARCSEC_PER_RAD;
        let deg_h = std::f64::consts::PI / 180.0 / 3600.0;
        let gdt = f64::from(gyro.period_steps) * self.dt_s;
        let spread3 =
            |a: &[Param; 3], scale: f64| -> [f64; 3] { std::array::from_fn(|i| a[i].spread() * scale) };
        let bias_sigma = spread3(&self.gyro.initial_bias_deg_h, deg_h).into_iter().fold(0.0, f64::max);
        let sf_sigma = spread3(&self.gyro.scale_factor_ppm, 1e-6).into_iter().fold(0.0, f64::max);
        let r_gyro = gyro.sigma_v * gyro.sigma_v / gdt
            + gyro.sigma_u * gyro.sigma_u * gdt / 12.0
            + bias_sigma * bias_sigma;
        // Per head and sensor axis: misalignment, bias, low-frequency error (σ = 3σ/3) and the
        // high-frequency noise at the table's lowest rate.
        let mut r_angle_sum = 0.0;
        let mut n = 0.0;
        let mut p0_mis = [0.0; MAX_HEADS as usize];
        let mut r_lf = [[0.0; 3]; MAX_HEADS as usize];
        let mut p0_att: f64 = 0.0;
        for (h, head) in self.star_tracker.heads.iter().enumerate() {
            let mis = spread3(&head.misalignment_arcsec, as_rad);
            let bias = spread3(&head.bias_arcsec, as_rad);
            let lf = spread3(&head.low_frequency_arcsec_3sigma, as_rad / 3.0);
            for a in 0..3 {
                let hf = st.heads[h].noise_sigma_rad[a][0];
                let cal = mis[a] * mis[a] + bias[a] * bias[a];
                r_angle_sum += cal + lf[a] * lf[a] + hf * hf;
                n += 1.0;
                p0_mis[h] = f64::max(p0_mis[h], cal.sqrt());
                r_lf[h][a] = lf[a] * lf[a];
                if h == 0 {
                    p0_att = p0_att.max((cal + lf[a] * lf[a] + hf * hf).sqrt());
                }
            }
        }
        let r_quat = 0.25 * r_angle_sum / f64::max(n, 1.0);
        let j_min = inertia.diagonal().min();
        let tuning = FilterTuning {
            p0: e.initial_covariance,
            q_quat: e.quaternion_process_noise_per_s,
            q_rate: (e.unmodelled_torque_n_m / j_min).powi(2),
            r_gyro,
            r_quat,
        };
        let rw = e.mekf.misalignment_random_walk_arcsec_per_sqrt_h * as_rad / 60.0;
        EstimatorParams {
            initial_q_bl: Quat(e.initial_q_body_lvlh).normalized(),
            initial_rate_rad_s: Vector3::from(e.initial_rate_rad_s),
            kf: tuning,
            ekf: tuning,
            smo: SmoGains {
                luenberger: e.smo.luenberger_gain,
                switching: e.smo.switching_gain,
                boundary_layer: e.smo.boundary_layer,
            },
            smo_substeps: e.smo.substeps,
            mekf: MekfTuning {
                p0_attitude_rad: p0_att,
                p0_bias_rad_s: bias_sigma,
                p0_scale_factor: sf_sigma,
                p0_misalignment_rad: p0_mis,
                q_misalignment: rw * rw,
                lf_variance: r_lf,
            },
        }
    }
}

/// Draws every parameter of one run from the dispersion stream, recording what it drew and
/// any declaration errors with the parameter's path.
struct Sampler {
    ctx: StreamCtx,
    draws: Draws,
    errors: Vec<FieldError>,
    /// Each dispersed parameter's path and distribution, in drawing order.
    dispersions: Vec<(String, String)>,
}

impl Sampler {
    fn new(seed: u64, run: u32) -> Self {
        Self {
            ctx: StreamCtx::new(seed, run, STREAM_DISPERSION),
            draws: Vec::new(),
            errors: Vec::new(),
            dispersions: Vec::new(),
        }
    }

    fn error(&mut self, field: impl Into<String>, reason: impl Into<String>) {
        self.errors.push(FieldError { field: field.into(), reason: reason.into() });
    }

    fn scalar(&mut self, path: &str, p: &Param) -> f64 {
        let v = p.sample(&self.ctx, path);
        if let Some(reason) = p.check() {
            self.error(path, reason);
        } else if !v.is_finite() {
            self.error(path, format!("drew {v} (not finite)"));
        }
        if p.is_dispersed() {
            self.draws.push((path.to_string(), v));
            self.dispersions.push((
                path.to_string(),
                match *p {
                    Param::Normal { mean, std } => format!("normal, mean {}, σ {}", short(mean), short(std)),
                    Param::Uniform { min, max } => format!("uniform on [{}, {}]", short(min), short(max)),
                    Param::Fixed(v) => num(v),
                },
            ));
        }
        v
    }

    /// A parameter that is physically non-negative (areas, densities, scales, noise RMS).
    fn nonneg(&mut self, path: &str, p: &Param) -> f64 {
        if p.check().is_none() && p.lower_bound() < 0.0 {
            self.error(path, "must be non-negative (for a normal: mean − 6σ ≥ 0; or use uniform)");
        }
        let v = self.scalar(path, p);
        if v < 0.0 {
            self.error(path, format!("drew {} (must be ≥ 0)", num(v)));
        }
        v
    }

    /// A parameter bounded on both sides (a reflectance in [0, 1]): its declaration must stay
    /// inside (a normal within mean ± 6σ), and so must every draw.
    fn within(&mut self, path: &str, p: &Param, lo: f64, hi: f64) -> f64 {
        if p.check().is_none() && (p.lower_bound() < lo || p.upper_bound() > hi) {
            self.error(
                path,
                format!("must lie in [{lo}, {hi}] (for a normal: mean ± 6σ inside; or use uniform)"),
            );
        }
        let v = self.scalar(path, p);
        if !(lo..=hi).contains(&v) {
            self.error(path, format!("drew {} (must lie in [{lo}, {hi}])", num(v)));
        }
        v
    }

    /// Three non-negative parameters (`base[i]`), each scaled by `scale`.
    fn vec3_nonneg(&mut self, base: &str, a: &[Param; 3], scale: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for i in 0..3 {
            v[i] = self.nonneg(&format!("{base}[{i}]"), &a[i]) * scale;
        }
        v
    }

    fn vec3(&mut self, base: &str, a: &[Param; 3], scale: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for i in 0..3 {
            v[i] = self.scalar(&format!("{base}[{i}]"), &a[i]) * scale;
        }
        v
    }

    fn attitude(&mut self, path: &str, p: &AttitudeParam) -> Quat {
        if let Some(reason) = p.check() {
            self.error(path, reason);
        }
        let q = p.sample(&self.ctx, path);
        if p.check().is_none() && q.0.iter().any(|c| !c.is_finite()) {
            self.error(path, format!("drew the non-finite quaternion {:?}", q.0));
        }
        if p.is_dispersed() {
            for i in 0..4 {
                self.draws.push((format!("{path}[{i}]"), q.0[i]));
            }
            self.dispersions.push((
                path.to_string(),
                match p {
                    AttitudeParam::Uniform => "uniform over the sphere".to_string(),
                    AttitudeParam::Perturbed { std_deg, .. } => format!(
                        "about the mean, σ [{}, {}, {}] deg per axis",
                        short(std_deg[0]),
                        short(std_deg[1]),
                        short(std_deg[2])
                    ),
                    AttitudeParam::Fixed(_) => String::new(),
                },
            ));
        }
        q
    }
}

#[cfg(test)]
mod tests;
