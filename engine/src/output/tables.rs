//! `stats.csv` (per logged time × estimator × metric) and `runs.csv` (per run: its draws and
//! per-estimator summary, written exactly so it reads back bit for bit). Both hold only the
//! estimators the campaign ran, and the controller's pointing error.

use crate::campaign::{EnsembleStats, RunRecord};
use attmc_reference::bank::{CONTROL, EstimatorSet, MEKF, SLOTS};
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::run;
use std::io::Write;
use std::path::Path;

/// Header of `stats.csv`.
pub const STATS_HEADER: [&str; 15] = [
    "t_s",
    "estimator",
    "metric",
    "count",
    "excluded",
    "mean",
    "std",
    "rms",
    "min",
    "max",
    "p1",
    "p5",
    "p50",
    "p95",
    "p99",
];

/// Header of a one-run campaign's `stats.csv`: its value (count 0: none, the estimator had no
/// value or diverged) instead of statistics that would all equal it.
pub const ONE_RUN_STATS_HEADER: [&str; 6] = ["t_s", "estimator", "metric", "count", "excluded", "value"];

/// The `stats.csv` header of a campaign of `runs` runs (per point, for a sweep).
pub fn stats_header(runs: u64) -> &'static [&'static str] {
    if runs == 1 { &ONE_RUN_STATS_HEADER } else { &STATS_HEADER }
}

/// Whether metric column k belongs to a slot of `set`.
pub fn column_written(k: usize, set: EstimatorSet) -> bool {
    set.has_slot(run::metric_estimator(k))
}

/// The `stats.csv` rows of one set of statistics, with the columns of [`stats_header`] for
/// `st.runs`: the metric columns of `set`'s slots but those that are not defined, which hold no
/// value at any logged time though the estimator did not diverge in every run (the SMO's NEES
/// and σ, a third head's); an estimator that diverged in every run keeps its rows, count 0.
pub fn stats_rows(st: &EnsembleStats, set: EstimatorSet) -> Vec<Vec<String>> {
    let f = |v: f64| format!("{v:e}");
    let one_run = st.runs == 1;
    let written: Vec<usize> = (0..run::N_METRICS)
        .filter(|&k| {
            let all_diverged = st.runs > 0 && st.excluded[run::metric_estimator(k)] == st.runs;
            column_written(k, set) && (all_diverged || st.stats.iter().any(|r| r[k].moments.count > 0))
        })
        .collect();
    let mut rows = Vec::new();
    for (t, row) in st.times_s.iter().zip(&st.stats) {
        for &k in &written {
            let ms = &row[k];
            let (est, metric) = run::metric_name(k);
            let m = &ms.moments;
            let mut r = vec![
                format!("{t}"),
                est.to_string(),
                metric.to_string(),
                m.count.to_string(),
                st.excluded[run::metric_estimator(k)].to_string(),
            ];
            if m.count == 0 {
                r.resize(
                    if one_run { ONE_RUN_STATS_HEADER.len() } else { STATS_HEADER.len() },
                    String::new(),
                );
            } else if one_run {
                r.push(f(m.mean));
            } else {
                r.extend([f(m.mean), f(m.std()), f(m.rms()), f(m.min), f(m.max)]);
                r.extend([0.01, 0.05, 0.5, 0.95, 0.99].map(|p| f(ms.quantile(p))));
            }
            rows.push(r);
        }
    }
    rows
}

/// Write `stats.csv`: one row per logged time × estimator × metric.
pub fn write_stats<W: Write>(w: W, st: &EnsembleStats, set: EstimatorSet) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    w.write_record(stats_header(st.runs))?;
    for r in stats_rows(st, set) {
        w.write_record(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Per-estimator columns of `runs.csv` (after the estimator's name and `_`).
const RUN_SUMMARY_COLUMNS: [&str; 5] =
    ["att_rms_arcsec", "att_max_arcsec", "convergence_s", "diverged", "chatter_arcsec"];
/// The controller's columns (after `control_`): the steady-window RMS and maximum of the true
/// pointing error, the time after which it stayed below the convergence threshold, and whether
/// the run was lost (the estimator in the loop diverged, or the pointing is not finite).
const CONTROL_COLUMNS: [&str; 4] =
    ["pointing_rms_arcsec", "pointing_max_arcsec", "pointing_convergence_s", "diverged"];

/// Header of `runs.csv` for a scenario whose dispersed parameters are `draw_paths` and which
/// runs the estimators of `set`.
pub fn runs_header(draw_paths: &[String], set: EstimatorSet) -> Vec<String> {
    let mut h: Vec<String> = vec!["run".into()];
    h.extend(draw_paths.iter().cloned());
    for e in set.names() {
        for c in RUN_SUMMARY_COLUMNS {
            h.push(format!("{e}_{c}"));
        }
        for hd in 0..CALIBRATED_HEADS {
            for a in ["x", "y", "z"] {
                h.push(format!("{e}_thesis_mis{}_{a}_err_arcsec", hd + 1));
            }
        }
    }
    h.extend(CONTROL_COLUMNS.iter().map(|c| format!("control_{c}")));
    if set.has(MEKF) {
        for hd in 0..CALIBRATED_HEADS {
            for a in ["x", "y", "z"] {
                h.push(format!("mekf_mis{}_{a}_err_arcsec", hd + 1));
            }
        }
    }
    h
}

impl RunRecord {
    /// The record as the numbers of its `runs.csv` row (`diverged` as 0 or 1), in header order;
    /// draws of paths the record lacks are NaN.
    pub fn to_row(&self, draw_paths: &[String], set: EstimatorSet) -> Vec<f64> {
        let mut row = vec![f64::from(self.run)];
        for p in draw_paths {
            row.push(self.draws.iter().find(|(k, _)| k == p).map_or(f64::NAN, |(_, v)| *v));
        }
        for s in set.indices().map(|e| &self.summary[e]) {
            row.extend([
                s.att_rms_arcsec,
                s.att_max_arcsec,
                s.convergence_s,
                f64::from(u8::from(s.diverged)),
                s.chatter_arcsec,
            ]);
            row.extend(s.thesis_mis_err_arcsec.iter().flatten());
        }
        let c = &self.summary[CONTROL];
        row.extend([c.att_rms_arcsec, c.att_max_arcsec, c.convergence_s, f64::from(u8::from(c.diverged))]);
        if set.has(MEKF) {
            row.extend(self.mekf_mis_err_arcsec.iter().flatten());
        }
        row
    }

    /// The record back from a `runs.csv` row (the inverse of [`RunRecord::to_row`]; exact,
    /// since rows are written in the shortest form that reads back to the same f64).
    pub fn from_row(row: &[f64], draw_paths: &[String], set: EstimatorSet) -> Option<RunRecord> {
        let mut it = row.iter().copied();
        let run = it.next()?;
        if run.fract() != 0.0 || !(0.0..=f64::from(u32::MAX)).contains(&run) {
            return None;
        }
        let draws =
            draw_paths.iter().map(|p| it.next().map(|v| (p.clone(), v))).collect::<Option<Vec<_>>>()?;
        let mut next = || it.next();
        let mut summary = [run::EstimatorSummary::NONE; SLOTS];
        for e in set.indices() {
            let (rms, max, conv, div, chat) = (next()?, next()?, next()?, next()?, next()?);
            let mut th = [[0.0; 3]; CALIBRATED_HEADS];
            for v in th.iter_mut().flatten() {
                *v = next()?;
            }
            summary[e] = run::EstimatorSummary {
                att_rms_arcsec: rms,
                att_max_arcsec: max,
                convergence_s: conv,
                diverged: div != 0.0,
                chatter_arcsec: chat,
                thesis_mis_err_arcsec: th,
            };
        }
        let (rms, max, conv, div) = (next()?, next()?, next()?, next()?);
        summary[CONTROL] = run::EstimatorSummary {
            att_rms_arcsec: rms,
            att_max_arcsec: max,
            convergence_s: conv,
            diverged: div != 0.0,
            ..run::EstimatorSummary::NONE
        };
        let mut mis = [[f64::NAN; 3]; CALIBRATED_HEADS];
        if set.has(MEKF) {
            for v in mis.iter_mut().flatten() {
                *v = next()?;
            }
        }
        if next().is_some() {
            return None;
        }
        Some(RunRecord { run: run as u32, draws, summary, mekf_mis_err_arcsec: mis })
    }
}

/// A number as `runs.csv` writes it: integral values as integers (`diverged` reads 0 or 1),
/// others in the shortest exponent form; either reads back to the same f64.
fn exact(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e16 { format!("{v}") } else { format!("{v:e}") }
}

/// One `runs.csv` row as text.
pub fn runs_row(r: &RunRecord, draw_paths: &[String], set: EstimatorSet) -> Vec<String> {
    r.to_row(draw_paths, set).into_iter().map(exact).collect()
}

/// Write `runs.csv`: one row per run, its drawn values and per-estimator summary.
pub fn write_runs<W: Write>(
    w: W,
    records: &[RunRecord],
    draw_paths: &[String],
    set: EstimatorSet,
) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    w.write_record(runs_header(draw_paths, set))?;
    for r in records {
        w.write_record(runs_row(r, draw_paths, set))?;
    }
    w.flush()?;
    Ok(())
}

/// Read `runs.csv` back (exactly); the header must be the one this scenario writes.
pub fn read_runs(path: &Path, draw_paths: &[String], set: EstimatorSet) -> Result<Vec<RunRecord>, String> {
    let mut out = Vec::new();
    for_each_run(path, draw_paths, set, |r| {
        out.push(r);
        Ok(())
    })?;
    Ok(out)
}

/// Hand every row of `runs.csv` to `each`, one record at a time (memory that does not grow
/// with the runs); the header must be the one this scenario writes. Returns the rows read.
pub fn for_each_run(
    path: &Path,
    draw_paths: &[String],
    set: EstimatorSet,
    mut each: impl FnMut(RunRecord) -> Result<(), String>,
) -> Result<u64, String> {
    let mut rd = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let header: Vec<String> =
        rd.headers().map_err(|e| format!("{}: {e}", path.display()))?.iter().map(String::from).collect();
    if header != runs_header(draw_paths, set) {
        return Err(format!("{}: the columns are not those of this campaign's scenario", path.display()));
    }
    let mut rec = csv::StringRecord::new();
    let mut rows = 0u64;
    while rd.read_record(&mut rec).map_err(|e| format!("{}: {e}", path.display()))? {
        let row: Option<Vec<f64>> = rec.iter().map(|f| f.parse::<f64>().ok()).collect();
        let r = row
            .and_then(|row| RunRecord::from_row(&row, draw_paths, set))
            .ok_or_else(|| format!("{}: row {} is malformed", path.display(), rows + 2))?;
        each(r)?;
        rows += 1;
    }
    Ok(rows)
}

/// Write `runs.csv` from the runs files of a campaign's parts in run order: the first whole
/// (hard-linked into place when it is the only one: a campaign of 10^7 runs is not copied),
/// the others without their header line.
pub fn join_runs_files(dest_tmp: &Path, files: &[std::path::PathBuf]) -> std::io::Result<()> {
    use std::io::BufRead;
    if let [only] = files
        && std::fs::hard_link(only, dest_tmp).is_ok()
    {
        return Ok(());
    }
    let mut w = std::io::BufWriter::new(std::fs::File::create(dest_tmp)?);
    for (i, f) in files.iter().enumerate() {
        let mut r = std::io::BufReader::new(std::fs::File::open(f)?);
        if i > 0 {
            let mut header = String::new();
            r.read_line(&mut header)?;
        }
        std::io::copy(&mut r, &mut w)?;
    }
    let f = w.into_inner().map_err(|e| e.into_error())?;
    f.sync_all()
}

#[cfg(test)]
mod tests {
    /// Every value `runs.csv` can hold reads back to the same bits.
    #[test]
    fn runs_csv_numbers_read_back_exactly() {
        for v in [
            0.0,
            -0.0,
            1.0,
            3.0,
            1e15,
            1e16,
            1e300,
            1e-12,
            0.1,
            -2.5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            let t = super::exact(v);
            let back: f64 = t.parse().unwrap();
            assert!(back.to_bits() == v.to_bits() || (v.is_nan() && back.is_nan()), "{v} wrote {t}");
        }
        assert_eq!(super::exact(1.0), "1");
        assert_eq!(super::exact(0.0), "0");
    }
}
