//! Full per-step traces of selected runs (`attmc run --trace-runs`, `attmc replay`): truth,
//! sensor outputs, control and every estimator's estimate at every step, from whichever
//! backend ran the campaign: the GPU's own pipeline trace (shaders/pipeline.wgsl, decoded
//! here) or the f64 reference (run.rs `simulate_traced`).

use attmc_reference::bank::Bank;
use attmc_reference::bank::{EstimatorSet, NAMES};
use attmc_reference::constants::{
    ARCSEC_PER_RAD, DEG_PER_RAD, EST_ATT_VAR, EST_EKF_X, EST_KF_X, EST_MEKF_CAL, EST_MEKF_CAL_VAR,
    EST_MEKF_ON, EST_MEKF_Q, EST_MEKF_W, EST_SMO_Q, EST_SMO_W, ESTIMATES_TRACE_WIDTH, MAX_HEADS, TR_CONTROL,
    TR_GYRO, TR_GYRO_BIAS, TR_GYRO_VALID, TR_HEAD_STRIDE, TR_HEAD0, TR_Q_BI, TR_W_BI, TRACE_WIDTH,
};
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::nalgebra::Vector3;
use attmc_reference::params::InstanceParams;
use attmc_reference::quaternion::Quat;
use attmc_reference::run::{
    CAL_BIAS, CAL_METRICS, CAL_MIS0, CAL_SCALE, StepView, estimates_bi, true_misalignment,
};
use attmc_reference::truth::{self, Measurements, TruthState};
use attmc_shaders::Precision;

/// One step of a run: the truth after the step, what the sensors put out at its end, the
/// control held over it, and each estimator's estimate after it.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceStep {
    /// Step index k (the state is the one at t = k·dt).
    pub step: u32,
    /// Time, s.
    pub t_s: f64,
    /// q_BI.
    pub q_bi: Quat,
    /// ω_BI, body axes, rad/s.
    pub w_bi: Vector3<f64>,
    /// q_BL (body relative to LVLH, derived from q_BI and t with the reference's lvlh.rs).
    pub q_bl: Quat,
    /// ω_BL, rad/s.
    pub w_bl: Vector3<f64>,
    /// Gyro bias β at the last gyro sample, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// Control torque applied during the step, N·m.
    pub control_nm: Vector3<f64>,
    /// Gyro sample at the end of the step, rad/s.
    pub gyro: Option<Vector3<f64>>,
    /// Star-tracker head samples q_SI at the end of the step.
    pub heads: [Option<Quat>; MAX_HEADS as usize],
    /// Each estimator's (q_BI, ω_BI) estimate, in `bank::NAMES` order (`None`: no estimate
    /// yet, the MEKF before its first star-tracker sample).
    pub estimates: [Option<(Quat, Vector3<f64>)>; 4],
    /// The variance of each filter's attitude error about body x, y, z, rad² (`None`: the SMO,
    /// which has no covariance, and the MEKF before its first estimate).
    pub att_var: [Option<Vector3<f64>>; 4],
    /// The MEKF's calibration errors with their variances (`None` before its first estimate).
    pub mekf_cal: Option<MekfCal>,
}

/// Groups of the MEKF's calibration states: gyro bias, scale factors, each calibrated head's
/// misalignment (run.rs `CAL_METRICS`, `CAL_*`).
pub const CAL_GROUPS: usize = 2 + CALIBRATED_HEADS;

/// The MEKF's calibration at one step, per group (run.rs `CAL_BIAS`, `CAL_SCALE`,
/// `CAL_MIS0 + h`) and axis: estimate − truth (rad/s, 1, rad; the misalignment against run.rs
/// `true_misalignment`) and the variance from the diagonal of P, the values of stats.csv's
/// `bias_err_x_deg_h` … `mis2_sigma_z_arcsec`; both NaN for a head the scenario does not have.
#[derive(Clone, Debug, PartialEq)]
pub struct MekfCal {
    /// Estimate − truth per group.
    pub err: [Vector3<f64>; CAL_GROUPS],
    /// P's diagonal at the group's rows.
    pub var: [Vector3<f64>; CAL_GROUPS],
}

impl MekfCal {
    /// From the estimates (bias, scale, misalignments: `3 · CAL_GROUPS` reals in mekf.rs state
    /// order), their low parts where known (the reference's compensated pairs; a GPU trace
    /// carries the high parts), the variances at the same rows, and the truth. The error is
    /// −((truth − hi) − lo), as run.rs `metrics_at` forms it.
    fn new(
        p: &InstanceParams,
        gyro_bias: &Vector3<f64>,
        est: &[f64],
        lo: Option<&[f64]>,
        var: &[f64],
    ) -> Self {
        let truth = |g: usize| match g {
            CAL_BIAS => *gyro_bias,
            CAL_SCALE => p.gyro.scale_factor,
            _ if g - CAL_MIS0 < p.star_tracker.n_heads as usize => true_misalignment(p, g - CAL_MIS0),
            _ => Vector3::repeat(f64::NAN),
        };
        // A head the scenario lacks has neither error nor σ (stats.csv leaves both out).
        let has = |g: usize| g < CAL_MIS0 || g - CAL_MIS0 < p.star_tracker.n_heads as usize;
        Self {
            err: std::array::from_fn(|g| {
                let lo = lo.map_or_else(Vector3::zeros, |l| v3(l, 3 * g as u32));
                -((truth(g) - v3(est, 3 * g as u32)) - lo)
            }),
            var: std::array::from_fn(
                |g| if has(g) { v3(var, 3 * g as u32) } else { Vector3::repeat(f64::NAN) },
            ),
        }
    }

    /// Of a bank whose MEKF has an estimate.
    fn of_bank(p: &InstanceParams, gyro_bias: &Vector3<f64>, b: &Bank) -> Option<Self> {
        b.mekf.initialised.then(|| {
            let (est, var) = mekf_cal_reals(b);
            let k = &b.mekf;
            let mut lo: Vec<f64> = k.bias_lo.iter().chain(k.scale_lo.iter()).copied().collect();
            lo.extend(k.mis_lo.iter().flat_map(|m| m.iter().copied()));
            Self::new(p, gyro_bias, &est, Some(&lo), &var)
        })
    }

    /// Scale of group `g` to the units of its stats.csv columns (°/h, ppm, arcsec).
    pub fn unit(g: usize) -> f64 {
        match g {
            CAL_BIAS => DEG_PER_RAD * 3600.0,
            CAL_SCALE => 1e6,
            _ => ARCSEC_PER_RAD,
        }
    }
}

/// The MEKF's calibration states and P's diagonal at their rows, as the trace stores them
/// (`EST_MEKF_CAL`, `EST_MEKF_CAL_VAR`).
fn mekf_cal_reals(b: &Bank) -> (Vec<f64>, Vec<f64>) {
    let k = &b.mekf;
    let mut est: Vec<f64> = k.bias.iter().chain(k.scale.iter()).copied().collect();
    est.extend(k.mis.iter().flat_map(|m| m.iter().copied()));
    let var = (3..3 + 3 * CAL_GROUPS).map(|r| k.p[(r, r)]).collect();
    (est, var)
}

/// The attitude variances of a bank's filters per body axis (rad², `TraceStep::att_var`):
/// the diagonal of T P Tᵀ of KF and EKF, of the MEKF's P.
pub fn bank_att_var(b: &Bank) -> [Option<Vector3<f64>>; 4] {
    let d7 = |c: attmc_reference::nalgebra::SMatrix<f64, 6, 6>| Vector3::new(c[(0, 0)], c[(1, 1)], c[(2, 2)]);
    let p = &b.mekf.p;
    [
        Some(d7(b.kf.angle_rate_covariance())),
        Some(d7(b.ekf.angle_rate_covariance())),
        b.mekf.initialised.then(|| Vector3::new(p[(0, 0)], p[(1, 1)], p[(2, 2)])),
        None,
    ]
}

/// The full trace of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunTrace {
    /// Run index.
    pub run: u32,
    /// The precision the values were computed in (f32 traces are written with f32's digits).
    pub precision: Precision,
    /// Steps 1 ..= the run's last, in order.
    pub steps: Vec<TraceStep>,
}

/// The quaternion at offset `at` of a record.
fn q4(s: &[f64], at: u32) -> Quat {
    let a = at as usize;
    Quat([s[a], s[a + 1], s[a + 2], s[a + 3]])
}

/// The 3-vector at offset `at` of a record.
fn v3(s: &[f64], at: u32) -> Vector3<f64> {
    let a = at as usize;
    Vector3::new(s[a], s[a + 1], s[a + 2])
}

/// Head `h`'s block in a truth record.
fn head_at(h: usize) -> usize {
    (TR_HEAD0 + TR_HEAD_STRIDE * h as u32) as usize
}

/// Write `v` at offset `at` of a record.
fn put(r: &mut [f64], at: u32, v: &[f64]) {
    r[at as usize..at as usize + v.len()].copy_from_slice(v);
}

fn truth_state(step: u32, q_bi: Quat, w_bi: Vector3<f64>, gyro_bias: Vector3<f64>) -> TruthState {
    let lo = attmc_reference::quaternion::ZERO;
    TruthState { step, q_bi, w_bi, gyro_bias, q_bi_gyro: q_bi, q_bi_lo: lo, q_bi_gyro_lo: lo }
}

impl TraceStep {
    /// One step of the reference's `simulate_traced`.
    pub fn from_view(p: &InstanceParams, v: &StepView) -> Self {
        let s = v.truth;
        let (q_bl, w_bl) = truth::relative_to_lvlh(p, s);
        let b = v.bank;
        let q_hat =
            estimates_bi(p, v.t_s, &b.kf.q(), &b.ekf.q(), &b.smo.q, b.mekf.initialised.then_some(b.mekf.q));
        let rates = [Some(b.kf.w()), Some(b.ekf.w()), b.mekf.initialised.then_some(b.mekf.w), Some(b.smo.w)];
        Self {
            step: s.step,
            t_s: v.t_s,
            q_bi: s.q_bi,
            w_bi: s.w_bi,
            q_bl,
            w_bl,
            gyro_bias: s.gyro_bias,
            control_nm: *v.control_nm,
            gyro: v.meas.gyro,
            heads: v.meas.heads,
            estimates: std::array::from_fn(|e| q_hat[e].zip(rates[e])),
            att_var: bank_att_var(b),
            mekf_cal: MekfCal::of_bank(p, &s.gyro_bias, b),
        }
    }

    /// Step `step` of a GPU pipeline trace record (`PIPELINE_TRACE_WIDTH` reals, widened to
    /// f64): the estimates (`ESTIMATES_TRACE_WIDTH`: q and ω of KF, EKF, SMO, MEKF, then the
    /// MEKF's initialised flag), then the truth record (truth_step.wgsl `truth_record`). The
    /// estimators' attitudes are turned into q_BI with the reference's `estimates_bi`.
    pub fn from_pipeline_record(p: &InstanceParams, step: u32, rec: &[f64]) -> Self {
        let (e, tr) = rec.split_at(ESTIMATES_TRACE_WIDTH as usize);
        assert_eq!(tr.len(), TRACE_WIDTH as usize, "a pipeline trace record");
        let t_s = truth::time_of(p, step);
        let s = truth_state(step, q4(tr, TR_Q_BI), v3(tr, TR_W_BI), v3(tr, TR_GYRO_BIAS));
        let (q_bl, w_bl) = truth::relative_to_lvlh(p, &s);
        let (kf, ekf, smo, mekf) = (q4(e, EST_KF_X), q4(e, EST_EKF_X), q4(e, EST_SMO_Q), q4(e, EST_MEKF_Q));
        let mekf_on = e[EST_MEKF_ON as usize] != 0.0;
        let q_hat = estimates_bi(p, t_s, &kf, &ekf, &smo, mekf_on.then_some(mekf));
        // x = [q; ω]: a filter's rate follows its quaternion.
        let rates = [
            Some(v3(e, EST_KF_X + 4)),
            Some(v3(e, EST_EKF_X + 4)),
            mekf_on.then(|| v3(e, EST_MEKF_W)),
            Some(v3(e, EST_SMO_W)),
        ];
        Self {
            step,
            t_s,
            q_bi: s.q_bi,
            w_bi: s.w_bi,
            q_bl,
            w_bl,
            gyro_bias: s.gyro_bias,
            control_nm: v3(tr, TR_CONTROL),
            gyro: (tr[TR_GYRO_VALID as usize] != 0.0).then(|| v3(tr, TR_GYRO)),
            heads: std::array::from_fn(|h| (tr[head_at(h)] != 0.0).then(|| q4(tr, head_at(h) as u32 + 1))),
            estimates: std::array::from_fn(|k| q_hat[k].zip(rates[k])),
            att_var: [
                Some(v3(e, EST_ATT_VAR)),
                Some(v3(e, EST_ATT_VAR + 3)),
                mekf_on.then(|| v3(e, EST_ATT_VAR + 6)),
                None,
            ],
            mekf_cal: mekf_on.then(|| {
                let (a, b) = (EST_MEKF_CAL as usize, EST_MEKF_CAL_VAR as usize);
                MekfCal::new(p, &s.gyro_bias, &e[a..a + 3 * CAL_GROUPS], None, &e[b..b + 3 * CAL_GROUPS])
            }),
        }
    }

    /// Attitude error of estimator `e` against the truth, arcsec (`None` without an estimate).
    pub fn att_err_arcsec(&self, e: usize) -> Option<f64> {
        self.estimates[e].map(|(q, _)| q.angle_to(&self.q_bi) * ARCSEC_PER_RAD)
    }

    /// Signed attitude error of estimator `e` per body axis, rotvec(q̂ ⊗ q⁻¹) (the columns
    /// `att_err_{x,y,z}_arcsec` of stats.csv), arcsec.
    pub fn att_err_axes_arcsec(&self, e: usize) -> Option<Vector3<f64>> {
        use attmc_reference::quaternion::{ZERO, relative_rotation};
        self.estimates[e]
            .map(|(q, _)| relative_rotation(&q, &ZERO, &self.q_bi, &ZERO).to_rotvec() * ARCSEC_PER_RAD)
    }

    /// Rate error |ω̂ − ω| of estimator `e`, deg/h.
    pub fn rate_err_deg_h(&self, e: usize) -> Option<f64> {
        self.estimates[e].map(|(_, w)| (w - self.w_bi).norm() * DEG_PER_RAD * 3600.0)
    }
}

/// A reference step in the truth-record layout (TRACE_WIDTH reals): the host twin of
/// truth_step.wgsl `truth_record`, which [`TraceStep::from_pipeline_record`] decodes.
pub fn truth_record(s: &TruthState, control_nm: &Vector3<f64>, meas: &Measurements) -> Vec<f64> {
    let mut r = vec![0.0; TRACE_WIDTH as usize];
    put(&mut r, TR_Q_BI, &s.q_bi.0);
    put(&mut r, TR_W_BI, s.w_bi.as_slice());
    if let Some(g) = meas.gyro {
        r[TR_GYRO_VALID as usize] = 1.0;
        put(&mut r, TR_GYRO, g.as_slice());
    }
    for (h, head) in meas.heads.iter().enumerate() {
        if let Some(q) = head {
            r[head_at(h)] = 1.0;
            put(&mut r, head_at(h) as u32 + 1, &q.0);
        }
    }
    put(&mut r, TR_GYRO_BIAS, s.gyro_bias.as_slice());
    put(&mut r, TR_CONTROL, control_nm.as_slice());
    r
}

/// A reference step in the pipeline trace layout (PIPELINE_TRACE_WIDTH reals): the bank's
/// states (ESTIMATES_TRACE_WIDTH: q and ω of KF, EKF, SMO, MEKF, the MEKF's initialised
/// flag), then [`truth_record`]; the host twin of pipeline.wgsl's trace writes.
pub fn pipeline_record(b: &Bank, s: &TruthState, control_nm: &Vector3<f64>, meas: &Measurements) -> Vec<f64> {
    let mut r = vec![0.0; ESTIMATES_TRACE_WIDTH as usize];
    put(&mut r, EST_KF_X, b.kf.x.as_slice());
    put(&mut r, EST_EKF_X, b.ekf.x.as_slice());
    put(&mut r, EST_SMO_Q, &b.smo.q.0);
    put(&mut r, EST_SMO_W, b.smo.w.as_slice());
    put(&mut r, EST_MEKF_Q, &b.mekf.q.0);
    put(&mut r, EST_MEKF_W, b.mekf.w.as_slice());
    r[EST_MEKF_ON as usize] = f64::from(u8::from(b.mekf.initialised));
    for (k, v) in bank_att_var(b).iter().take(3).enumerate() {
        // The MEKF's P is written whether or not it has an estimate, as the shader writes it.
        let v = v.unwrap_or_else(|| Vector3::new(b.mekf.p[(0, 0)], b.mekf.p[(1, 1)], b.mekf.p[(2, 2)]));
        put(&mut r, EST_ATT_VAR + 3 * k as u32, v.as_slice());
    }
    let (est, var) = mekf_cal_reals(b);
    put(&mut r, EST_MEKF_CAL, &est);
    put(&mut r, EST_MEKF_CAL_VAR, &var);
    r.extend(truth_record(s, control_nm, meas));
    r
}

/// Column names of a trace CSV (`timeseries.csv`, `attmc replay`) for `n_heads` heads and the
/// estimators of `set`.
pub fn header(n_heads: usize, set: EstimatorSet) -> Vec<String> {
    let xyz = ["x", "y", "z"];
    let mut h: Vec<String> = ["run", "step", "t_s"].map(String::from).to_vec();
    h.extend((0..4).map(|i| format!("q_bi_{i}")));
    h.extend(xyz.map(|a| format!("w_bi_{a}_rad_s")));
    h.extend((0..4).map(|i| format!("q_bl_{i}")));
    h.extend(xyz.map(|a| format!("w_bl_{a}_rad_s")));
    h.push("att_err_lvlh_deg".into());
    h.extend(xyz.map(|a| format!("gyro_bias_{a}_rad_s")));
    h.extend(xyz.map(|a| format!("control_{a}_n_m")));
    h.extend(xyz.map(|a| format!("gyro_{a}_rad_s")));
    for k in 0..n_heads {
        h.extend((0..4).map(|i| format!("str{}_q_si_{i}", k + 1)));
    }
    for e in set.names() {
        h.push(format!("{e}_att_err_arcsec"));
        h.extend(xyz.map(|a| format!("{e}_att_err_{a}_arcsec")));
        if e != "smo" {
            h.extend(xyz.map(|a| format!("{e}_att_sigma_{a}_arcsec")));
        }
        h.push(format!("{e}_rate_err_deg_h"));
        h.extend((0..4).map(|i| format!("{e}_q_bi_{i}")));
        h.extend(xyz.map(|a| format!("{e}_w_bi_{a}_rad_s")));
        if e == "mekf" {
            // stats.csv's calibration columns: per group, the error and the 1σ per axis.
            h.extend(CAL_METRICS.iter().flatten().map(|m| format!("mekf_{m}")));
        }
    }
    h
}

/// One step's row: quaternions in canonical sign, empty fields where a sensor produced nothing
/// or an estimator has no estimate yet; values of an f32 trace with f32's shortest digits.
pub fn row(run: u32, s: &TraceStep, n_heads: usize, precision: Precision, set: EstimatorSet) -> Vec<String> {
    let f = |v: f64| match precision {
        Precision::F32 => format!("{:e}", v as f32),
        Precision::F64 => format!("{v:e}"),
    };
    let blank = |r: &mut Vec<String>, n: usize| r.extend(std::iter::repeat_n(String::new(), n));
    let mut r = vec![run.to_string(), s.step.to_string(), format!("{}", s.t_s)];
    r.extend(s.q_bi.canonical().0.iter().map(|v| f(*v)));
    r.extend(s.w_bi.iter().map(|v| f(*v)));
    r.extend(s.q_bl.canonical().0.iter().map(|v| f(*v)));
    r.extend(s.w_bl.iter().map(|v| f(*v)));
    r.push(f(s.q_bl.angle_to(&Quat::IDENTITY) * DEG_PER_RAD));
    r.extend(s.gyro_bias.iter().map(|v| f(*v)));
    r.extend(s.control_nm.iter().map(|v| f(*v)));
    match s.gyro {
        Some(g) => r.extend(g.iter().map(|v| f(*v))),
        None => blank(&mut r, 3),
    }
    for k in 0..n_heads {
        match s.heads[k] {
            Some(q) => r.extend(q.canonical().0.iter().map(|v| f(*v))),
            None => blank(&mut r, 4),
        }
    }
    for e in set.indices() {
        let has_sigma = e != attmc_reference::bank::SMO;
        match s.estimates[e] {
            Some((q, w)) => {
                r.push(f(s.att_err_arcsec(e).unwrap()));
                r.extend(s.att_err_axes_arcsec(e).unwrap().iter().map(|v| f(*v)));
                if has_sigma {
                    // σ per axis; empty where the variance is negative (an indefinite P).
                    let var = s.att_var[e].unwrap_or_else(|| Vector3::repeat(f64::NAN));
                    r.extend(
                        var.iter()
                            .map(|v| if *v >= 0.0 { f(v.sqrt() * ARCSEC_PER_RAD) } else { String::new() }),
                    );
                }
                r.push(f(s.rate_err_deg_h(e).unwrap()));
                r.extend(q.canonical().0.iter().map(|v| f(*v)));
                r.extend(w.iter().map(|v| f(*v)));
                if e == attmc_reference::bank::MEKF {
                    match &s.mekf_cal {
                        Some(c) => {
                            // Empty where undefined: a head the scenario lacks, a negative variance.
                            let g = |v: f64| if v.is_nan() { String::new() } else { f(v) };
                            for k in 0..CAL_GROUPS {
                                let u = MekfCal::unit(k);
                                r.extend(c.err[k].iter().map(|v| g(v * u)));
                                r.extend(
                                    c.var[k]
                                        .iter()
                                        .map(|v| if *v >= 0.0 { f(v.sqrt() * u) } else { String::new() }),
                                );
                            }
                        }
                        None => blank(&mut r, 6 * CAL_GROUPS),
                    }
                }
            }
            None => blank(
                &mut r,
                if has_sigma { 15 } else { 12 }
                    + if e == attmc_reference::bank::MEKF { 6 * CAL_GROUPS } else { 0 },
            ),
        }
    }
    r
}

/// Write `t`'s rows (no header) to `w`.
pub fn write_rows<W: std::io::Write>(
    w: &mut csv::Writer<W>,
    t: &RunTrace,
    n_heads: usize,
    set: EstimatorSet,
    every: u32,
) -> csv::Result<()> {
    for s in t.steps.iter().filter(|s| s.step % every.max(1) == 0) {
        w.write_record(row(t.run, s, n_heads, t.precision, set))?;
    }
    Ok(())
}

/// Largest |recorded − replayed| attitude error per estimator (arcsec) over the steps of run
/// `run` in a trace CSV (`timeseries.csv`), against `replayed[k − 1]` = the errors at step k;
/// `Ok(None)` when the file holds no row of that run. Steps where either side has no estimate
/// are skipped; an estimate on one side only is reported as infinite; an estimator the file
/// has no column of gets NaN.
pub fn att_err_gap(
    path: &std::path::Path,
    run: u32,
    replayed: &[[Option<f64>; 4]],
) -> anyhow::Result<Option<[f64; 4]>> {
    let named = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", path.display());
    let mut rd = csv::Reader::from_path(path).map_err(|e| named(&e))?;
    let h = rd.headers().map_err(|e| named(&e))?.clone();
    let col =
        |name: &str| h.iter().position(|c| c == name).ok_or_else(|| named(&format!("no column {name}")));
    let (run_col, step_col) = (col("run")?, col("step")?);
    let att: Vec<Option<usize>> = NAMES.iter().map(|e| col(&format!("{e}_att_err_arcsec")).ok()).collect();
    let mut gap = att.iter().map(|c| if c.is_some() { 0.0 } else { f64::NAN }).collect::<Vec<_>>();
    let mut seen = false;
    for r in rd.records() {
        let r = r.map_err(|e| named(&e))?;
        let num = |c: usize| r[c].parse::<f64>().map_err(|e| named(&format!("column {}: {e}", &h[c])));
        if r[run_col].parse::<u32>().ok() != Some(run) {
            continue;
        }
        seen = true;
        let k = num(step_col)? as usize;
        let Some(rep) = k.checked_sub(1).and_then(|i| replayed.get(i)) else {
            return Err(named(&format!("run {run} has step {k}, the replay has {}", replayed.len())));
        };
        for e in 0..4 {
            let Some(c) = att[e] else { continue };
            let rec = if r[c].is_empty() { None } else { Some(num(c)?) };
            let d = match (rec, rep[e]) {
                (Some(x), Some(y)) => (x - y).abs(),
                (None, None) => 0.0,
                _ => f64::INFINITY,
            };
            gap[e] = gap[e].max(d);
        }
    }
    Ok(seen.then(|| [gap[0], gap[1], gap[2], gap[3]]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_reference::run::simulate_traced;

    /// A reference step encoded in the GPU's record layout (`pipeline_record`) decodes to the
    /// same step; the GPU parity tests compare the WGSL writers' records with the same encoder.
    /// The record carries the calibration states' high parts (as the shader writes them), so
    /// the step is compared with their low parts zeroed.
    #[test]
    fn a_record_in_the_pipeline_layout_decodes_to_the_reference_step() {
        let s = crate::scenario::Scenario::load("thesis-case1").unwrap();
        let (p, _) = s.instance(3, 0).unwrap();
        let set = crate::campaign::settings(&s);
        let mut checked = 0;
        simulate_traced(&p, 3, 0, &set, |v| {
            if v.truth.step > 200 {
                return;
            }
            let rec = pipeline_record(v.bank, v.truth, v.control_nm, v.meas);
            let mut hi = *v.bank;
            hi.mekf.bias_lo = Vector3::zeros();
            hi.mekf.scale_lo = Vector3::zeros();
            hi.mekf.mis_lo = [Vector3::zeros(); attmc_reference::mekf::CALIBRATED_HEADS];
            let view = attmc_reference::run::StepView { bank: &hi, ..*v };
            assert_eq!(
                TraceStep::from_pipeline_record(&p, v.truth.step, &rec),
                TraceStep::from_view(&p, &view)
            );
            checked += 1;
        });
        assert_eq!(checked, 200);
    }

    /// With one star-tracker head the second head's calibration columns stay empty (stats.csv
    /// has none either), the first head's are filled once the MEKF has an estimate.
    #[test]
    fn a_head_the_scenario_lacks_has_no_calibration_values() {
        let mut s = crate::scenario::Scenario::load("thesis-case1").unwrap();
        s.star_tracker.heads.truncate(1);
        let (p, _) = s.instance(3, 0).unwrap();
        let h = header(1, EstimatorSet::ALL);
        let col = |name: &str| h.iter().position(|c| c == name).unwrap();
        let mut last = Vec::new();
        simulate_traced(&p, 3, 0, &crate::campaign::settings(&s), |v| {
            if v.truth.step == 50 {
                last = row(0, &TraceStep::from_view(&p, v), 1, Precision::F64, EstimatorSet::ALL);
            }
        });
        assert_eq!(last.len(), h.len());
        for name in ["mekf_mis2_err_x_arcsec", "mekf_mis2_sigma_z_arcsec"] {
            assert_eq!(last[col(name)], "", "{name}");
        }
        for name in ["mekf_mis1_err_x_arcsec", "mekf_mis1_sigma_z_arcsec", "mekf_bias_sigma_x_deg_h"] {
            assert!(last[col(name)].parse::<f64>().unwrap().is_finite(), "{name}");
        }
    }

    #[test]
    fn rows_have_the_header_s_width_and_blanks_where_nothing_was_produced() {
        // Sensors slower than the 10-Hz steps, so that some steps have no sample.
        let mut s = crate::scenario::Scenario::load("thesis-case1").unwrap();
        s.gyro.rate_hz = 5.0;
        s.star_tracker.rate_hz = 1.0;
        let (p, _) = s.instance(3, 0).unwrap();
        let n_heads = s.star_tracker.heads.len();
        let mut rows = Vec::new();
        simulate_traced(&p, 3, 0, &crate::campaign::settings(&s), |v| {
            if v.truth.step <= 20 {
                rows.push(row(0, &TraceStep::from_view(&p, v), n_heads, Precision::F64, EstimatorSet::ALL));
            }
        });
        let h = header(n_heads, EstimatorSet::ALL);
        assert!(rows.iter().all(|r| r.len() == h.len()));
        let col = |name: &str| h.iter().position(|c| c == name).unwrap();
        // The MEKF has no estimate before its first star-tracker sample (step 10); the KF
        // always has one.
        assert_eq!(rows[0][col("mekf_att_err_arcsec")], "");
        assert_ne!(rows[10][col("mekf_att_err_arcsec")], "");
        assert_ne!(rows[0][col("kf_att_err_arcsec")], "");
        assert_eq!(rows[0][col("str1_q_si_0")], "");
        let gyro = col("gyro_x_rad_s");
        assert!(rows.iter().any(|r| r[gyro].is_empty()) && rows.iter().any(|r| !r[gyro].is_empty()));
        // f32 traces are written with f32's digits.
        let st = TraceStep::from_pipeline_record(
            &p,
            1,
            &vec![0.1; (ESTIMATES_TRACE_WIDTH + TRACE_WIDTH) as usize],
        );
        assert_eq!(row(0, &st, n_heads, Precision::F32, EstimatorSet::ALL)[col("control_x_n_m")], "1e-1");
    }
}
