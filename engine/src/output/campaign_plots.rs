//! A campaign's figures, drawn from its ensemble statistics (SPEC §5): per estimator the
//! attitude error's percentile envelope, the signed error per body axis inside the filter's own
//! ±3σ, the NEES against its χ² band, the rate error, and the MEKF's misalignment estimate per
//! head and axis inside its ±3σ. An ensemble is drawn as its median, p5–p95 band and min–max
//! band; a one-run campaign as its run.

use super::plots::{Panel, Series, write_plot};
use crate::campaign::EnsembleStats;
use attmc_reference::bank::{EKF, EstimatorSet, KF, MEKF, NAMES, SMO};
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::run::{self, CAL_MIS0, axis_column, cal_column, metric_index};
use std::path::Path;

/// Degrees of freedom of each NEES metric: the 7-state filters' [δθ; δω] (6), the MEKF's whole
/// error state (`mekf::N`, 27) and its attitude alone (3).
fn nees_dof(est: usize, attitude_only: bool) -> f64 {
    match (est, attitude_only) {
        (MEKF, false) => attmc_reference::mekf::N as f64,
        (MEKF, true) => 3.0,
        _ => 6.0,
    }
}

/// Quantile p of χ²(k) by the Wilson–Hilferty approximation, k (1 − 2/(9k) + z_p √(2/(9k)))³,
/// at p = 0.025 and 0.975: within 3 % of the exact value for k ≥ 6 (the lower tail the worse)
/// and 0.2 % for k ≥ 27 (the band's k is the runs times the degrees of freedom).
pub fn chi2_quantile(p: f64, k: f64) -> f64 {
    // z_p: the standard normal quantile, for the two tails used.
    let z = if p < 0.5 { -1.959_963_984_540_054 } else { 1.959_963_984_540_054 };
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// (t, lo, hi) of a shaded band.
type Band = (f64, f64, f64);

/// The ensemble of column k over time: (median, p5–p95 band, min–max band), or the run itself
/// for one run (bands empty).
fn envelope(st: &EnsembleStats, k: usize) -> (Vec<(f64, f64)>, Vec<Band>, Vec<Band>) {
    let mut mid = Vec::new();
    let mut inner = Vec::new();
    let mut outer = Vec::new();
    for (t, row) in st.times_s.iter().zip(&st.stats) {
        let m = &row[k];
        if m.moments.count == 0 {
            continue;
        }
        if st.runs <= 1 {
            mid.push((*t, m.moments.mean));
            continue;
        }
        mid.push((*t, m.quantile(0.5)));
        inner.push((*t, m.quantile(0.05), m.quantile(0.95)));
        outer.push((*t, m.moments.min, m.moments.max));
    }
    (mid, inner, outer)
}

/// The series of column k: the min–max band, then the median with the p5–p95 band (one run:
/// its line alone).
fn ensemble_series(st: &EnsembleStats, k: usize) -> Vec<Series> {
    let (mid, inner, outer) = envelope(st, k);
    if st.runs <= 1 {
        return vec![Series { label: "the run".into(), points: mid, band: vec![], thin: false }];
    }
    vec![
        Series { label: "median, p5–p95".into(), points: mid, band: inner, thin: false },
        Series { label: "min–max".into(), points: vec![], band: outer, thin: true },
    ]
}

/// ±3 × the ensemble-mean σ of column `sigma` as two thin series.
fn three_sigma(st: &EnsembleStats, sigma: usize) -> Vec<Series> {
    let pts: Vec<(f64, f64)> = st
        .times_s
        .iter()
        .zip(&st.stats)
        .filter(|(_, r)| r[sigma].moments.count > 0)
        .map(|(t, r)| (*t, 3.0 * r[sigma].moments.mean))
        .collect();
    let neg = pts.iter().map(|&(t, s)| (t, -s)).collect();
    vec![
        Series { label: "±3σ (filter, ensemble mean)".into(), points: pts, band: vec![], thin: true },
        Series { label: String::new(), points: neg, band: vec![], thin: true },
    ]
}

/// The median (or the run's) value over the last fifth of the logged times, for a panel's note
/// ("where the data sits", as a number beside the axis labels).
fn steady_note(st: &EnsembleStats, k: usize, unit: &str) -> String {
    let n = st.times_s.len();
    let tail: Vec<f64> = st.stats[n - n.div_ceil(5).min(n)..]
        .iter()
        .filter(|r| r[k].moments.count > 0)
        .map(|r| if st.runs <= 1 { r[k].moments.mean } else { r[k].quantile(0.5) })
        .collect();
    if tail.is_empty() {
        return String::new();
    }
    let mut v = tail.clone();
    v.sort_by(f64::total_cmp);
    format!("last fifth: median {} {unit}", significant(v[v.len() / 2], 4))
}

/// `v` to `n` significant digits, plainly written (3824, 31.13, 1.180, 0.002513).
pub fn significant(v: f64, n: i32) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let d = (n - 1 - v.abs().log10().floor() as i32).clamp(0, 17) as usize;
    format!("{v:.d$}")
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The campaign's figures into `dir/plots/`; returns (file, the stats.csv rows it is drawn
/// from) per figure, SVG before PNG.
pub fn campaign_plots(
    dir: &Path,
    st: &EnsembleStats,
    set: EstimatorSet,
) -> anyhow::Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    let mut add =
        |files: Vec<String>, rows: &str| out.extend(files.into_iter().map(|f| (f, rows.to_string())));
    if st.times_s.is_empty() {
        return Ok(out);
    }
    let t = "t (s)".to_string();
    let what = if st.runs <= 1 { "one run" } else { "ensemble" };
    let panel = |title: String, y: &str, log_y: bool, series: Vec<Series>, note: String| Panel {
        title,
        x_label: t.clone(),
        y_label: y.into(),
        log_x: false,
        log_y,
        series,
        note,
    };
    // Attitude error magnitude per estimator, and the controller's true pointing error.
    let mut att: Vec<Panel> = set
        .indices()
        .map(|e| {
            let k = metric_index(e, 0);
            panel(
                format!("{} attitude error ({what})", NAMES[e].to_uppercase()),
                "arcsec",
                true,
                ensemble_series(st, k),
                steady_note(st, k, "″"),
            )
        })
        .collect();
    att.push(panel(
        "CONTROL true pointing error".into(),
        "arcsec",
        true,
        ensemble_series(st, run::POINTING_COLUMN),
        steady_note(st, run::POINTING_COLUMN, "″"),
    ));
    add(write_plot(dir, "attitude_error", &att, 2)?, "metric att_err_arcsec, pointing_err_arcsec");
    // Signed error per body axis inside the filter's ±3σ (the SMO has no σ).
    let mut axes = Vec::new();
    for e in set.indices() {
        for (a, axis) in AXES.iter().enumerate() {
            let mut s = ensemble_series(st, axis_column(e, false, a));
            if e != SMO {
                s.extend(three_sigma(st, axis_column(e, true, a)));
            }
            axes.push(panel(
                format!("{} error about body {axis}", NAMES[e].to_uppercase()),
                "arcsec",
                false,
                s,
                String::new(),
            ));
        }
    }
    add(
        write_plot(dir, "attitude_error_axes", &axes, 3)?,
        "metric att_err_{x,y,z}_arcsec, att_sigma_{x,y,z}_arcsec",
    );
    // NEES (ensemble mean) against the two-sided 95 % χ² band of an N-run mean.
    let n = st.runs.max(1) as f64;
    let mut nees = Vec::new();
    for (e, k, att_only) in [
        (KF, metric_index(KF, 2), false),
        (EKF, metric_index(EKF, 2), false),
        (MEKF, metric_index(MEKF, 2), false),
        (MEKF, 4 * run::PER_ESTIMATOR.len() + 4, true),
    ] {
        if !set.has(e) {
            continue;
        }
        let dof = nees_dof(e, att_only);
        let (lo, hi) = (chi2_quantile(0.025, n * dof) / n, chi2_quantile(0.975, n * dof) / n);
        let mean: Vec<(f64, f64)> = st
            .times_s
            .iter()
            .zip(&st.stats)
            .filter(|(_, r)| r[k].moments.count > 0)
            .map(|(t, r)| (*t, r[k].moments.mean))
            .collect();
        let band: Vec<(f64, f64, f64)> = mean.iter().map(|&(t, _)| (t, lo, hi)).collect();
        // Log when the values span more than a decade (a consistent filter's sit in the band).
        let (a, b) = mean.iter().filter(|m| m.1 > 0.0).fold((lo, hi), |(a, b), m| (a.min(m.1), b.max(m.1)));
        nees.push(panel(
            format!(
                "{} {} (dof {dof})",
                NAMES[e].to_uppercase(),
                if att_only { "attitude NEES" } else { "NEES" }
            ),
            "NEES",
            b > 10.0 * a,
            vec![
                Series {
                    label: format!("mean of {} run(s)", st.runs),
                    points: mean,
                    band: vec![],
                    thin: false,
                },
                Series { label: "95 % χ² band".into(), points: vec![], band, thin: true },
            ],
            format!("band [{lo:.3}, {hi:.3}]"),
        ));
    }
    if !nees.is_empty() {
        add(write_plot(dir, "nees", &nees, 2)?, "metric nees, nees_att");
    }
    let rate: Vec<Panel> = set
        .indices()
        .map(|e| {
            let k = metric_index(e, 1);
            panel(
                format!("{} rate error ({what})", NAMES[e].to_uppercase()),
                "deg/h",
                true,
                ensemble_series(st, k),
                steady_note(st, k, "deg/h"),
            )
        })
        .collect();
    add(write_plot(dir, "rate_error", &rate, rate.len().min(2))?, "metric rate_err_deg_h");
    if set.has(MEKF) {
        let mut mis = Vec::new();
        for h in 0..CALIBRATED_HEADS {
            for (a, axis) in AXES.iter().enumerate() {
                let k = cal_column(CAL_MIS0 + h, false, a);
                if st.stats.iter().all(|r| r[k].moments.count == 0) {
                    continue;
                }
                let mut s = ensemble_series(st, k);
                s.extend(three_sigma(st, cal_column(CAL_MIS0 + h, true, a)));
                mis.push(panel(
                    format!("MEKF head {} misalignment error, sensor {axis}", h + 1),
                    "arcsec",
                    false,
                    s,
                    String::new(),
                ));
            }
        }
        if !mis.is_empty() {
            add(
                write_plot(dir, "misalignment", &mis, 3)?,
                "metric mis{1,2}_err_{x,y,z}_arcsec, mis{1,2}_sigma_{x,y,z}_arcsec",
            );
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::chi2_quantile;

    #[test]
    fn notes_give_four_significant_digits() {
        use super::significant;
        assert_eq!(significant(3824.0, 4), "3824");
        assert_eq!(significant(31.125, 4), "31.12");
        assert_eq!(significant(1.1797, 4), "1.180");
        assert_eq!(significant(0.0025131, 4), "0.002513");
        assert_eq!(significant(123456.0, 4), "123456");
    }

    #[test]
    fn chi2_band_is_within_its_stated_bound_of_the_tables() {
        // Exact χ² quantiles (k, p2.5, p97.5).
        for (k, lo, hi, tol) in
            [(6.0, 1.2373, 14.4494, 0.03), (27.0, 14.5734, 43.1945, 0.002), (100.0, 74.2219, 129.5612, 0.002)]
        {
            assert!((chi2_quantile(0.025, k) / lo - 1.0).abs() < tol, "k {k} lo {}", chi2_quantile(0.025, k));
            assert!((chi2_quantile(0.975, k) / hi - 1.0).abs() < tol, "k {k} hi {}", chi2_quantile(0.975, k));
        }
    }
}
