//! The scenario file's schema: one serde struct per TOML table, units in the field names,
//! unknown keys rejected (docs/scenarios.md documents every field; a test keeps the two equal).

use super::param::{AttitudeParam, Param};
use serde::{Deserialize, Serialize};

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (shown in reports).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated time per run, s.
    pub duration_s: f64,
    /// Truth integration step, s (SPEC §2 default 0.1).
    pub dt_s: f64,
    /// Interval between logged samples (CSV rows, ensemble statistics), s; a multiple of dt.
    pub log_interval_s: f64,
    /// Orbit and LVLH.
    pub orbit: Orbit,
    /// Mass properties.
    pub spacecraft: Spacecraft,
    /// Initial state relative to LVLH.
    pub initial: Initial,
    /// Disturbance torques.
    pub torques: Torques,
    /// PD controller.
    pub control: Control,
    /// Gyro triad.
    pub gyro: Gyro,
    /// Star trackers.
    pub star_tracker: StarTracker,
    /// The estimators.
    pub estimators: Estimators,
}

/// Estimator settings (SPEC §4). Measurement and prior covariances are derived from the sensor
/// and dispersion declarations above; what is left here is what no sensor sheet gives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimators {
    /// The estimators a campaign runs (any of `kf`, `ekf`, `mekf`, `smo`, each once); only
    /// these are stepped and written.
    #[serde(default = "all_estimators")]
    pub run: Vec<EstimatorName>,
    /// Initial q_BL of KF, EKF and SMO (the thesis's [0, 0, 0, 0] is no attitude: SPEC §4).
    pub initial_q_body_lvlh: [f64; 4],
    /// Initial rate of KF, EKF and SMO, rad/s.
    pub initial_rate_rad_s: [f64; 3],
    /// Initial covariance on every KF/EKF state (eq 4.2).
    pub initial_covariance: f64,
    /// 1σ of the torques the KF/EKF models leave out (disturbances), N m: their rate process noise.
    pub unmodelled_torque_n_m: f64,
    /// Process-noise density on each KF/EKF quaternion component, 1/s.
    pub quaternion_process_noise_per_s: f64,
    /// Sliding-mode observer.
    pub smo: SmoSettings,
    /// MEKF.
    pub mekf: MekfSettings,
}

/// One of the four estimators (SPEC §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorName {
    /// Linear 7-state Kalman filter.
    Kf,
    /// Extended 7-state Kalman filter.
    Ekf,
    /// 27-state multiplicative EKF with sensor calibration.
    Mekf,
    /// Sliding-mode observer.
    Smo,
}

impl EstimatorName {
    /// Index in `attmc_reference::bank` (KF, EKF, MEKF, SMO).
    pub fn index(self) -> usize {
        self as usize
    }
}

const _: () = assert!(
    EstimatorName::Kf as usize == attmc_reference::bank::KF
        && EstimatorName::Ekf as usize == attmc_reference::bank::EKF
        && EstimatorName::Mekf as usize == attmc_reference::bank::MEKF
        && EstimatorName::Smo as usize == attmc_reference::bank::SMO,
    "the schema's estimator order is the bank's"
);

fn all_estimators() -> Vec<EstimatorName> {
    vec![EstimatorName::Kf, EstimatorName::Ekf, EstimatorName::Mekf, EstimatorName::Smo]
}

/// SMO gains (eq 3.55, 4.3), state order [ω (3); q (4)].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmoSettings {
    /// Luenberger gains H, 1/s.
    pub luenberger_gain: [f64; 7],
    /// Switching gains K.
    pub switching_gain: [f64; 7],
    /// Boundary layer φ of the saturation (eq 3.56).
    pub boundary_layer: f64,
    /// RK4 sub-steps of the observer model per truth step.
    pub substeps: u32,
}

/// MEKF settings beyond the derived priors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MekfSettings {
    /// Random walk of the misalignment states, arcsec/√h (lets them follow the slow
    /// low-frequency error).
    pub misalignment_random_walk_arcsec_per_sqrt_h: f64,
}

/// Circular orbit (SPEC §2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orbit {
    /// Altitude above the equatorial radius, km.
    pub altitude_km: f64,
    /// Gravitational parameter μ, m³/s².
    pub earth_mu_m3_s2: f64,
    /// Earth radius R⊕, km.
    pub earth_radius_km: f64,
    /// q_LI(0): attitude of LVLH relative to ECI at t = 0 (scalar first).
    pub q_lvlh_eci_initial: [f64; 4],
}

/// Mass properties (eq 4.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spacecraft {
    /// Inertia about the centre of mass, body axes, kg m² (symmetric positive definite).
    pub inertia_kg_m2: [[f64; 3]; 3],
    /// Per-axis multiplicative dispersion s of the inertia: J' = D J D with D = diag(√s).
    pub inertia_scale: [Param; 3],
}

/// Initial state (eq 4.4, 4.8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// q_BL(0), scalar first; normalised when used.
    pub q_body_lvlh: AttitudeParam,
    /// ω_BL(0) in body axes, rad/s.
    pub rate_body_lvlh_rad_s: [Param; 3],
}

/// The four disturbance torques.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Torques {
    /// Eq 2.56.
    pub gravity_gradient: GravityGradient,
    /// Eq 2.58.
    pub drag: Drag,
    /// Eq 2.59.
    pub solar_pressure: SolarPressure,
    /// Eq 2.61.
    pub magnetic: Magnetic,
}

/// Gravity gradient, eq 2.56.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravityGradient {
    /// Whether it acts.
    pub enabled: bool,
    /// Multiplier.
    pub scale: Param,
}

/// Aerodynamic drag, eq 2.58.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drag {
    /// Whether it acts.
    pub enabled: bool,
    /// Multiplier.
    pub scale: Param,
    /// Atmospheric density ρ, kg/m³.
    pub density_kg_m3: Param,
    /// Drag coefficient Cd.
    pub drag_coefficient: Param,
    /// Reference area A, m².
    pub area_m2: Param,
    /// Centre of pressure relative to the centre of mass, body axes, m.
    pub cp_offset_m: [Param; 3],
}

/// Solar radiation pressure, eq 2.59 (worst case).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolarPressure {
    /// Whether it acts.
    pub enabled: bool,
    /// Multiplier.
    pub scale: Param,
    /// Solar pressure p, N/m².
    pub pressure_n_m2: Param,
    /// Illuminated area A, m².
    pub area_m2: Param,
    /// Reflectance factor r_f.
    pub reflectance: Param,
    /// Centre of pressure, body axes, m.
    pub cp_offset_m: [Param; 3],
    /// Direction to the Sun in ECI (normalised when used).
    pub sun_direction_eci: [f64; 3],
}

/// Residual magnetic dipole, eq 2.61.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Magnetic {
    /// Whether it acts.
    pub enabled: bool,
    /// Multiplier.
    pub scale: Param,
    /// Earth's dipole strength M, T m³.
    pub earth_dipole_t_m3: f64,
    /// Latitude factor λ of eq 2.61 (1 at the magnetic equator... as the thesis uses it).
    pub latitude_factor: f64,
    /// Spacecraft residual dipole D, body axes, A m².
    pub residual_dipole_a_m2: [Param; 3],
}

/// Which attitude and rate the controller is fed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// The true state (thesis §4.1).
    Truth,
    /// The linear KF's estimate.
    Kf,
    /// The EKF's estimate.
    Ekf,
    /// The MEKF's estimate (no torque before its first star-tracker measurement).
    Mekf,
    /// The SMO's estimate.
    Smo,
}

impl Feedback {
    /// The estimator in the loop (`None`: the truth).
    pub fn estimator(self) -> Option<EstimatorName> {
        match self {
            Feedback::Truth => None,
            Feedback::Kf => Some(EstimatorName::Kf),
            Feedback::Ekf => Some(EstimatorName::Ekf),
            Feedback::Mekf => Some(EstimatorName::Mekf),
            Feedback::Smo => Some(EstimatorName::Smo),
        }
    }
}

/// PD controller, eq 2.47.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    /// Closed-loop natural frequency ωn, rad/s: Kp = 2 J ωn² per axis.
    pub natural_frequency_rad_s: f64,
    /// Damping ratio ζ: Kd = 2 ζ ωn J per axis.
    pub damping_ratio: f64,
    /// Explicit Kp per axis, N m, overriding ωn.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp_n_m: Option<[f64; 3]>,
    /// Explicit Kd per axis, N m s, overriding ωn and ζ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kd_n_m_s: Option<[f64; 3]>,
    /// Per-axis torque limit, N m; absent = no saturation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation_n_m: Option<[f64; 3]>,
    /// Desired attitude relative to LVLH (identity = nadir pointing).
    pub q_desired_lvlh: [f64; 4],
    /// What the controller is fed.
    pub feedback: Feedback,
}

/// Rate-integrating gyro triad (SPEC §3, eq 3.63–3.66).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gyro {
    /// Sample rate, Hz; 1/(rate·dt) must be a whole number of steps.
    pub rate_hz: f64,
    /// Angle random walk σv, rad/s^½.
    pub arw_rad_per_sqrt_s: f64,
    /// Rate random walk σu, rad/s^(3/2).
    pub rrw_rad_per_s_3_2: f64,
    /// Bias at t = 0 per axis, deg/h.
    pub initial_bias_deg_h: [Param; 3],
    /// Scale-factor error per axis, ppm.
    pub scale_factor_ppm: [Param; 3],
}

/// Star-tracker assembly (SPEC §3, Tables 3.1–3.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StarTracker {
    /// Sample rate, Hz; 1/(rate·dt) must be a whole number of steps.
    pub rate_hz: f64,
    /// Normal Mode limit: no output above this body rate, deg/s; absent = gate off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_rate_deg_s: Option<f64>,
    /// Body-rate breakpoints of the noise table, deg/s, strictly increasing.
    pub noise_rates_deg_s: [f64; 4],
    /// High-frequency noise 3σ about sensor X (boresight, roll) at each breakpoint, arcsec.
    pub noise_x_arcsec_3sigma: [f64; 4],
    /// High-frequency noise 3σ about sensor Y at each breakpoint, arcsec.
    pub noise_y_arcsec_3sigma: [f64; 4],
    /// High-frequency noise 3σ about sensor Z at each breakpoint, arcsec.
    pub noise_z_arcsec_3sigma: [f64; 4],
    /// The heads (1 to 3).
    pub heads: Vec<Head>,
}

/// One star-tracker head.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Head {
    /// Label.
    pub name: String,
    /// Nominal mount q_S0←B, scalar first (normalised when used).
    pub mount_q_sensor_body: [f64; 4],
    /// Constant bias per sensor axis (X roll, Y, Z), arcsec.
    pub bias_arcsec: [Param; 3],
    /// Low-frequency error per sensor axis, 3σ, arcsec (Table 3.1): a sinusoid at the orbital
    /// rate whose RMS is σ = value/3.
    pub low_frequency_arcsec_3sigma: [Param; 3],
    /// Low-frequency error phase per sensor axis, rad.
    pub low_frequency_phase_rad: [Param; 3],
    /// Misalignment of the true mount vs the nominal, per sensor axis, arcsec.
    pub misalignment_arcsec: [Param; 3],
}
