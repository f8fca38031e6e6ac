//! Output files: written to a temporary name in the target directory, then renamed, so that a
//! failed or killed run never leaves a half-written file under a final name.

use crate::cpu::TruthSample;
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
