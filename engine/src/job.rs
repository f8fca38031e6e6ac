//! A campaign run into a directory, in blocks of runs: each block's statistics are merged in
//! block order and checkpointed atomically (the block's `runs.csv` rows appended and synced,
//! then `state.json` replaced by rename), so `attmc run --resume DIR` after a kill -9 finishes
//! with results identical to an uninterrupted run. A finished directory keeps its exact
//! statistics in `campaign.json`, which `attmc merge` combines across shards (`--shard i/n`)
//! and `attmc replay` reads.

use crate::campaign::{Backend, Campaign, CampaignError, EnsembleStats, RunRecord};
use crate::output::{self, AtomicFile};
use crate::scenario::Scenario;
use attmc_reference::metrics::{HIST_BINS, LogHistogram, MetricStats, Moments};
use serde::{Deserialize, Serialize};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Version of the `state.json` / `campaign.json` format.
pub const STATE_FORMAT: u32 = 1;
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
        if self.backend == "gpu" { Backend::Gpu } else { Backend::Cpu }
    }

    /// The precision it names.
    pub fn precision(&self) -> attmc_shaders::Precision {
        if self.precision == "f64" { attmc_shaders::Precision::F64 } else { attmc_shaders::Precision::F32 }
    }

    /// Run indices of shard `i` of `n`: [i N / n, (i + 1) N / n).
    pub fn shard_range(&self, shard: Shard) -> std::ops::Range<u32> {
        let n = u64::from(self.runs);
        let lo = n * u64::from(shard.index) / u64::from(shard.count);
        let hi = n * u64::from(shard.index + 1) / u64::from(shard.count);
        lo as u32..hi as u32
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
    excluded: [u64; 4],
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
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> JobError + '_ {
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
    let st: State = serde_json::from_str(&text)
        .map_err(|e| JobError::Input(format!("{}: not an attmc campaign state: {e}", path.display())))?;
    if st.identity.format != STATE_FORMAT {
        return Err(JobError::Input(format!(
            "{}: format {} (this attmc reads format {STATE_FORMAT})",
            path.display(),
            st.identity.format
        )));
    }
    Ok(st)
}

/// The checkpoint of an unfinished campaign in `dir`, if there is one.
pub fn checkpoint(dir: &Path) -> Option<PathBuf> {
    let p = dir.join(PARTIAL_DIR).join("state.json");
    p.exists().then_some(p)
}

/// A campaign to run into a directory.
pub struct Job {
    /// The campaign over the shard's runs.
    pub campaign: Campaign,
    /// Its identity.
    pub identity: Identity,
    /// The shard.
    pub shard: Shard,
    /// The output directory.
    pub dir: PathBuf,
}

/// What a finished job hands to the output writers.
pub struct Finished {
    /// The final state (complete, not yet written).
    pub state: State,
    /// Statistics.
    pub stats: EnsembleStats,
    /// Per-run records in run order.
    pub records: Vec<RunRecord>,
    /// Path of the runs file (header and every row) to move into place as `runs.csv`.
    pub runs_file: PathBuf,
}

impl Job {
    /// A job for `campaign` (whose `runs` is replaced by the shard's range).
    pub fn new(mut campaign: Campaign, runs: u32, shard: Shard, block_runs: u32, dir: PathBuf) -> Self {
        let identity = Identity {
            format: STATE_FORMAT,
            scenario_toml: campaign.scenario.to_toml(),
            seed: campaign.seed,
            runs,
            backend: match campaign.backend {
                Backend::Gpu => "gpu".into(),
                Backend::Cpu => "cpu".into(),
            },
            precision: match campaign.backend {
                Backend::Gpu => campaign.precision.to_string(),
                Backend::Cpu => "f64".into(),
            },
            block_runs: block_runs.max(1),
        };
        campaign.runs = identity.shard_range(shard);
        Job { campaign, identity, shard, dir }
    }

    /// The job of the checkpoint in `dir`.
    pub fn resume(
        dir: &Path,
        gpu_options: crate::gpu_campaign::GpuOptions,
    ) -> Result<(Job, State), JobError> {
        let path = checkpoint(dir).ok_or_else(|| {
            JobError::Input(format!(
                "--resume {}: no unfinished campaign there (no {PARTIAL_DIR}/state.json)",
                dir.display()
            ))
        })?;
        let st = read_state(&path)?;
        let id = &st.identity;
        let scenario = id.scenario().map_err(|e| JobError::Input(e.to_string()))?;
        let mut campaign = Campaign::new(scenario, 0);
        campaign.seed = id.seed;
        campaign.backend = id.backend();
        campaign.precision = id.precision();
        campaign.gpu_options = gpu_options;
        campaign.runs = id.shard_range(st.shard);
        Ok((Job { campaign, identity: id.clone(), shard: st.shard, dir: dir.to_path_buf() }, st))
    }

    /// Blocks of the shard's runs.
    fn blocks(&self) -> Vec<std::ops::Range<u32>> {
        let r = &self.campaign.runs;
        let b = self.identity.block_runs;
        (r.start..r.end).step_by(b as usize).map(|s| s..(s + b).min(r.end)).collect()
    }

    /// Run the blocks not yet done (all of them unless `resume_from` is the checkpoint),
    /// checkpointing after each; `progress` is told the runs done in the shard.
    pub fn run(
        &self,
        gpu: Option<&crate::gpu::GpuContext>,
        device: &str,
        resume_from: Option<State>,
        mut progress: impl FnMut(u32),
    ) -> Result<Finished, JobError> {
        let partial = self.dir.join(PARTIAL_DIR);
        let state_path = partial.join("state.json");
        let runs_path = partial.join("runs.csv");
        let draw_paths = self.campaign.scenario.dispersed_paths();
        let blocks = self.blocks();
        let (mut st, mut stats) = match resume_from {
            Some(st) => {
                if st.identity != self.identity || st.shard != self.shard {
                    return Err(JobError::Input("the checkpoint belongs to another campaign".into()));
                }
                let f = std::fs::OpenOptions::new().write(true).open(&runs_path).map_err(io(&runs_path))?;
                f.set_len(st.runs_bytes).map_err(io(&runs_path))?;
                let stats = st
                    .stats
                    .to_stats()
                    .map_err(|e| JobError::Input(format!("{}: {e}", state_path.display())))?;
                log::info!(
                    "resuming {}: {} of {} blocks done",
                    self.dir.display(),
                    st.blocks_done,
                    blocks.len()
                );
                (st, stats)
            }
            None => {
                if partial.exists() {
                    std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
                }
                std::fs::create_dir_all(&partial).map_err(io(&partial))?;
                let mut header = csv::Writer::from_writer(Vec::new());
                header.write_record(output::runs_header(&draw_paths)).expect("in memory");
                let header = header.into_inner().expect("in memory");
                std::fs::write(&runs_path, &header).map_err(io(&runs_path))?;
                let set = crate::campaign::settings(&self.campaign.scenario);
                let stats = EnsembleStats::new(crate::campaign::log_times(&self.campaign.scenario, &set));
                let st = State {
                    identity: self.identity.clone(),
                    shard: self.shard,
                    blocks_done: 0,
                    runs_bytes: header.len() as u64,
                    complete: false,
                    device: device.to_string(),
                    started: jiff::Timestamp::now().to_string(),
                    compute_s: 0.0,
                    stats: (&stats).into(),
                };
                write_json(&state_path, &st)?;
                (st, stats)
            }
        };
        let shard_start = self.campaign.runs.start;
        for block in blocks.iter().skip(st.blocks_done as usize) {
            let t0 = std::time::Instant::now();
            let mut c = self.campaign.clone();
            c.runs = block.clone();
            let base = block.start - shard_start;
            let out = c.run(gpu, |done| progress(base + done))?;
            stats.merge(&out.stats);
            // The block's rows, synced, before the state that counts them.
            let mut f = std::fs::OpenOptions::new().write(true).open(&runs_path).map_err(io(&runs_path))?;
            f.seek(std::io::SeekFrom::Start(st.runs_bytes)).map_err(io(&runs_path))?;
            {
                let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(&mut f);
                for r in &out.records {
                    w.write_record(output::runs_row(r, &draw_paths))
                        .map_err(|e| JobError::Io(e.to_string()))?;
                }
                w.flush().map_err(io(&runs_path))?;
            }
            f.flush().map_err(io(&runs_path))?;
            f.sync_all().map_err(io(&runs_path))?;
            st.runs_bytes = f.stream_position().map_err(io(&runs_path))?;
            st.blocks_done += 1;
            st.compute_s += t0.elapsed().as_secs_f64();
            st.stats = (&stats).into();
            write_json(&state_path, &st)?;
            log::info!("block {}/{} (runs {block:?}) checkpointed", st.blocks_done, blocks.len());
        }
        let records = output::read_runs(&runs_path, &draw_paths).map_err(JobError::Io)?;
        if records.len() != self.campaign.runs.len() {
            return Err(JobError::Io(format!(
                "{}: {} rows for {} runs",
                runs_path.display(),
                records.len(),
                self.campaign.runs.len()
            )));
        }
        st.complete = true;
        Ok(Finished { state: st, stats, records, runs_file: runs_path })
    }
}

/// Remove the checkpoint once the outputs are in place.
pub fn finish(dir: &Path) -> Result<(), JobError> {
    let partial = dir.join(PARTIAL_DIR);
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
    }
    Ok(())
}

/// The parts of a campaign from finished shard directories, merged exactly: statistics merged
/// in shard order, records concatenated in run order. Every shard of the campaign must be
/// there exactly once.
pub fn merge(dirs: &[PathBuf]) -> Result<(State, EnsembleStats, Vec<RunRecord>), JobError> {
    if dirs.is_empty() {
        return Err(JobError::Input("merge: give at least one shard directory".into()));
    }
    let mut parts = Vec::new();
    for d in dirs {
        let p = d.join(CAMPAIGN_FILE);
        if !p.exists() {
            let why = if checkpoint(d).is_some() {
                "an unfinished campaign (resume it first)"
            } else {
                "not an attmc output directory"
            };
            return Err(JobError::Input(format!("merge: {} is {why}: no {CAMPAIGN_FILE}", d.display())));
        }
        parts.push((d.clone(), read_state(&p)?));
    }
    let first = parts[0].1.clone();
    for (d, st) in &parts {
        if st.identity != first.identity {
            return Err(JobError::Input(format!(
                "merge: {} is from another campaign (scenario, seed, runs, backend, precision or block size differ from {})",
                d.display(),
                parts[0].0.display()
            )));
        }
        if st.shard.count != first.shard.count {
            return Err(JobError::Input(format!(
                "merge: {} is shard {}/{}, {} is shard {}/{}",
                d.display(),
                st.shard.index,
                st.shard.count,
                parts[0].0.display(),
                first.shard.index,
                first.shard.count
            )));
        }
    }
    parts.sort_by_key(|(_, st)| st.shard.index);
    for (k, (d, st)) in parts.iter().enumerate() {
        if st.shard.index as usize != k {
            let missing = if (st.shard.index as usize) < k {
                format!("shard {} given twice ({})", st.shard.index, d.display())
            } else {
                format!("shard {k}/{} is missing", first.shard.count)
            };
            return Err(JobError::Input(format!("merge: {missing}")));
        }
    }
    if parts.len() != first.shard.count as usize {
        return Err(JobError::Input(format!(
            "merge: shard {}/{} is missing",
            parts.len(),
            first.shard.count
        )));
    }
    let scenario = first.identity.scenario().map_err(|e| JobError::Input(e.to_string()))?;
    let draw_paths = scenario.dispersed_paths();
    let mut stats: Option<EnsembleStats> = None;
    let mut records = Vec::new();
    let mut compute_s = 0.0;
    let mut devices: Vec<String> = Vec::new();
    for (d, st) in &parts {
        let s = st.stats.to_stats().map_err(|e| JobError::Input(format!("{}: {e}", d.display())))?;
        match &mut stats {
            Some(all) => all.merge(&s),
            None => stats = Some(s),
        }
        let rs = output::read_runs(&d.join("runs.csv"), &draw_paths).map_err(JobError::Input)?;
        if rs.iter().map(|r| r.run).ne(st.identity.shard_range(st.shard)) {
            return Err(JobError::Input(format!(
                "merge: {}/runs.csv does not hold exactly its shard's runs",
                d.display()
            )));
        }
        records.extend(rs);
        compute_s += st.compute_s;
        if !devices.contains(&st.device) {
            devices.push(st.device.clone());
        }
    }
    let started = parts.iter().map(|(_, st)| st.started.clone()).min().unwrap_or_default();
    let stats = stats.expect("at least one part");
    let state = State {
        identity: first.identity.clone(),
        shard: Shard::WHOLE,
        blocks_done: 0,
        runs_bytes: 0,
        complete: true,
        device: devices.join(" + "),
        started,
        compute_s,
        stats: (&stats).into(),
    };
    Ok((state, stats, records))
}
