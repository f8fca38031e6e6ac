//! A campaign directory's checkpoint and result files: what identifies a campaign (so parts
//! of one can be checked and merged), its shards, and its statistics stored exactly
//! (`state.json` while it runs, `campaign.json` when finished).

use super::{Backend, CampaignError, EnsembleStats};
use crate::output::AtomicFile;
use crate::scenario::Scenario;
use attmc_reference::metrics::{HIST_BINS, LogHistogram, MetricStats, Moments};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Version of the `state.json` / `campaign.json` format (2: per-slot exclusion counts with the
/// controller's, 18 metric columns, runs.csv with the chosen estimators' and `control_*`
/// columns).
pub const STATE_FORMAT: u32 = 2;
/// Checkpoint directory inside an output directory, present while a campaign is unfinished.
pub const PARTIAL_DIR: &str = ".attmc-partial";
/// The exact statistics of a finished campaign (or shard).
pub const CAMPAIGN_FILE: &str = "campaign.json";

/// What must match for two campaign parts to be parts of one campaign.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Identity {
    /// Format version ([`STATE_FORMAT`]).
    pub format: u32,
    /// The scenario, as normalised TOML (duration overrides applied).
    pub scenario_toml: String,
    /// Campaign seed.
    pub seed: u64,
    /// Runs of the whole campaign (all shards).
    pub runs: u32,
    /// `gpu` or `cpu`.
    pub backend: String,
    /// `f32` or `f64` (always `f64` on the CPU).
    pub precision: String,
    /// Runs per checkpointed block (the order statistics are merged in depends on it).
    pub block_runs: u32,
}

impl Identity {
    /// The scenario it names.
    pub fn scenario(&self) -> Result<Scenario, crate::scenario::ScenarioError> {
        Scenario::from_toml_str(&self.scenario_toml, "campaign.json scenario")
    }

    /// The backend it names.
    pub fn backend(&self) -> Backend {
        if Backend::from_name(&self.backend) == Some(Backend::Gpu) { Backend::Gpu } else { Backend::Cpu }
    }

    /// The precision it names.
    pub fn precision(&self) -> attmc_shaders::Precision {
        if self.precision == "f64" { attmc_shaders::Precision::F64 } else { attmc_shaders::Precision::F32 }
    }

    /// Run indices of shard `i` of `n`: [i N / n, (i + 1) N / n).
    pub fn shard_range(&self, shard: Shard) -> std::ops::Range<u32> {
        shard.range(self.runs)
    }
}

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard.
    pub index: u32,
    /// Of how many.
    pub count: u32,
}

impl Shard {
    /// The whole campaign.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n` (0 ≤ i < n).
    /// This shard's runs of a campaign of `runs`.
    pub fn range(self, runs: u32) -> std::ops::Range<u32> {
        let n = u64::from(runs);
        let lo = n * u64::from(self.index) / u64::from(self.count);
        let hi = n * u64::from(self.index + 1) / u64::from(self.count);
        lo as u32..hi as u32
    }

    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard `{text}`: expected i/n with 0 <= i < n, e.g. 0/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (u32, u32) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// One metric cell as stored: moments as f64 bit patterns, then the histogram from its first
/// non-empty bin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Cell(u64, u64, u64, u64, u64, u64, usize, Vec<u32>);

/// [`EnsembleStats`] stored exactly (f64 as bit patterns, so NaN and ±∞ survive).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredStats {
    times_s: Vec<u64>,
    excluded: [u64; attmc_reference::bank::SLOTS],
    runs: u64,
    /// Per logged time, per metric.
    cells: Vec<Vec<Cell>>,
}

impl From<&EnsembleStats> for StoredStats {
    fn from(s: &EnsembleStats) -> Self {
        let cell = |m: &MetricStats| {
            let c = &m.hist.counts;
            let first = c.iter().position(|&x| x != 0).unwrap_or(c.len());
            let last = c.iter().rposition(|&x| x != 0).map_or(first, |l| l + 1);
            let mo = &m.moments;
            Cell(
                mo.count,
                mo.mean.to_bits(),
                mo.m2.to_bits(),
                mo.min.to_bits(),
                mo.max.to_bits(),
                mo.sum_sq.to_bits(),
                first,
                c[first..last].to_vec(),
            )
        };
        StoredStats {
            times_s: s.times_s.iter().map(|t| t.to_bits()).collect(),
            excluded: s.excluded,
            runs: s.runs,
            cells: s.stats.iter().map(|row| row.iter().map(cell).collect()).collect(),
        }
    }
}

impl StoredStats {
    /// The statistics back, or why the stored form is malformed.
    pub fn to_stats(&self) -> Result<EnsembleStats, String> {
        let mut out = EnsembleStats::new(self.times_s.iter().map(|b| f64::from_bits(*b)).collect());
        if self.cells.len() != out.stats.len() {
            return Err("statistics: wrong number of logged times".into());
        }
        for (row, cells) in out.stats.iter_mut().zip(&self.cells) {
            if cells.len() != row.len() {
                return Err("statistics: wrong number of metrics".into());
            }
            for (m, Cell(count, mean, m2, min, max, sum_sq, first, bins)) in row.iter_mut().zip(cells) {
                let f = f64::from_bits;
                m.moments = Moments {
                    count: *count,
                    mean: f(*mean),
                    m2: f(*m2),
                    min: f(*min),
                    max: f(*max),
                    sum_sq: f(*sum_sq),
                };
                if first + bins.len() > HIST_BINS {
                    return Err("statistics: histogram out of range".into());
                }
                let mut h = LogHistogram::default();
                h.counts[*first..first + bins.len()].copy_from_slice(bins);
                m.hist = h;
            }
        }
        out.excluded = self.excluded;
        out.runs = self.runs;
        Ok(out)
    }
}

/// A campaign directory's progress (the checkpoint) or, once `complete`, its result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Which campaign.
    pub identity: Identity,
    /// Which part of it.
    pub shard: Shard,
    /// Blocks finished (their runs are in the runs file, their statistics below).
    pub blocks_done: u32,
    /// Bytes of the runs file that hold those blocks (a resumed run cuts the rest off).
    pub runs_bytes: u64,
    /// All blocks done and the outputs written.
    pub complete: bool,
    /// Where it ran (adapter name or reference threads).
    pub device: String,
    /// When the campaign was first started (RFC 3339).
    pub started: String,
    /// Seconds spent running blocks, summed over every (resumed) invocation.
    pub compute_s: f64,
    /// The `--set PATH=VALUE` overrides the scenario was made with, in order (the identity's
    /// scenario already holds them; kept for the manifest).
    #[serde(default)]
    pub overrides: Vec<String>,
    /// The runs whose traces go to timeseries.csv (`--trace-runs`; `None` in a checkpoint
    /// written before they were recorded).
    #[serde(default)]
    pub trace_runs: Option<Vec<u32>>,
    /// The statistics of the finished blocks.
    pub stats: StoredStats,
}

/// Problems with a campaign directory.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// Bad input (a directory that is not what it should be): exit code 2.
    #[error("{0}")]
    Input(String),
    /// The campaign itself failed.
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    /// Reading or writing failed.
    #[error("{0}")]
    Io(String),
    /// A stop was requested: the finished blocks are checkpointed, the rest can be resumed.
    #[error("interrupted with {blocks_done} of {blocks} blocks checkpointed")]
    Interrupted {
        /// Blocks in the checkpoint.
        blocks_done: u32,
        /// Blocks of the shard.
        blocks: u32,
    },
}

pub(super) fn io(path: &Path) -> impl Fn(std::io::Error) -> JobError + '_ {
    move |e| JobError::Io(format!("{}: {e}", path.display()))
}

/// Write `value` as JSON to `path` atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), JobError> {
    let mut f = AtomicFile::create(path).map_err(io(path))?;
    serde_json::to_writer(f.writer(), value).map_err(|e| JobError::Io(format!("{}: {e}", path.display())))?;
    f.commit().map_err(io(path))
}

/// Read a [`State`] from `path`.
pub fn read_state(path: &Path) -> Result<State, JobError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| JobError::Input(format!("{}: cannot read: {e}", path.display())))?;
    // The format first: a state of another format may not parse as this one.
    let format = serde_json::from_str::<serde_json::Value>(&text)
        .ok()
        .and_then(|v| v.get("identity")?.get("format")?.as_u64());
    if let Some(f) = format.filter(|&f| f != u64::from(STATE_FORMAT)) {
        return Err(JobError::Input(format!(
            "{}: format {f} (this attmc reads format {STATE_FORMAT}; finish it with the attmc that wrote it)",
            path.display()
        )));
    }
    let st: State = serde_json::from_str(&text)
        .map_err(|e| JobError::Input(format!("{}: not an attmc campaign state: {e}", path.display())))?;
    if st.identity.format != STATE_FORMAT {
        return Err(JobError::Input(format!(
            "{}: format {} (this attmc reads format {STATE_FORMAT})",
            path.display(),
            st.identity.format
        )));
    }
    let bad = |field: &str, why: String| JobError::Input(format!("{}: `{field}` {why}", path.display()));
    let id = &st.identity;
    if id.block_runs == 0 {
        return Err(bad("identity.block_runs", "is 0; a block holds at least one run".into()));
    }
    if id.runs == 0 {
        return Err(bad("identity.runs", "is 0; a campaign has at least one run".into()));
    }
    if st.shard.count == 0 || st.shard.index >= st.shard.count {
        return Err(bad(
            "shard",
            format!("{}/{} is not a shard i/n with i < n", st.shard.index, st.shard.count),
        ));
    }
    if Backend::from_name(&id.backend).is_none_or(|b| b == Backend::Auto) {
        return Err(bad("identity.backend", format!("`{}` is not `cpu` or `gpu`", id.backend)));
    }
    if !["f32", "f64"].contains(&id.precision.as_str()) {
        return Err(bad("identity.precision", format!("`{}` is not `f32` or `f64`", id.precision)));
    }
    if let Some(r) = st.trace_runs.iter().flatten().find(|&&r| r >= id.runs) {
        return Err(bad("trace_runs", format!("names run {r}, not in 0..{}", id.runs)));
    }
    let blocks = id.shard_range(st.shard).len().div_ceil(id.block_runs as usize);
    if st.blocks_done as usize > blocks {
        return Err(bad(
            "blocks_done",
            format!("is {}, more than the shard's {blocks} blocks", st.blocks_done),
        ));
    }
    Ok(st)
}

/// The checkpoint of an unfinished campaign in `dir`, if there is one.
pub fn checkpoint(dir: &Path) -> Option<PathBuf> {
    let p = dir.join(PARTIAL_DIR).join("state.json");
    p.exists().then_some(p)
}
