//! Output files: written to a temporary name in the target directory, then renamed, so that a
//! failed or killed run never leaves a half-written file under a final name.

use crate::campaign::{EnsembleStats, RunRecord};
use crate::cpu::TruthSample;
use attmc_reference::bank::NAMES;
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::run;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file being written: committed by [`AtomicFile::commit`], removed if dropped uncommitted.
pub struct AtomicFile {
    tmp: PathBuf,
    dest: PathBuf,
    file: Option<std::io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    /// Start writing `dest` (through `dest.tmp.<pid>` in the same directory).
    pub fn create(dest: &Path) -> std::io::Result<Self> {
        let name = dest.file_name().and_then(|n| n.to_str()).unwrap_or("out");
        let tmp = dest.with_file_name(format!(".{name}.tmp.{}", std::process::id()));
        let file = std::fs::File::create(&tmp)?;
        Ok(Self { tmp, dest: dest.to_path_buf(), file: Some(std::io::BufWriter::new(file)) })
    }

    /// The writer.
    pub fn writer(&mut self) -> &mut std::io::BufWriter<std::fs::File> {
        self.file.as_mut().expect("not yet committed")
    }

    /// Flush, sync and rename into place.
    pub fn commit(mut self) -> std::io::Result<()> {
        let mut w = self.file.take().expect("commit once");
        w.flush()?;
        w.get_ref().sync_all()?;
        drop(w);
        std::fs::rename(&self.tmp, &self.dest)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.is_some() {
            self.file = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Column names of `timeseries.csv` for `n_heads` heads.
pub fn timeseries_header(n_heads: usize) -> Vec<String> {
    let mut h: Vec<String> = ["run", "t_s"].map(String::from).to_vec();
    h.extend((0..4).map(|i| format!("q_bi_{i}")));
    h.extend(["x", "y", "z"].map(|a| format!("w_bi_{a}_rad_s")));
    h.extend((0..4).map(|i| format!("q_bl_{i}")));
    h.extend(["x", "y", "z"].map(|a| format!("w_bl_{a}_rad_s")));
    h.push("att_err_lvlh_deg".into());
    h.extend(["x", "y", "z"].map(|a| format!("gyro_bias_{a}_rad_s")));
    h.extend(["x", "y", "z"].map(|a| format!("gyro_{a}_rad_s")));
    for k in 0..n_heads {
        h.extend((0..4).map(|i| format!("str{}_q_si_{i}", k + 1)));
    }
    h
}

/// One `timeseries.csv` row; sensor columns are empty where no sample was produced.
pub fn timeseries_row(run: u32, s: &TruthSample, n_heads: usize) -> Vec<String> {
    let f = |v: f64| format!("{v:e}");
    let mut r = vec![run.to_string(), format!("{}", s.t_s)];
    let q = s.state.q_bi.canonical();
    r.extend(q.0.iter().map(|v| f(*v)));
    r.extend(s.state.w_bi.iter().map(|v| f(*v)));
    let qbl = s.q_bl.canonical();
    r.extend(qbl.0.iter().map(|v| f(*v)));
    r.extend(s.w_bl.iter().map(|v| f(*v)));
    r.push(f(s.q_bl.angle_to(&attmc_reference::Quat::IDENTITY).to_degrees()));
    r.extend(s.state.gyro_bias.iter().map(|v| f(*v)));
    match s.meas.gyro {
        Some(g) => r.extend(g.iter().map(|v| f(*v))),
        None => r.extend(std::iter::repeat_n(String::new(), 3)),
    }
    for k in 0..n_heads {
        match s.meas.heads[k] {
            Some(q) => r.extend(q.canonical().0.iter().map(|v| f(*v))),
            None => r.extend(std::iter::repeat_n(String::new(), 4)),
        }
    }
    r
}

/// Header of `stats.csv`.
pub const STATS_HEADER: [&str; 13] = [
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
    "p50",
    "p95",
    "p99",
];

/// Write `stats.csv`: one row per logged time × estimator × metric.
pub fn write_stats<W: Write>(w: W, st: &EnsembleStats) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    w.write_record(STATS_HEADER)?;
    let f = |v: f64| format!("{v:e}");
    for (t, row) in st.times_s.iter().zip(&st.stats) {
        for (k, ms) in row.iter().enumerate() {
            let (est, metric) = run::metric_name(k);
            let m = &ms.moments;
            let (min, max) = if m.count == 0 { (f64::NAN, f64::NAN) } else { (m.min, m.max) };
            w.write_record([
                format!("{t}"),
                est.to_string(),
                metric.to_string(),
                m.count.to_string(),
                st.excluded[run::metric_estimator(k)].to_string(),
                f(if m.count == 0 { f64::NAN } else { m.mean }),
                f(m.std()),
                f(m.rms()),
                f(min),
                f(max),
                f(ms.quantile(0.5)),
                f(ms.quantile(0.95)),
                f(ms.quantile(0.99)),
            ])?;
        }
    }
    w.flush()?;
    Ok(())
}

/// Write `runs.csv`: one row per run, its drawn values and per-estimator summary.
pub fn write_runs<W: Write>(w: W, records: &[RunRecord], draw_paths: &[String]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    let mut h: Vec<String> = vec!["run".into()];
    h.extend(draw_paths.iter().cloned());
    for e in NAMES {
        for c in ["att_rms_arcsec", "att_max_arcsec", "convergence_s", "diverged"] {
            h.push(format!("{e}_{c}"));
        }
        for hd in 0..CALIBRATED_HEADS {
            for a in ["x", "y", "z"] {
                h.push(format!("{e}_thesis_mis{}_{a}_err_arcsec", hd + 1));
            }
        }
    }
    for hd in 0..CALIBRATED_HEADS {
        for a in ["x", "y", "z"] {
            h.push(format!("mekf_mis{}_{a}_err_arcsec", hd + 1));
        }
    }
    w.write_record(&h)?;
    let f = |v: f64| format!("{v:e}");
    for r in records {
        let mut row = vec![r.run.to_string()];
        for p in draw_paths {
            let v = r.draws.iter().find(|(k, _)| k == p).map_or(f64::NAN, |(_, v)| *v);
            row.push(f(v));
        }
        for s in &r.summary {
            row.extend([
                f(s.att_rms_arcsec),
                f(s.att_max_arcsec),
                f(s.convergence_s),
                u8::from(s.diverged).to_string(),
            ]);
            row.extend(s.thesis_mis_err_arcsec.iter().flatten().map(|v| f(*v)));
        }
        row.extend(r.mekf_mis_err_arcsec.iter().flatten().map(|v| f(*v)));
        w.write_record(&row)?;
    }
    w.flush()?;
    Ok(())
}
