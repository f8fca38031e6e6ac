//! The headline figures of a campaign per estimator (`manifest.json`, the report, the sweep's
//! ranking): steady-state RMS attitude error, convergence, chattering, misalignment.

use super::RunRecord;
use attmc_reference::bank::{EstimatorSet, SLOT_NAMES};

/// Headline figures per estimator run, and of the controller (`control`: the "attitude error"
/// figures are its true pointing error), over a campaign's runs (non-diverged ones);
/// `manifest.json` stores them as they are (serde_json writes NaN as null).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Headline {
    /// Estimator name.
    pub estimator: &'static str,
    /// Runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// Mean over runs of the steady-state RMS attitude error, arcsec.
    pub att_rms_mean_arcsec: f64,
    /// 95th percentile over runs of the steady-state RMS attitude error, arcsec.
    pub att_rms_p95_arcsec: f64,
    /// Median convergence time, s (NaN if fewer than half converged).
    pub convergence_median_s: f64,
    /// Runs that never converged below the threshold.
    #[serde(skip)]
    pub not_converged: usize,
    /// Mean over runs of the chattering measure (SPEC §5 extension, `EstimatorSummary`), arcsec.
    pub chatter_mean_arcsec: f64,
    /// RMS per axis over runs and heads of the thesis-method misalignment error, arcsec.
    pub thesis_mis_rms_arcsec: f64,
    /// RMS per axis over runs and heads of the MEKF misalignment error, arcsec (MEKF only).
    pub mekf_mis_rms_arcsec: f64,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * p).round() as usize;
    v[i]
}

/// Headline figures of a campaign that ran the estimators of `set`.
pub fn headline(records: &[RunRecord], set: EstimatorSet) -> Vec<Headline> {
    set.slots()
        .map(|e| {
            let ok: Vec<&RunRecord> = records.iter().filter(|r| !r.summary[e].diverged).collect();
            let mut rms: Vec<f64> = ok.iter().map(|r| r.summary[e].att_rms_arcsec).collect();
            let mut conv: Vec<f64> = ok.iter().map(|r| r.summary[e].convergence_s).collect();
            let not_converged = conv.iter().filter(|c| c.is_nan()).count();
            let conv_median = if not_converged * 2 > conv.len() {
                f64::NAN
            } else {
                conv.iter_mut().for_each(|c| {
                    if c.is_nan() {
                        *c = f64::INFINITY
                    }
                });
                percentile(&mut conv, 0.5)
            };
            let sq = |vals: &mut dyn Iterator<Item = f64>| {
                let (s, n) = vals.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
                if n == 0 { f64::NAN } else { (s / n as f64).sqrt() }
            };
            let thesis =
                sq(&mut ok.iter().flat_map(|r| r.summary[e].thesis_mis_err_arcsec.iter().flatten().copied()));
            let mekf = if e == attmc_reference::bank::MEKF {
                sq(&mut ok.iter().flat_map(|r| r.mekf_mis_err_arcsec.iter().flatten().copied()))
            } else {
                f64::NAN
            };
            let mean = if rms.is_empty() { f64::NAN } else { rms.iter().sum::<f64>() / rms.len() as f64 };
            let chat: Vec<f64> =
                ok.iter().map(|r| r.summary[e].chatter_arcsec).filter(|c| c.is_finite()).collect();
            let chatter =
                if chat.is_empty() { f64::NAN } else { chat.iter().sum::<f64>() / chat.len() as f64 };
            Headline {
                estimator: SLOT_NAMES[e],
                runs: records.len(),
                diverged: records.len() - ok.len(),
                att_rms_mean_arcsec: mean,
                att_rms_p95_arcsec: percentile(&mut rms, 0.95),
                convergence_median_s: conv_median,
                not_converged,
                chatter_mean_arcsec: chatter,
                thesis_mis_rms_arcsec: thesis,
                mekf_mis_rms_arcsec: mekf,
            }
        })
        .collect()
}
