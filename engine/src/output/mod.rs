//! Output files: written to a temporary name in the target directory, then renamed, so that a
//! failed or killed run never leaves a half-written file under a final name.
//!
//! What a campaign leaves in its directory: `stats.csv` and `runs.csv` ([`tables`]), the
//! per-step `timeseries.csv` ([`trace`]), `manifest.json` ([`manifest`]), the plots
//! ([`plots`]), `report.html` ([`html`]), and the whole directory in order ([`campaign_dir`]).

pub mod campaign_dir;
pub mod campaign_plots;
pub mod claim;
pub mod html;
pub mod manifest;
pub mod parquet;
pub mod plots;
pub mod tables;
pub mod trace;

pub use campaign_dir::{CampaignDir, write_campaign_dir};
pub use manifest::{GIT_REVISION, Manifest};
pub use tables::{STATS_HEADER, for_each_run, read_runs, runs_header, runs_row, write_runs, write_stats};

use serde::Serialize;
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

/// Write `path` through an [`AtomicFile`]: `body` writes the contents, and the file appears
/// under its name only when all of it succeeded. Errors name the path.
pub fn write_file(
    path: &Path,
    body: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let named = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", path.display());
    let mut f = AtomicFile::create(path).map_err(|e| named(&e))?;
    body(f.writer()).map_err(|e| named(&e))?;
    f.commit().map_err(|e| named(&e))
}

/// Write `value` pretty-printed as JSON, atomically.
pub fn write_json_pretty<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    write_file(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value)?;
        Ok(writeln!(w)?)
    })
}
