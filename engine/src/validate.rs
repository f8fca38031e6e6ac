//! `attmc validate`: the same campaign on the GPU and on the reference, compared statistic by
//! statistic (SPEC §9 tier 3). What users put in their own CI.

use crate::backend::{CpuEngine, Engine};
use crate::campaign::{Campaign, CampaignError, CampaignResult, EnsembleStats};
use attmc_reference::run::{self, N_METRICS};
use attmc_shaders::Precision;

/// f64 GPU vs f64 reference, mean and std of every attitude-error metric at every logged time:
/// the estimators run the same operations in the same order (the GPU's f64 truth is
/// bit-identical on lavapipe; the `run` stage computes the metrics with the same formulas), so
/// only the rounding of the small inverses written out differently remains; measured
/// ≤ 6.6e-12 (thesis cases 1–3, 128 runs × 300 s and 16 runs × 3600 s, lavapipe). Another GPU
/// fuses multiply-adds and sums in its own order: that changes each operation by at most an
/// ulp (1.1e-16), the size of the differences already measured here, and the filters are
/// contractive, so its deviations are of the same order; 1e-9 leaves a factor 150 for that
/// and still catches a wrong model, which moves these statistics by 1e-6 and more.
pub const ATT_REL_F64: f64 = 1e-9;
/// f64, the other metrics (rate error, NEES, bias, scale, misalignment): the NEES quadratic
/// forms are solved by elimination without pivoting on the GPU and by nalgebra's LU on the
/// reference, whose results differ by up to the conditioning of P (~1e8 for the 27-state MEKF)
/// times an ulp, 1e-8, on any GPU; measured ≤ 5.0e-11 (as above). 1e-6 is that bound with a
/// factor 100.
pub const OTHER_REL_F64: f64 = 1e-6;
// f32 GPU vs f64 reference. Each tolerance is about 3× the largest deviation measured with
// `attmc validate --precision f32` on lavapipe (thesis cases 1–3; 64 runs × 300 s, 128 × 300 s,
// 16 × 3600 s and the default 16 × 60 s; seed 1): rounding only, since the attitudes (the
// truth's and the MEKF's) are compensated pairs, small rotations are taken from differences
// (attmc_reference::quaternion), without which the MEKF moved by 4–15 % and every rate error
// by 2–5 %, and the star tracker's products are formed so that no rounding stays put from
// step to step (attmc_reference::star_tracker::measure).

/// f32, attitude error of KF, EKF and SMO and the controller's pointing error: measured
/// ≤ 5.9e-3 (the pointing error's mean in case 1 over an hour).
pub const ATT_REL_F32: f64 = 1.8e-2;
/// f32, NEES of KF and EKF: measured ≤ 6.3e-3 (the EKF's, case 1 over an hour).
pub const NEES_REL_F32: f64 = 1.8e-2;
/// f32, rate error of every estimator: measured ≤ 2.3e-3 (the MEKF's std, case 2 over an hour;
/// a margin of 2.2).
pub const RATE_REL_F32: f64 = 5e-3;
/// f32, the MEKF's attitude, bias, scale-factor and misalignment errors and its attitude NEES:
/// measured ≤ 2.8e-3 (the scale-factor error's std, case 2 over an hour).
pub const MEKF_REL_F32: f64 = 8.5e-3;
/// f32, every signed per-axis error (attitude of every estimator; the MEKF's bias, scale
/// factor and misalignment), its mean over the RMS: measured ≤ 1.2e-2 (the EKF's x attitude
/// error, case 2 over an hour: the mean of a nearly zero-mean error; the MEKF's ≤ 6.8e-3, its
/// y scale-factor error, case 2, 128 × 300 s).
pub const SIGNED_REL_F32: f64 = 3.6e-2;
/// f32, every filter's own σ per axis (mean; spread over the RMS): measured ≤ 5.0e-5 (the KF's
/// and EKF's in case 3 over an hour; the MEKF's, from its compensated covariance, ≤ 2.4e-6).
pub const SIGMA_REL_F32: f64 = 1.5e-4;
/// f32, the MEKF's 27-state NEES, mean and spread over the runs: measured ≤ 3.9e-3 (the spread
/// over 16 runs after an hour, case 1). That spread is the most sensitive statistic here: every
/// run of a thesis case has the same truth trajectory, so an f32 rounding that stays put from
/// step to step is common to the runs and lies in P's weakest directions (the heads'
/// differential misalignment). With the star tracker's products rounded plainly (a bias of
/// ~1 mas per head in nadir hold; with 212″ misalignments a rounding that stays put for the
/// whole run) it differs by 2.7e-2 (case 1) and 5.2e-2 (case 3); with P a plain f32 matrix its
/// mean is 1.9 off (docs/validation.md).
pub const MEKF_NEES_REL_F32: f64 = 1.2e-2;

/// Agreement of one metric column over all logged times.
#[derive(Clone, Debug, PartialEq)]
pub struct Agreement {
    /// Estimator.
    pub estimator: &'static str,
    /// Metric.
    pub metric: &'static str,
    /// Largest relative difference of the mean over logged times (of a signed per-axis
    /// error: the difference over the larger RMS).
    pub mean_rel: f64,
    /// Largest relative difference of the standard deviation (of a filter's σ: the difference
    /// over the larger RMS).
    pub std_rel: f64,
    /// Whether the value counts per logged time are equal.
    pub counts_equal: bool,
    /// The tolerance applied.
    pub tolerance: f64,
}

impl Agreement {
    /// Within tolerance, with equal counts.
    pub fn ok(&self) -> bool {
        self.counts_equal && self.mean_rel <= self.tolerance && self.std_rel <= self.tolerance
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    (a - b).abs() / b.abs().max(a.abs()).max(f64::MIN_POSITIVE)
}

/// |a − b| on the scale `scale` (0 when equal).
fn rel_to(a: f64, b: f64, scale: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    (a - b).abs() / scale.max(f64::MIN_POSITIVE)
}

/// Compare `gpu` against `reference` column by column, with the tolerances of `precision`; the
/// controller's pointing error gets the attitude tolerance of what it is fed (`feedback`, the
/// estimator in the loop, or `None` for the truth): the truth then follows that estimator.
pub fn compare(
    gpu: &EnsembleStats,
    reference: &EnsembleStats,
    precision: Precision,
    feedback: Option<usize>,
) -> Vec<Agreement> {
    (0..N_METRICS)
        .filter(|&k| reference.stats.iter().any(|r| r[k].moments.count > 0))
        .map(|k| {
            let (estimator, metric) = run::metric_name(k);
            // The controller's pointing error is an attitude error of the truth itself, which
            // follows the estimator in the loop.
            let pointing = metric == run::POINTING;
            let att = metric == run::PER_ESTIMATOR[0] || metric.starts_with("att_err_") || pointing;
            // A signed per-axis error's mean is compared on the scale of its RMS: it may sit
            // near zero, where a relative difference of the mean says nothing.
            let signed = run::metric_is_signed(k);
            // A filter's σ is nearly the same in every run (the KF's exactly: its covariance
            // does not depend on the data), so its spread over runs is a difference of nearly
            // equal values; that is compared on the scale of the σ itself, its RMS.
            let sigma = metric.contains("_sigma_");
            let judged_as = match (pointing, feedback) {
                (true, Some(f)) => attmc_reference::bank::NAMES[f],
                (true, None) => "truth",
                (false, _) => estimator,
            };
            let tolerance = match precision {
                Precision::F64 if att => ATT_REL_F64,
                Precision::F64 => OTHER_REL_F64,
                Precision::F32 if signed => SIGNED_REL_F32,
                Precision::F32 if sigma => SIGMA_REL_F32,
                Precision::F32 => f32_tolerance(judged_as, metric, att),
            };
            let mut a =
                Agreement { estimator, metric, mean_rel: 0.0, std_rel: 0.0, counts_equal: true, tolerance };
            for (g, r) in gpu.stats.iter().zip(&reference.stats) {
                let (x, y) = (&g[k].moments, &r[k].moments);
                a.counts_equal &= x.count == y.count;
                if x.count == 0 || y.count == 0 {
                    continue;
                }
                a.mean_rel = a.mean_rel.max(if signed {
                    rel_to(x.mean, y.mean, x.rms().max(y.rms()))
                } else {
                    rel(x.mean, y.mean)
                });
                a.std_rel = a.std_rel.max(if sigma {
                    rel_to(x.std(), y.std(), x.rms().max(y.rms()))
                } else {
                    rel(x.std(), y.std())
                });
            }
            a.counts_equal &= gpu.stats.len() == reference.stats.len();
            a
        })
        .collect()
}

/// The f32 tolerance of a metric: by what it measures, for the estimator it is judged as.
fn f32_tolerance(judged_as: &str, metric: &str, att: bool) -> f64 {
    match (judged_as, metric) {
        (_, m) if m == run::PER_ESTIMATOR[1] => RATE_REL_F32,
        ("mekf", m) if m == run::PER_ESTIMATOR[2] => MEKF_NEES_REL_F32,
        ("mekf", _) => MEKF_REL_F32,
        _ if att => ATT_REL_F32,
        _ => NEES_REL_F32,
    }
}

/// A campaign run on a GPU engine and on the reference with the same seed, and every
/// statistic compared.
pub struct Validation {
    /// The GPU's result.
    pub gpu: CampaignResult,
    /// The reference's result.
    pub reference: CampaignResult,
    /// Every statistic's agreement.
    pub rows: Vec<Agreement>,
}

impl Validation {
    /// Every row within tolerance and the same runs diverged on both.
    pub fn ok(&self) -> bool {
        self.gpu.stats.excluded == self.reference.stats.excluded && self.rows.iter().all(Agreement::ok)
    }
}

/// Run `campaign` on `gpu` and on the CPU reference and compare (tolerances by `gpu`'s
/// precision).
pub fn validate(campaign: &Campaign, gpu: &dyn Engine) -> Result<Validation, CampaignError> {
    let g = campaign.run_on(gpu, |_| {})?;
    let r = campaign.run_on(&CpuEngine, |_| {})?;
    let feedback = crate::campaign::settings(&campaign.scenario).feedback;
    let rows = compare(&g.stats, &r.stats, gpu.precision(), feedback);
    Ok(Validation { gpu: g, reference: r, rows })
}
