//! The headline figures of a campaign per estimator (`manifest.json`, the report, the sweep's
//! ranking): steady-state RMS attitude error, convergence, chattering, misalignment.

use super::RunRecord;
use attmc_reference::bank::{EstimatorSet, SLOT_NAMES};
use attmc_reference::metrics::QuantileSketch;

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

/// Values kept exactly per figure before a headline's order statistics go to a sketch: up to
/// this many runs the median and p95 are exact; beyond, within
/// [`attmc_reference::metrics::SKETCH_QUANTILE_REL`], in memory that does not grow.
pub const EXACT_ORDER_STATISTICS: usize = 1 << 16;

/// A sample for an order statistic: exact values while they are few, then a quantile sketch
/// (its finite values) and a count of +∞.
#[derive(Clone, Debug, Default)]
struct Order {
    exact: Vec<f64>,
    sketch: Option<(QuantileSketch, f64, f64)>,
    infinite: u64,
}

impl Order {
    fn push(&mut self, v: f64) {
        if self.sketch.is_none() {
            self.exact.push(v);
            if self.exact.len() > EXACT_ORDER_STATISTICS {
                self.sketch = Some((QuantileSketch::default(), f64::INFINITY, f64::NEG_INFINITY));
                for v in std::mem::take(&mut self.exact) {
                    self.push(v);
                }
            }
            return;
        }
        let Some((s, lo, hi)) = &mut self.sketch else { unreachable!("sketched") };
        if v == f64::INFINITY {
            self.infinite += 1;
        } else {
            s.push(v);
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }

    /// The value of 0-based rank round((n − 1) p) in ascending order (NaN for no values).
    fn percentile(&mut self, p: f64) -> f64 {
        match &self.sketch {
            None => percentile(&mut self.exact, p),
            Some((s, lo, hi)) => {
                let finite = s.total();
                let rank = ((finite + self.infinite - 1) as f64 * p).round() as u64;
                if rank >= finite {
                    return f64::INFINITY;
                }
                s.at_rank(rank + 1).clamp(*lo, *hi)
            }
        }
    }
}

/// Per estimator, what its headline figures are made of (the runs that did not diverge).
#[derive(Clone, Debug, Default)]
struct Figures {
    runs: usize,
    ok: usize,
    rms: Order,
    rms_sum: f64,
    conv: Order,
    not_converged: usize,
    chatter: (f64, usize),
    thesis: (f64, usize),
    mekf: (f64, usize),
}

/// The headline figures of a campaign, accumulated run by run in memory that does not grow
/// with the number of runs (a campaign of 2^32 − 1 runs reads its runs.csv once).
pub struct HeadlineAcc {
    figures: Vec<(usize, Figures)>,
}

impl HeadlineAcc {
    /// Nothing yet, for a campaign that ran `set`.
    pub fn new(set: EstimatorSet) -> Self {
        Self { figures: set.slots().map(|e| (e, Figures::default())).collect() }
    }

    /// Add one run.
    pub fn add(&mut self, r: &RunRecord) {
        for (e, f) in &mut self.figures {
            let e = *e;
            f.runs += 1;
            let s = &r.summary[e];
            if s.diverged {
                continue;
            }
            f.ok += 1;
            f.rms.push(s.att_rms_arcsec);
            f.rms_sum += s.att_rms_arcsec;
            if s.convergence_s.is_nan() {
                f.not_converged += 1;
                f.conv.push(f64::INFINITY);
            } else {
                f.conv.push(s.convergence_s);
            }
            if s.chatter_arcsec.is_finite() {
                f.chatter.0 += s.chatter_arcsec;
                f.chatter.1 += 1;
            }
            for v in s.thesis_mis_err_arcsec.iter().flatten() {
                f.thesis.0 += v * v;
                f.thesis.1 += 1;
            }
            if e == attmc_reference::bank::MEKF {
                for v in r.mekf_mis_err_arcsec.iter().flatten() {
                    f.mekf.0 += v * v;
                    f.mekf.1 += 1;
                }
            }
        }
    }

    /// The figures.
    pub fn finish(self) -> Vec<Headline> {
        let rms = |(s, n): (f64, usize)| if n == 0 { f64::NAN } else { (s / n as f64).sqrt() };
        let mean = |(s, n): (f64, usize)| if n == 0 { f64::NAN } else { s / n as f64 };
        self.figures
            .into_iter()
            .map(|(e, mut f)| Headline {
                estimator: SLOT_NAMES[e],
                runs: f.runs,
                diverged: f.runs - f.ok,
                att_rms_mean_arcsec: mean((f.rms_sum, f.ok)),
                att_rms_p95_arcsec: f.rms.percentile(0.95),
                convergence_median_s: if f.not_converged * 2 > f.ok {
                    f64::NAN
                } else {
                    f.conv.percentile(0.5)
                },
                not_converged: f.not_converged,
                chatter_mean_arcsec: mean(f.chatter),
                thesis_mis_rms_arcsec: rms(f.thesis),
                mekf_mis_rms_arcsec: if e == attmc_reference::bank::MEKF { rms(f.mekf) } else { f64::NAN },
            })
            .collect()
    }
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
    let mut acc = HeadlineAcc::new(set);
    records.iter().for_each(|r| acc.add(r));
    acc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Past [`EXACT_ORDER_STATISTICS`] values, the order statistics come from the sketch, within
    /// its bound of the exact ones; +∞ (never converged) ranks last.
    #[test]
    fn order_statistics_past_the_exact_limit_stay_within_the_sketch_bound() {
        let n = EXACT_ORDER_STATISTICS * 3 + 17;
        let xs: Vec<f64> = (0..n).map(|i| 1.0 + ((i as f64) * 0.618_033_988_7).fract() * 1e4).collect();
        let mut o = Order::default();
        xs.iter().for_each(|&x| o.push(x));
        (0..1000).for_each(|_| o.push(f64::INFINITY));
        assert!(o.sketch.is_some() && o.exact.is_empty());
        let mut all = xs.clone();
        all.extend(std::iter::repeat_n(f64::INFINITY, 1000));
        for p in [0.0, 0.5, 0.95, 0.99] {
            let (got, want) = (o.percentile(p), percentile(&mut all.clone(), p));
            assert!(
                (got / want - 1.0).abs() <= attmc_reference::metrics::SKETCH_QUANTILE_REL + 1e-15,
                "p{p}: {got} vs {want}"
            );
        }
        assert_eq!(o.percentile(1.0), f64::INFINITY);
    }
}
