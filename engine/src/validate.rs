//! `attmc validate`: the same campaign on the GPU and on the reference, compared statistic by
//! statistic (SPEC §9 tier 3). What users put in their own CI.

use crate::backend::{CpuEngine, Engine};
use crate::campaign::{Campaign, CampaignError, CampaignResult, EnsembleStats};
use attmc_reference::run::{self, N_METRICS};
use attmc_shaders::Precision;

/// f64 GPU vs f64 reference, mean and std of every attitude-error metric at every logged time:
/// the estimators run the same operations in the same order (the GPU's f64 truth is
/// bit-identical; the `run` stage computes the metrics with the same formulas), so only
/// rounding differences in the filters remain; measured ≤ 5.2e-11 (thesis cases 1–3, 128 runs
/// × 300 s, metrics on the device), so 1e-9 leaves more than an order of magnitude of margin
/// for longer runs.
pub const ATT_REL_F64: f64 = 1e-9;
/// f64, the other metrics (rate error, NEES, bias, scale, misalignment): the NEES quadratic
/// forms are solved by Gaussian elimination on the GPU and by nalgebra's LU on the reference,
/// which differ by the conditioning of P (up to ~1e8 for the 27-state MEKF) times 1e-16
/// (measured ≤ 7e-11 on thesis cases 1–3, 128 runs × 300 s).
pub const OTHER_REL_F64: f64 = 1e-6;
/// f32 GPU vs f64 reference, attitude-error moments of KF, EKF and SMO: f32 resolves a
/// quaternion to ~6e-8 rad (0.012″) against ensemble errors of 35″ to 3800″; measured ≤ 0.4 %
/// (16 runs × 300 s, case 1) and, with the truth and metrics in f32 on the device too, ≤ 0.23 %
/// (cases 1–3, 128 runs × 300 s), so 5 % catches a wrong model without flagging rounding.
pub const ATT_REL_F32: f64 = 5e-2;
/// f32, every MEKF metric and the other filters' rate and NEES metrics: the 27-state MEKF's
/// Joseph update subtracts terms of ~1e-10 rad² that nearly cancel, so f32 keeps ~4 of its 7
/// digits in P and the gain; its 2–4″ errors then move by up to 11 % (mean) and 34 % (std) at
/// some logged time (measured, 16 runs × 300 s, case 1; with 128 runs × 300 s, cases 1–3 and
/// the metrics on the device: ≤ 13 % mean, 16 % std; the rate errors of the f32 truth ≤ 6.4 %).
/// 50 % is a sanity bound: the f32 path is a screening tier for the MEKF; use f64 for MEKF
/// statistics.
pub const OTHER_REL_F32: f64 = 0.5;

/// Agreement of one metric column over all logged times.
#[derive(Clone, Debug, PartialEq)]
pub struct Agreement {
    /// Estimator.
    pub estimator: &'static str,
    /// Metric.
    pub metric: &'static str,
    /// Largest relative difference of the mean over logged times.
    pub mean_rel: f64,
    /// Largest relative difference of the standard deviation.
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
            let att = metric == run::PER_ESTIMATOR[0] || pointing;
            let judged_as = match (pointing, feedback) {
                (true, Some(f)) => attmc_reference::bank::NAMES[f],
                (true, None) => "truth",
                (false, _) => estimator,
            };
            let tolerance = match (precision, att) {
                (Precision::F64, true) => ATT_REL_F64,
                (Precision::F64, false) => OTHER_REL_F64,
                (Precision::F32, true) if judged_as != "mekf" => ATT_REL_F32,
                (Precision::F32, _) => OTHER_REL_F32,
            };
            let mut a =
                Agreement { estimator, metric, mean_rel: 0.0, std_rel: 0.0, counts_equal: true, tolerance };
            for (g, r) in gpu.stats.iter().zip(&reference.stats) {
                let (x, y) = (&g[k].moments, &r[k].moments);
                a.counts_equal &= x.count == y.count;
                if x.count == 0 || y.count == 0 {
                    continue;
                }
                a.mean_rel = a.mean_rel.max(rel(x.mean, y.mean));
                a.std_rel = a.std_rel.max(rel(x.std(), y.std()));
            }
            a.counts_equal &= gpu.stats.len() == reference.stats.len();
            a
        })
        .collect()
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
