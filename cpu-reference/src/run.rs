//! One Monte Carlo run on the reference: truth, sensors and the chosen estimators side by side,
//! the controller fed the truth or one of them, with the SPEC §5 metrics at every logged time
//! and the run's summary. The CPU engine runs this per instance; `attmc replay` uses it for a
//! full trace.

use crate::bank::{self, Bank, CONTROL, EKF, EstimatorSet, KF, MEKF, SLOTS, SMO};
use crate::constants::{ARCSEC_PER_RAD, DEG_PER_RAD};
use crate::ekf::{self, Filter7};
use crate::estimator::{StepInputs, match_hemisphere};
use crate::lvlh;
use crate::mekf::CALIBRATED_HEADS;
use crate::params::InstanceParams;
use crate::quaternion::{Quat, ZERO, relative_rotation};
use crate::truth::{self, RunStreams, TruthState};
use nalgebra::{SMatrix, SVector, Vector3};

/// Metrics logged per estimator, in column order.
pub const PER_ESTIMATOR: [&str; 3] = ["att_err_arcsec", "rate_err_deg_h", "nees"];
/// Extra MEKF metrics.
pub const MEKF_EXTRA: [&str; 5] =
    ["bias_err_deg_h", "scale_err_ppm", "mis1_err_arcsec", "mis2_err_arcsec", "nees_att"];
/// The controller's metric: the true pointing error, angle of q_des⁻¹ ⊗ q_BL, arcsec.
pub const POINTING: &str = "pointing_err_arcsec";
/// Per-axis columns of each estimator (from [`axis_column`]): the signed attitude error, the
/// small-angle vector of q̂ ⊗ q⁻¹ in body axes (estimate relative to truth), then the filter's
/// own 1σ about the same axes (never defined for the SMO, which has no covariance), arcsec.
pub const AXIS_METRICS: [&str; 6] = [
    "att_err_x_arcsec",
    "att_err_y_arcsec",
    "att_err_z_arcsec",
    "att_sigma_x_arcsec",
    "att_sigma_y_arcsec",
    "att_sigma_z_arcsec",
];
/// The MEKF's calibration states per axis (from [`cal_column`]): gyro bias (body axes), scale
/// factor, the calibrated heads' misalignments (sensor axes); each the signed error,
/// estimate − truth, then the filter's 1σ.
pub const CAL_METRICS: [[&str; 6]; 4] = [
    [
        "bias_err_x_deg_h",
        "bias_err_y_deg_h",
        "bias_err_z_deg_h",
        "bias_sigma_x_deg_h",
        "bias_sigma_y_deg_h",
        "bias_sigma_z_deg_h",
    ],
    [
        "scale_err_x_ppm",
        "scale_err_y_ppm",
        "scale_err_z_ppm",
        "scale_sigma_x_ppm",
        "scale_sigma_y_ppm",
        "scale_sigma_z_ppm",
    ],
    [
        "mis1_err_x_arcsec",
        "mis1_err_y_arcsec",
        "mis1_err_z_arcsec",
        "mis1_sigma_x_arcsec",
        "mis1_sigma_y_arcsec",
        "mis1_sigma_z_arcsec",
    ],
    [
        "mis2_err_x_arcsec",
        "mis2_err_y_arcsec",
        "mis2_err_z_arcsec",
        "mis2_sigma_x_arcsec",
        "mis2_sigma_y_arcsec",
        "mis2_sigma_z_arcsec",
    ],
];
/// Number of metrics per logged time.
pub const N_METRICS: usize = crate::constants::RUN_N_METRICS as usize;
const AXES0: usize = crate::constants::RUN_COL_AXES as usize;
const CAL0: usize = crate::constants::RUN_COL_CAL as usize;
const _: () = assert!(
    AXES0 == 4 * PER_ESTIMATOR.len() + MEKF_EXTRA.len()
        && CAL0 == AXES0 + 4 * AXIS_METRICS.len()
        && N_METRICS == CAL0 + 6 * CAL_METRICS.len() + 1
        && CAL_METRICS.len() == 2 + CALIBRATED_HEADS,
    "one name per metric column"
);
/// Column of the pointing error (the last).
pub const POINTING_COLUMN: usize = N_METRICS - 1;

/// The gyro bias's group of [`CAL_METRICS`].
pub const CAL_BIAS: usize = 0;
/// The scale factor's group.
pub const CAL_SCALE: usize = 1;
/// Head 0's misalignment group (head h: `CAL_MIS0 + h`).
pub const CAL_MIS0: usize = 2;

/// (slot name, metric) of metric column i.
pub fn metric_name(i: usize) -> (&'static str, &'static str) {
    let n = PER_ESTIMATOR.len();
    if i < 4 * n {
        (bank::NAMES[i / n], PER_ESTIMATOR[i % n])
    } else if i < AXES0 {
        ("mekf", MEKF_EXTRA[i - 4 * n])
    } else if i < CAL0 {
        (bank::NAMES[(i - AXES0) / 6], AXIS_METRICS[(i - AXES0) % 6])
    } else if i < POINTING_COLUMN {
        ("mekf", CAL_METRICS[(i - CAL0) / 6][(i - CAL0) % 6])
    } else {
        (bank::SLOT_NAMES[CONTROL], POINTING)
    }
}

/// Summary slot (estimator index, or [`CONTROL`]) of metric column i. Twin: `run_metric_slot`
/// in run_acc.wgsl.
pub fn metric_estimator(i: usize) -> usize {
    let n = PER_ESTIMATOR.len();
    if i < 4 * n {
        i / n
    } else if i < AXES0 {
        MEKF
    } else if i < CAL0 {
        (i - AXES0) / 6
    } else if i < POINTING_COLUMN {
        MEKF
    } else {
        CONTROL
    }
}

/// Whether metric column i is a signed per-axis error (its ensemble mean may sit near zero;
/// every other metric is a magnitude, a standard deviation or a NEES, never negative).
pub fn metric_is_signed(i: usize) -> bool {
    let block = |from: usize, to: usize| (from..to).contains(&i) && (i - from) % 6 < 3;
    block(AXES0, CAL0) || block(CAL0, POINTING_COLUMN)
}

/// Column of estimator `est`'s attitude error (`sigma` false) or 1σ about body `axis`.
pub fn axis_column(est: usize, sigma: bool, axis: usize) -> usize {
    AXES0 + 6 * est + 3 * usize::from(sigma) + axis
}

/// Column of the MEKF's calibration group `group` (`CAL_*`): its error (`sigma` false) or 1σ
/// about `axis`.
pub fn cal_column(group: usize, sigma: bool, axis: usize) -> usize {
    CAL0 + 6 * group + 3 * usize::from(sigma) + axis
}

/// The column whose value a slot's convergence, RMS and divergence are judged on: an
/// estimator's attitude error, the controller's pointing error.
pub fn error_column(slot: usize) -> usize {
    if slot == CONTROL { POINTING_COLUMN } else { metric_index(slot, 0) }
}

/// Column of `metric` of estimator `est`.
pub fn metric_index(est: usize, metric: usize) -> usize {
    est * PER_ESTIMATOR.len() + metric
}

/// Settings of a run beyond its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSettings {
    /// Truth steps.
    pub steps: u32,
    /// Steps between logged samples.
    pub log_period_steps: u32,
    /// Steady-state window: the last `steady_fraction` of the run (SPEC §5: 0.2).
    pub steady_fraction: f64,
    /// Convergence threshold on the attitude error, rad (SPEC §5: 0.01°).
    pub convergence_rad: f64,
    /// Divergence threshold on the attitude error in the window, rad (SPEC §5: 10°).
    pub divergence_rad: f64,
    /// The estimators run.
    pub estimators: EstimatorSet,
    /// The estimator whose attitude and rate the controller is fed (`None`: the truth).
    pub feedback: Option<usize>,
}

/// Per-slot summary of one run: of an estimator (its attitude error), or of the controller
/// (the pointing error; `thesis_mis_err_arcsec` and `chatter_arcsec` NaN).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorSummary {
    /// RMS attitude error over the steady window, arcsec.
    pub att_rms_arcsec: f64,
    /// Largest attitude error over the steady window, arcsec.
    pub att_max_arcsec: f64,
    /// First time after which the attitude error stays below the threshold, s (NaN: never).
    pub convergence_s: f64,
    /// Non-finite state, or attitude error above the divergence threshold in the window.
    pub diverged: bool,
    /// Thesis misalignment residual (eq 4.6) averaged over the window, minus the truth, per
    /// head and sensor axis, arcsec.
    pub thesis_mis_err_arcsec: [[f64; 3]; CALIBRATED_HEADS],
    /// Chattering: RMS over the steady window of the step-to-step change of the attitude-error
    /// vector, divided by √2 (for a white error this is its standard deviation; a slowly
    /// varying error contributes nothing), arcsec. NaN when the window holds fewer than two steps.
    pub chatter_arcsec: f64,
}

/// A run's outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutput {
    /// Metric values at each logged time (t = 0 excluded), NaN where not defined.
    pub metrics: Vec<[f64; N_METRICS]>,
    /// Times of the logged samples, s.
    pub times_s: Vec<f64>,
    /// Per slot (the four estimators, then the controller).
    pub summary: [EstimatorSummary; SLOTS],
    /// MEKF misalignment estimate minus truth at the end, per head and axis, arcsec (NaN when
    /// the MEKF is not run).
    pub mekf_mis_err_arcsec: [[f64; 3]; CALIBRATED_HEADS],
}

/// The truth misalignment a head's estimate should match: the composition of its bias and
/// misalignment (they cannot be told apart), as a rotation vector in sensor axes.
pub fn true_misalignment(p: &InstanceParams, h: usize) -> Vector3<f64> {
    let head = &p.star_tracker.heads[h];
    head.q_bias.mul(&head.q_mis).to_rotvec()
}

/// NEES of a 7-state filter on [δθ; δω].
fn nees7(f: &Filter7, q_true: &Quat, w_true: &Vector3<f64>) -> f64 {
    let q_hat = f.q();
    let q_t = match_hemisphere(q_true, &q_hat);
    let dq = SVector::<f64, 4>::from_column_slice(&q_t.0) - SVector::<f64, 4>::from_column_slice(&q_hat.0);
    let dth = 2.0 * ekf::xi(&q_hat).transpose() * dq;
    let dw = w_true - f.w();
    let e = SVector::<f64, 6>::from_column_slice(&[dth.x, dth.y, dth.z, dw.x, dw.y, dw.z]);
    match f.angle_rate_covariance().try_inverse() {
        Some(pi) => (e.transpose() * pi * e)[0],
        None => f64::NAN,
    }
}

/// The true pointing error: the angle of q_des⁻¹ ⊗ q_BL, arcsec.
pub fn pointing_error_arcsec(p: &InstanceParams, q_bl: &Quat) -> f64 {
    p.control.q_des.angle_to(q_bl) * ARCSEC_PER_RAD
}

/// Metric values at one logged time (NaN for the estimators not in `set`).
pub fn metrics_at(p: &InstanceParams, s: &TruthState, b: &Bank, set: EstimatorSet) -> [f64; N_METRICS] {
    let mut m = [f64::NAN; N_METRICS];
    let (q_bl, _) = truth::relative_to_lvlh(p, s);
    let to_deg_h = DEG_PER_RAD * 3600.0;
    m[POINTING_COLUMN] = pointing_error_arcsec(p, &q_bl);
    // Per-axis values of a group: the error, then the 1σ from the variances (NaN where a
    // variance is negative: an indefinite covariance has no standard deviation).
    let put =
        |m: &mut [f64; N_METRICS], c0: usize, err: &Vector3<f64>, var: Option<Vector3<f64>>, unit: f64| {
            for a in 0..3 {
                m[c0 + a] = err[a] * unit;
                if let Some(v) = var {
                    m[c0 + 3 + a] = v[a].sqrt() * unit;
                }
            }
        };
    for (i, f) in [(KF, &b.kf), (EKF, &b.ekf)] {
        if set.has(i) {
            let q_hat = f.q().normalized();
            m[metric_index(i, 0)] = q_hat.angle_to(&q_bl) * ARCSEC_PER_RAD;
            m[metric_index(i, 1)] = (f.w() - s.w_bi).norm() * to_deg_h;
            m[metric_index(i, 2)] = nees7(f, &q_bl, &s.w_bi);
            let err = relative_rotation(&q_hat, &ZERO, &q_bl, &ZERO).to_rotvec();
            let c = f.angle_rate_covariance();
            put(
                &mut m,
                axis_column(i, false, 0),
                &err,
                Some(c.diagonal().fixed_rows::<3>(0).into()),
                ARCSEC_PER_RAD,
            );
        }
    }
    if set.has(SMO) {
        m[metric_index(SMO, 0)] = b.smo.q.angle_to(&q_bl) * ARCSEC_PER_RAD;
        m[metric_index(SMO, 1)] = (b.smo.w - s.w_bi).norm() * to_deg_h;
        let err = relative_rotation(&b.smo.q, &ZERO, &q_bl, &ZERO).to_rotvec();
        put(&mut m, axis_column(SMO, false, 0), &err, None, ARCSEC_PER_RAD);
    }
    let k = &b.mekf;
    if set.has(MEKF) && k.initialised {
        // The estimate is the pair q + q_lo; δθ from the difference (quaternion::relative_rotation).
        let rel = relative_rotation(&k.q, &k.q_lo, &s.q_bi, &s.q_bi_lo);
        m[metric_index(MEKF, 0)] = rel.angle() * ARCSEC_PER_RAD;
        m[metric_index(MEKF, 1)] = (k.w - s.w_bi).norm() * to_deg_h;
        // δθ = rotvec(q ⊗ q̂⁻¹) = −rotvec(q̂ ⊗ q⁻¹).
        let dth = -rel.to_rotvec();
        // Errors of the compensated pairs: (truth − hi) − lo.
        let db = (s.gyro_bias - k.bias) - k.bias_lo;
        let dk = (p.gyro.scale_factor - k.scale) - k.scale_lo;
        let mut e = SVector::<f64, { crate::mekf::N }>::zeros();
        e.fixed_rows_mut::<3>(0).copy_from(&dth);
        e.fixed_rows_mut::<3>(3).copy_from(&db);
        e.fixed_rows_mut::<3>(6).copy_from(&dk);
        let mut mis_err = [f64::NAN; CALIBRATED_HEADS];
        for h in 0..CALIBRATED_HEADS.min(p.star_tracker.n_heads as usize) {
            let dm = (true_misalignment(p, h) - k.mis[h]) - k.mis_lo[h];
            e.fixed_rows_mut::<3>(9 + 3 * h).copy_from(&dm);
            mis_err[h] = dm.norm() * ARCSEC_PER_RAD;
            // The true low-frequency oscillator (a, b) = A (sin, cos)(ω0 t + φ).
            let head = &p.star_tracker.heads[h];
            let t = truth::time_of(p, s.step);
            for i in 0..3 {
                let (sn, cs) =
                    crate::mathfn::sincos(p.star_tracker.lf_omega_rad_s * t + head.lf_phase_rad[i]);
                let amp = head.lf_amplitude_rad[i];
                e[crate::mekf::LF0 + 6 * h + i] = (amp * sn - k.lf[h].0[i]) - k.lf_lo[h].0[i];
                e[crate::mekf::LF0 + 6 * h + 3 + i] = (amp * cs - k.lf[h].1[i]) - k.lf_lo[h].1[i];
            }
        }
        m[metric_index(MEKF, 2)] = k.p.try_inverse().map_or(f64::NAN, |pi| (e.transpose() * pi * e)[0]);
        // Per axis, estimate − truth = −e, with the diagonal of P.
        let var = |at: usize| Vector3::new(k.p[(at, at)], k.p[(at + 1, at + 1)], k.p[(at + 2, at + 2)]);
        put(&mut m, axis_column(MEKF, false, 0), &-dth, Some(var(0)), ARCSEC_PER_RAD);
        put(&mut m, cal_column(CAL_BIAS, false, 0), &-db, Some(var(3)), to_deg_h);
        put(&mut m, cal_column(CAL_SCALE, false, 0), &-dk, Some(var(6)), 1e6);
        for h in 0..CALIBRATED_HEADS.min(p.star_tracker.n_heads as usize) {
            let dm = Vector3::new(e[9 + 3 * h], e[10 + 3 * h], e[11 + 3 * h]);
            put(&mut m, cal_column(CAL_MIS0 + h, false, 0), &-dm, Some(var(9 + 3 * h)), ARCSEC_PER_RAD);
        }
        let base = 4 * PER_ESTIMATOR.len();
        m[base] = db.norm() * to_deg_h;
        m[base + 1] = dk.norm() * 1e6;
        m[base + 2] = mis_err[0];
        m[base + 3] = mis_err[1];
        let p3: SMatrix<f64, 3, 3> = k.p.fixed_view::<3, 3>(0, 0).into();
        m[base + 4] = p3.try_inverse().map_or(f64::NAN, |pi| (dth.transpose() * pi * dth)[0]);
    }
    m
}

/// q̂_BI of estimator i (KF/EKF/SMO estimate q_BL); `None` when it is not run or has no
/// estimate yet.
fn estimate_bi(p: &InstanceParams, b: &Bank, i: usize, t_s: f64, set: EstimatorSet) -> Option<Quat> {
    if !set.has(i) {
        return None;
    }
    estimates_bi(p, t_s, &b.kf.q(), &b.ekf.q(), &b.smo.q, b.mekf.initialised.then_some(b.mekf.q))[i]
}

/// What the controller is fed by estimator i at time t (docs/model.md, "Feedback"): its attitude
/// relative to LVLH and ω̂_BL = ω̂_BI − A(q̂_BL) ω_LI. KF, EKF and SMO estimate q_BL directly
/// (the filters' quaternion normalised), the MEKF q_BI (taken to LVLH with q_LI(t)); `None`
/// while the MEKF has no estimate yet (the controller then commands no torque).
pub fn feedback_state(p: &InstanceParams, b: &Bank, i: usize, t_s: f64) -> Option<(Quat, Vector3<f64>)> {
    let w_li = lvlh::omega_li(&p.orbit);
    let relative = |q_bl: Quat, w_bi: Vector3<f64>| (q_bl, w_bi - q_bl.rotate(&w_li));
    match i {
        KF => Some(relative(b.kf.q().normalized(), b.kf.w())),
        EKF => Some(relative(b.ekf.q().normalized(), b.ekf.w())),
        SMO => Some(relative(b.smo.q, b.smo.w)),
        _ => b
            .mekf
            .initialised
            .then(|| lvlh::body_relative_to_lvlh(&p.orbit, &lvlh::q_li(&p.orbit, t_s), &b.mekf.q, &b.mekf.w)),
    }
}

/// q̂_BI of every estimator from its attitude estimate (KF/EKF x[0..4] and SMO q_BL, MEKF q_BI
/// once initialised), at time t.
pub fn estimates_bi(
    p: &InstanceParams,
    t_s: f64,
    kf: &Quat,
    ekf: &Quat,
    smo: &Quat,
    mekf: Option<Quat>,
) -> [Option<Quat>; 4] {
    let q_li = lvlh::q_li(&p.orbit, t_s);
    let mut out = [None; 4];
    out[KF] = Some(kf.normalized().mul(&q_li));
    out[EKF] = Some(ekf.normalized().mul(&q_li));
    out[SMO] = Some(smo.mul(&q_li));
    out[MEKF] = mekf;
    out
}

/// First step of the steady-state window (the last `steady_fraction` of the run).
pub fn window_start(set: &RunSettings) -> u32 {
    ((1.0 - set.steady_fraction) * f64::from(set.steps)).round() as u32
}

/// A run's summary accumulators, per slot (the four estimators' attitude errors, the
/// controller's pointing error; the residual and chattering sums for the estimators only). The
/// CPU engine fills them from its own steps; the GPU fills their WGSL twin `RunAccGpu`
/// (shaders/shared/run_acc.wgsl) on the device and the host widens it back to this type for
/// [`RunAcc::summarise`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunAcc {
    /// Σ e² of the slot's error over the logged samples in the window, rad².
    pub sum_sq: [f64; SLOTS],
    /// Logged samples in the window.
    pub n_win: [u32; SLOTS],
    /// Largest error in the window, rad (NaN once a NaN was logged there).
    pub max_err: [f64; SLOTS],
    /// Time of the last logged sample at or above the convergence threshold, s.
    pub last_above: [f64; SLOTS],
    /// Whether the most recent logged sample was at or above it (or NaN).
    pub above_now: [bool; SLOTS],
    /// Whether the estimator's state was ever seen non-finite (the controller's: the
    /// estimator in its loop).
    pub non_finite: [bool; SLOTS],
    /// Σ of the thesis misalignment residual per estimator and head, rad.
    pub mis_sum: [[Vector3<f64>; CALIBRATED_HEADS]; 4],
    /// Number of residuals per estimator and head.
    pub mis_n: [[u32; CALIBRATED_HEADS]; 4],
    /// Σ |e_k − e_(k−1)|² of the attitude-error vector over consecutive window steps, rad².
    pub chat_sum_sq: [f64; 4],
    /// Number of differences in `chat_sum_sq`.
    pub chat_n: [u32; 4],
    /// The previous window step's attitude-error vector (None before the first).
    pub prev_err: [Option<Vector3<f64>>; 4],
}

impl RunAcc {
    /// Mark the chosen estimators whose state is not finite now, and the controller when the
    /// estimator in its loop is one of them.
    pub fn note_finite(&mut self, bank: &Bank, set: &RunSettings) {
        for i in set.estimators.indices() {
            self.non_finite[i] |= !bank.is_finite(i);
        }
        if let Some(f) = set.feedback {
            self.non_finite[CONTROL] |= self.non_finite[f];
        }
    }

    /// Add each estimator's thesis misalignment residual (eq 4.6) for the heads measured this
    /// step: 2 vec(canonical(q_SI,m ⊗ (q_S0←B ⊗ q̂_BI)⁻¹)); `q_hat` per estimator (None: no
    /// estimate yet).
    pub fn add_residuals(&mut self, p: &InstanceParams, q_hat: &[Option<Quat>; 4], heads: &[Option<Quat>]) {
        let n_heads = (p.star_tracker.n_heads as usize).min(CALIBRATED_HEADS);
        for (i, q) in q_hat.iter().enumerate() {
            let Some(q_hat) = q else { continue };
            for h in 0..n_heads {
                if let Some(q_si) = heads[h] {
                    let pred = p.star_tracker.heads[h].q_s0b.mul(q_hat);
                    self.mis_sum[i][h] += relative_rotation(&q_si, &ZERO, &pred, &ZERO).vector() * 2.0;
                    self.mis_n[i][h] += 1;
                }
            }
        }
    }

    /// Fold one window step's attitude-error vectors e = rotvec(q_BI ⊗ q̂_BI⁻¹) into the
    /// chattering measure (an estimator with no estimate yet restarts its difference chain).
    pub fn add_step_errors(&mut self, q_true: &Quat, q_hat: &[Option<Quat>; 4]) {
        for (i, q) in q_hat.iter().enumerate() {
            let e = q.map(|q| relative_rotation(q_true, &ZERO, &q.normalized(), &ZERO).to_rotvec());
            if let (Some(e), Some(prev)) = (e, self.prev_err[i]) {
                self.chat_sum_sq[i] += (e - prev).norm_squared();
                self.chat_n[i] += 1;
            }
            self.prev_err[i] = e;
        }
    }

    /// Fold one logged sample's errors in (metric row `m`, time `t`), of every slot (an
    /// estimator not run logs NaN; its summary is never written).
    pub fn log_sample(&mut self, m: &[f64; N_METRICS], t: f64, in_window: bool, set: &RunSettings) {
        for i in 0..SLOTS {
            let e = m[error_column(i)] / ARCSEC_PER_RAD;
            self.above_now[i] = e.is_nan() || e >= set.convergence_rad;
            if self.above_now[i] {
                self.last_above[i] = t;
            }
            if in_window {
                self.sum_sq[i] += e * e;
                self.n_win[i] += 1;
                self.max_err[i] = if e.is_nan() { f64::NAN } else { self.max_err[i].max(e) };
            }
        }
    }

    /// The per-slot summary of the run (SPEC §5); an estimator not run gets
    /// [`EstimatorSummary::NONE`].
    pub fn summarise(&self, p: &InstanceParams, set: &RunSettings) -> [EstimatorSummary; SLOTS] {
        let n_heads = (p.star_tracker.n_heads as usize).min(CALIBRATED_HEADS);
        let mut out: [EstimatorSummary; SLOTS] = std::array::from_fn(|i| {
            if !set.estimators.has_slot(i) {
                return EstimatorSummary::NONE;
            }
            let mut thesis = [[f64::NAN; 3]; CALIBRATED_HEADS];
            let heads = if i == CONTROL { 0 } else { n_heads };
            for (h, th) in thesis.iter_mut().enumerate().take(heads) {
                let mean = self.mis_sum[i][h] / f64::from(self.mis_n[i][h].max(1));
                let d = (mean - true_misalignment(p, h)) * ARCSEC_PER_RAD;
                *th = [d.x, d.y, d.z];
            }
            let mx = self.max_err[i];
            EstimatorSummary {
                att_rms_arcsec: (self.sum_sq[i] / f64::from(self.n_win[i].max(1))).sqrt() * ARCSEC_PER_RAD,
                att_max_arcsec: mx * ARCSEC_PER_RAD,
                convergence_s: if self.above_now[i] { f64::NAN } else { self.last_above[i] },
                diverged: self.non_finite[i] || mx.is_nan() || mx > set.divergence_rad,
                thesis_mis_err_arcsec: thesis,
                chatter_arcsec: if i == CONTROL || self.chat_n[i] == 0 {
                    f64::NAN
                } else {
                    (self.chat_sum_sq[i] / (2.0 * f64::from(self.chat_n[i]))).sqrt() * ARCSEC_PER_RAD
                },
            }
        });
        // The controller's run is lost when the estimator in its loop diverged or the pointing
        // error is not finite; a pointing error above the divergence threshold is a slew still
        // under way (thesis case 1 starts 158° off), not a divergence.
        let lost = set.feedback.is_some_and(|f| out[f].diverged);
        let c = &mut out[CONTROL];
        c.diverged = self.non_finite[CONTROL] || c.att_max_arcsec.is_nan() || lost;
        out
    }
}

/// MEKF misalignment estimate minus truth per head and axis, arcsec (NaN for absent heads).
pub fn mekf_mis_err(
    p: &InstanceParams,
    mis: &[Vector3<f64>; CALIBRATED_HEADS],
) -> [[f64; 3]; CALIBRATED_HEADS] {
    let n_heads = (p.star_tracker.n_heads as usize).min(CALIBRATED_HEADS);
    let mut out = [[f64::NAN; 3]; CALIBRATED_HEADS];
    for h in 0..n_heads {
        let d = (mis[h] - true_misalignment(p, h)) * ARCSEC_PER_RAD;
        out[h] = [d.x, d.y, d.z];
    }
    out
}

impl EstimatorSummary {
    /// The summary of a slot that was not run (never written): NaN, not diverged.
    pub const NONE: Self = Self {
        att_rms_arcsec: f64::NAN,
        att_max_arcsec: f64::NAN,
        convergence_s: f64::NAN,
        diverged: false,
        thesis_mis_err_arcsec: [[f64::NAN; 3]; CALIBRATED_HEADS],
        chatter_arcsec: f64::NAN,
    };
}

/// Run one instance: truth, sensors and the chosen estimators, the controller fed what
/// `set.feedback` says.
pub fn simulate(p: &InstanceParams, seed: u64, run: u32, set: &RunSettings) -> RunOutput {
    simulate_traced(p, seed, run, set, |_| {})
}

/// One step of a run as `attmc replay` traces it: the truth after the step, the sensor
/// outputs produced in it and the estimators after processing them.
pub struct StepView<'a> {
    /// Time after the step, s.
    pub t_s: f64,
    /// Truth state.
    pub truth: &'a TruthState,
    /// Control torque applied during the step, N·m.
    pub control_nm: &'a Vector3<f64>,
    /// Sensor outputs of the step.
    pub meas: &'a truth::Measurements,
    /// The estimators (those not run keep their initial state).
    pub bank: &'a Bank,
}

/// [`simulate`], calling `trace` after every step (the full per-step trace of `attmc replay`).
pub fn simulate_traced(
    p: &InstanceParams,
    seed: u64,
    run: u32,
    set: &RunSettings,
    mut trace: impl FnMut(&StepView),
) -> RunOutput {
    let rng = RunStreams::new(seed, run);
    let mut s = truth::initial_state(p);
    let mut bank = Bank::new(p);
    let n_log = (set.steps / set.log_period_steps) as usize;
    let mut out = RunOutput {
        metrics: Vec::with_capacity(n_log),
        times_s: Vec::with_capacity(n_log),
        summary: [EstimatorSummary::NONE; SLOTS],
        mekf_mis_err_arcsec: [[f64::NAN; 3]; CALIBRATED_HEADS],
    };
    let window_start = window_start(set);
    let mut acc = RunAcc::default();

    let est = set.estimators;
    assert!(set.feedback.is_none_or(|f| est.has(f)), "the estimator in the loop is not run");
    for _ in 0..set.steps {
        let u = match set.feedback {
            None => truth::control_torque(p, &s, None),
            Some(f) => match feedback_state(p, &bank, f, truth::time_of(p, s.step)) {
                Some(fb) => truth::control_torque(p, &s, Some(fb)),
                None => Vector3::zeros(),
            },
        };
        let meas = truth::step(p, &mut s, &u, &rng);
        let t = truth::time_of(p, s.step);
        let inputs = StepInputs { t_s: t, control_nm: u, gyro: meas.gyro, heads: meas.heads };
        bank.step(p, &inputs, est);
        acc.note_finite(&bank, set);
        if s.step >= window_start {
            let q_hat = std::array::from_fn(|i| estimate_bi(p, &bank, i, t, est));
            acc.add_residuals(p, &q_hat, &meas.heads);
            acc.add_step_errors(&s.q_bi, &q_hat);
        }
        if s.step.is_multiple_of(set.log_period_steps) {
            let m = metrics_at(p, &s, &bank, est);
            acc.log_sample(&m, t, s.step >= window_start, set);
            out.metrics.push(m);
            out.times_s.push(t);
        }
        trace(&StepView { t_s: t, truth: &s, control_nm: &u, meas: &meas, bank: &bank });
    }
    out.summary = acc.summarise(p, set);
    if est.has(MEKF) {
        out.mekf_mis_err_arcsec = mekf_mis_err(p, &bank.mekf.mis);
    }
    out
}
