//! Per-instance parameters of the truth model and sensors: everything one Monte Carlo instance
//! needs, already sampled from its dispersions and reduced to SI units and radians.
//!
//! These are built on the host from a scenario (engine crate, `scenario` module) and are the
//! same values the GPU receives per instance.

use crate::constants::MAX_HEADS;
use crate::quaternion::Quat;
use nalgebra::{Matrix3, Vector3};

/// Circular orbit and the analytic LVLH frame (SPEC §2, thesis §2.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitParams {
    /// Orbital rate ω0 = √(μ/r³), rad/s.
    pub omega0_rad_s: f64,
    /// Orbit radius r = R⊕ + h, m.
    pub radius_m: f64,
    /// Orbital speed V = √(μ/r), m/s.
    pub speed_m_s: f64,
    /// Attitude of LVLH relative to ECI at t = 0, q_LI(0).
    pub q_li0: Quat,
}

/// Rigid body (eq 4.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyParams {
    /// Inertia about the centre of mass in body axes, kg m².
    pub inertia: Matrix3<f64>,
    /// Its inverse.
    pub inertia_inv: Matrix3<f64>,
}

/// Disturbance torques (SPEC §2 table); a scale of 0 switches a torque off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueParams {
    /// Multiplier of the gravity-gradient torque (eq 2.56), 1 = nominal.
    pub gravity_gradient_scale: f64,
    /// Drag force magnitude ½ ρ Cd A V², already scaled, N (eq 2.58).
    pub drag_force_n: f64,
    /// Drag centre of pressure relative to the centre of mass, body axes, m.
    pub drag_cp_m: Vector3<f64>,
    /// Solar-pressure force magnitude p A (1 + r_f), already scaled, N (eq 2.59).
    pub srp_force_n: f64,
    /// Solar-pressure centre of pressure, body axes, m.
    pub srp_cp_m: Vector3<f64>,
    /// Unit vector to the Sun in ECI (fixed).
    pub sun_eci: Vector3<f64>,
    /// Geomagnetic field magnitude 2 M λ / r³, already scaled, T (eq 2.61).
    pub mag_field_t: f64,
    /// Residual magnetic dipole of the spacecraft, body axes, A m².
    pub mag_dipole_am2: Vector3<f64>,
}

/// PD attitude control (eq 2.47–2.48).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlParams {
    /// Proportional gain per axis, N m (per unit quaternion vector part).
    pub kp: Vector3<f64>,
    /// Derivative gain per axis, N m s.
    pub kd: Vector3<f64>,
    /// Desired attitude relative to LVLH, q_des.
    pub q_des: Quat,
    /// Per-axis torque limit, N m, applied when `saturate` is set.
    pub saturation_nm: Vector3<f64>,
    /// Whether the per-axis saturation is applied.
    pub saturate: bool,
}

/// Rate-integrating gyro triad (eq 3.63–3.66, SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroParams {
    /// Truth steps per gyro sample.
    pub period_steps: u32,
    /// Angle random walk σv, rad/s^½.
    pub sigma_v: f64,
    /// Rate random walk σu, rad/s^(3/2).
    pub sigma_u: f64,
    /// Scale-factor error per axis (dimensionless, 100 ppm = 1e-4).
    pub scale_factor: Vector3<f64>,
    /// Bias at t = 0 per axis, rad/s.
    pub bias0_rad_s: Vector3<f64>,
}

/// Rate breakpoints of the high-frequency noise table (Table 3.2), rad/s.
pub type NoiseRates = [f64; 4];

/// One star-tracker head (eq 3.61, SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadParams {
    /// Nominal mount q_S0←B.
    pub q_s0b: Quat,
    /// Misalignment δq_mis (true vs nominal, sensor axes), constant per run.
    pub q_mis: Quat,
    /// Bias δq_bias (sensor axes), constant per run.
    pub q_bias: Quat,
    /// Low-frequency error amplitude per sensor axis (√2 σ), rad.
    pub lf_amplitude_rad: Vector3<f64>,
    /// Low-frequency error phase per sensor axis, rad.
    pub lf_phase_rad: Vector3<f64>,
    /// High-frequency noise 1σ per sensor axis (rows X, Y, Z) at each rate breakpoint, rad.
    pub noise_sigma_rad: [[f64; 4]; 3],
}

/// The star-tracker assembly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StarTrackerParams {
    /// Truth steps per star-tracker sample.
    pub period_steps: u32,
    /// Number of heads in use (≤ MAX_HEADS).
    pub n_heads: u32,
    /// The heads; entries past `n_heads` are ignored.
    pub heads: [HeadParams; MAX_HEADS as usize],
    /// Breakpoints of the noise table, body rate magnitude, rad/s.
    pub noise_rates_rad_s: NoiseRates,
    /// No output above this body rate, rad/s (Normal Mode limit); `None` = gate off.
    pub max_rate_rad_s: Option<f64>,
    /// Low-frequency error angular frequency, rad/s (the orbital rate).
    pub lf_omega_rad_s: f64,
}

/// Initial truth state relative to LVLH.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialState {
    /// q_BL(0).
    pub q_bl: Quat,
    /// ω_BL(0), body axes, rad/s.
    pub rate_bl_rad_s: Vector3<f64>,
}

/// Tuning of a 7-state KF/EKF (SPEC §4; the thesis gives only P0 of eq 4.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterTuning {
    /// Initial covariance on every state (eq 4.2: 1e-6).
    pub p0: f64,
    /// Process-noise density on each quaternion component, 1/s.
    pub q_quat: f64,
    /// Process-noise density on each rate component (unmodelled torques), rad²/s³.
    pub q_rate: f64,
    /// Gyro measurement variance per axis, (rad/s)².
    pub r_gyro: f64,
    /// Star-tracker measurement variance per quaternion component.
    pub r_quat: f64,
}

/// Sliding-mode observer gains, state order [ω (3); q (4)] (eq 3.55, 4.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoGains {
    /// Luenberger gains H, 1/s.
    pub luenberger: [f64; 7],
    /// Switching gains K (per unit of the state's rate of change).
    pub switching: [f64; 7],
    /// Boundary layer φ of the saturation (eq 3.56).
    pub boundary_layer: f64,
}

/// MEKF tuning (Markley & Crassidis 2014 ch. 6–7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfTuning {
    /// Prior 1σ of the attitude at initialisation (first star-tracker measurement), rad.
    pub p0_attitude_rad: f64,
    /// Prior 1σ of each gyro-bias component, rad/s.
    pub p0_bias_rad_s: f64,
    /// Prior 1σ of each scale-factor component.
    pub p0_scale_factor: f64,
    /// Prior 1σ of each misalignment component of each head (sensor axes), rad.
    pub p0_misalignment_rad: [f64; MAX_HEADS as usize],
    /// Random-walk density on the misalignment states (absorbs the slow low-frequency error), rad²/s.
    pub q_misalignment: f64,
    /// Variance σ² of the low-frequency error per sensor axis of each head (the prior of its
    /// oscillator states), rad².
    pub lf_variance: [[f64; 3]; MAX_HEADS as usize],
}

/// The estimators' configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorParams {
    /// Initial q_BL of KF, EKF and SMO (thesis presets: identity; SPEC §4).
    pub initial_q_bl: Quat,
    /// Initial rate of KF, EKF and SMO, rad/s.
    pub initial_rate_rad_s: Vector3<f64>,
    /// Linear KF.
    pub kf: FilterTuning,
    /// EKF.
    pub ekf: FilterTuning,
    /// SMO.
    pub smo: SmoGains,
    /// Sub-steps of the SMO's model propagation per step.
    pub smo_substeps: u32,
    /// MEKF.
    pub mekf: MekfTuning,
}

/// Everything one instance needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InstanceParams {
    /// Integration step, s.
    pub dt_s: f64,
    /// Orbit and LVLH.
    pub orbit: OrbitParams,
    /// Rigid body.
    pub body: BodyParams,
    /// Disturbances.
    pub torques: TorqueParams,
    /// Controller.
    pub control: ControlParams,
    /// Gyro.
    pub gyro: GyroParams,
    /// Star trackers.
    pub star_tracker: StarTrackerParams,
    /// Initial state.
    pub initial: InitialState,
    /// Estimators.
    pub estimators: EstimatorParams,
}

#[cfg(test)]
pub mod tests_support {
    //! A plausible instance for unit tests that cannot reach the scenario loader.
    use super::*;
    use nalgebra::Matrix3;

    /// Thesis-like values; every estimator setting non-degenerate.
    pub fn instance() -> InstanceParams {
        let inertia = Matrix3::from_diagonal(&Vector3::new(3000.0, 21000.0, 20000.0));
        let head = HeadParams {
            q_s0b: Quat([0.2501, -0.25, 0.067, 0.933]).normalized(),
            q_mis: Quat::IDENTITY,
            q_bias: Quat::IDENTITY,
            lf_amplitude_rad: Vector3::zeros(),
            lf_phase_rad: Vector3::zeros(),
            noise_sigma_rad: [[1.2e-5; 4]; 3],
        };
        let tuning = FilterTuning { p0: 1e-6, q_quat: 1e-12, q_rate: 1e-12, r_gyro: 1e-12, r_quat: 1e-9 };
        InstanceParams {
            dt_s: 0.1,
            orbit: OrbitParams {
                omega0_rad_s: 1.13e-3,
                radius_m: 6.778e6,
                speed_m_s: 7668.6,
                q_li0: Quat::IDENTITY,
            },
            body: BodyParams { inertia, inertia_inv: inertia.try_inverse().unwrap() },
            torques: TorqueParams {
                gravity_gradient_scale: 1.0,
                drag_force_n: 2.6e-3,
                drag_cp_m: Vector3::z(),
                srp_force_n: 3.6e-5,
                srp_cp_m: Vector3::z(),
                sun_eci: Vector3::x(),
                mag_field_t: 5e-5,
                mag_dipole_am2: Vector3::z(),
            },
            control: ControlParams {
                kp: Vector3::new(15.0, 105.0, 100.0),
                kd: Vector3::new(210.0, 1470.0, 1400.0),
                q_des: Quat::IDENTITY,
                saturation_nm: Vector3::zeros(),
                saturate: false,
            },
            gyro: GyroParams {
                period_steps: 1,
                sigma_v: 3.16e-7,
                sigma_u: 3.16e-10,
                scale_factor: Vector3::zeros(),
                bias0_rad_s: Vector3::zeros(),
            },
            star_tracker: StarTrackerParams {
                period_steps: 1,
                n_heads: 2,
                heads: [head; MAX_HEADS as usize],
                noise_rates_rad_s: [0.0017, 0.0087, 0.0175, 0.07],
                max_rate_rad_s: None,
                lf_omega_rad_s: 1.13e-3,
            },
            initial: InitialState { q_bl: Quat::IDENTITY, rate_bl_rad_s: Vector3::zeros() },
            estimators: EstimatorParams {
                initial_q_bl: Quat::IDENTITY,
                initial_rate_rad_s: Vector3::zeros(),
                kf: tuning,
                ekf: tuning,
                smo: SmoGains { luenberger: [0.005; 7], switching: [10.0; 7], boundary_layer: 0.003 },
                smo_substeps: 1,
                mekf: MekfTuning {
                    p0_attitude_rad: 1e-4,
                    p0_bias_rad_s: 5e-7,
                    p0_scale_factor: 1e-4,
                    p0_misalignment_rad: [1.5e-4; MAX_HEADS as usize],
                    q_misalignment: 0.0,
                    lf_variance: [[1e-11; 3]; MAX_HEADS as usize],
                },
            },
        }
    }
}
