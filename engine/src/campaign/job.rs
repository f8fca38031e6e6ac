//! A campaign run into a directory, in blocks of runs: each block's statistics are merged in
//! block order and checkpointed atomically (the block's `runs.csv` rows appended and synced,
//! then `state.json` replaced by rename), so `attmc run --resume DIR` after a kill -9 finishes
//! with results identical to an uninterrupted run. A finished directory keeps its exact
//! statistics in `campaign.json`, which `attmc merge` combines across shards (`--shard i/n`)
//! and `attmc replay` reads.

use super::state::{CAMPAIGN_FILE, Identity, JobError, PARTIAL_DIR, STATE_FORMAT, Shard, State};
use super::state::{checkpoint, io, read_state, write_state};
use super::{Backend, Campaign, CampaignError, EnsembleStats, Headline, HeadlineAcc};
use crate::backend::Engine;
use crate::output;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// Instance-steps in a default CPU block: about 10 s of the f64 reference on this project's
/// 2-core machines (1.4e5 instance-steps/s, benchmarks/README.md), the most a kill or an
/// interruption loses.
pub const CPU_BLOCK_INSTANCE_STEPS: u64 = 1_000_000;

/// Runs per checkpointed block unless the user says: on the CPU about
/// [`CPU_BLOCK_INSTANCE_STEPS`] of work (1 to 1024 runs), on a GPU 65536 (a batch's worth).
pub fn default_block_runs(backend: Backend, steps_per_run: u32) -> u32 {
    match backend {
        Backend::Gpu => 1 << 16,
        _ => (CPU_BLOCK_INSTANCE_STEPS / u64::from(steps_per_run.max(1))).clamp(1, 1024) as u32,
    }
}

/// The command-line changes to a scenario as [`Job::overrides`] and manifest.json record them:
/// each `--set`, then `estimators.run=LIST` for `--estimators LIST`.
pub fn overrides(set: &[String], estimators: Option<&str>) -> Vec<String> {
    let mut v = set.to_vec();
    v.extend(estimators.map(|l| format!("estimators.run={l}")));
    v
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
    /// The `--set` overrides its scenario was made with (recorded, not applied again).
    pub overrides: Vec<String>,
    /// The runs whose traces the caller writes to timeseries.csv, recorded in the checkpoint
    /// so a resumed run writes the same ones (`None`: not recorded).
    pub trace_runs: Option<Vec<u32>>,
    /// Every how many steps the traced runs' rows are written (recorded likewise).
    pub trace_every: u32,
}

/// What a finished job hands to the output writers.
pub struct Finished {
    /// The final state (complete, not yet written).
    pub state: State,
    /// Statistics.
    pub stats: EnsembleStats,
    /// Headline figures over the runs.
    pub headline: Vec<Headline>,
    /// Runs in the runs file.
    pub n_runs: usize,
    /// Path of the runs file (header and every row) to put into place as `runs.csv`.
    pub runs_file: PathBuf,
}

impl Job {
    /// A job for `campaign` (whose `runs` is replaced by the shard's range); its backend is a
    /// resolved one ([`Backend::resolve`]): anything but `Gpu` runs on the CPU.
    pub fn new(mut campaign: Campaign, runs: u32, shard: Shard, block_runs: u32, dir: PathBuf) -> Self {
        let identity = Identity {
            format: STATE_FORMAT,
            scenario_toml: campaign.scenario.to_toml(),
            seed: campaign.seed,
            runs,
            backend: match campaign.backend {
                Backend::Gpu => Backend::Gpu.name().into(),
                _ => Backend::Cpu.name().into(),
            },
            precision: match campaign.backend {
                Backend::Gpu => campaign.precision.to_string(),
                _ => "f64".into(),
            },
            block_runs: block_runs.max(1),
        };
        campaign.runs = identity.shard_range(shard);
        Job { campaign, identity, shard, dir, overrides: Vec::new(), trace_runs: None, trace_every: 1 }
    }

    /// The job of the checkpoint in `dir`.
    pub fn resume(dir: &Path, gpu_options: crate::gpu::GpuOptions) -> Result<(Job, State), JobError> {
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
        let job = Job {
            campaign,
            identity: id.clone(),
            shard: st.shard,
            dir: dir.to_path_buf(),
            overrides: st.overrides.clone(),
            trace_runs: st.trace_runs.clone(),
            trace_every: st.trace_every,
        };
        Ok((job, st))
    }

    /// Blocks of the shard's runs (computed, not listed: a shard may have 2^32 − 1 runs).
    fn n_blocks(&self) -> u32 {
        self.campaign.runs.len().div_ceil(self.identity.block_runs as usize) as u32
    }

    /// Block k of the shard's runs.
    fn block(&self, k: u32) -> std::ops::Range<u32> {
        let r = &self.campaign.runs;
        let b = u64::from(self.identity.block_runs);
        let start = u64::from(r.start) + u64::from(k) * b;
        start as u32..(start + b).min(u64::from(r.end)) as u32
    }

    /// Run the blocks not yet done (all of them unless `resume_from` is the checkpoint),
    /// checkpointing after each; `progress` is told the runs done in the shard.
    pub fn run(
        &self,
        engine: &dyn Engine,
        resume_from: Option<State>,
        mut progress: impl FnMut(u32),
    ) -> Result<Finished, JobError> {
        let partial = self.dir.join(PARTIAL_DIR);
        let state_path = partial.join("state.json");
        let runs_path = partial.join("runs.csv");
        let draw_paths = self.campaign.scenario.dispersed_paths();
        let blocks = self.n_blocks();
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
                log::info!("resuming {}: {} of {} blocks done", self.dir.display(), st.blocks_done, blocks);
                (st, stats)
            }
            None => {
                if partial.exists() {
                    std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
                }
                std::fs::create_dir_all(&partial).map_err(io(&partial))?;
                let mut header = csv::Writer::from_writer(Vec::new());
                header
                    .write_record(output::runs_header(&draw_paths, self.campaign.scenario.estimator_set()))
                    .expect("in memory");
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
                    device: engine.device(),
                    started: jiff::Timestamp::now().to_string(),
                    compute_s: 0.0,
                    overrides: self.overrides.clone(),
                    trace_runs: self.trace_runs.clone(),
                    trace_every: self.trace_every,
                    stats: (&stats).into(),
                };
                write_state(&state_path, &st)?;
                (st, stats)
            }
        };
        let shard_start = self.campaign.runs.start;
        let interrupted = |blocks_done| JobError::Interrupted { blocks_done, blocks };
        for k in st.blocks_done..blocks {
            let block = self.block(k);
            let t0 = std::time::Instant::now();
            let mut c = self.campaign.clone();
            c.runs = block.clone();
            let base = block.start - shard_start;
            let out = match c.run_on(engine, |done| progress(base + done)) {
                Err(CampaignError::Interrupted) => return Err(interrupted(st.blocks_done)),
                other => other?,
            };
            stats.merge(&out.stats);
            // The block's rows, synced, before the state that counts them.
            let mut f = std::fs::OpenOptions::new().write(true).open(&runs_path).map_err(io(&runs_path))?;
            f.seek(std::io::SeekFrom::Start(st.runs_bytes)).map_err(io(&runs_path))?;
            {
                let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(&mut f);
                for r in &out.records {
                    w.write_record(output::runs_row(r, &draw_paths, self.campaign.scenario.estimator_set()))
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
            write_state(&state_path, &st)?;
            log::info!("block {}/{blocks} (runs {block:?}) checkpointed", st.blocks_done);
            if crate::campaign::stop_requested() && st.blocks_done < blocks {
                return Err(interrupted(st.blocks_done));
            }
        }
        // The headline from the runs file, one row at a time, each row the run it should be.
        let set = self.campaign.scenario.estimator_set();
        let mut acc = HeadlineAcc::new(set);
        let mut next = self.campaign.runs.start;
        let rows = output::for_each_run(&runs_path, &draw_paths, set, |r| {
            if r.run != next {
                return Err(format!("{}: run {} where run {next} belongs", runs_path.display(), r.run));
            }
            next += 1;
            acc.add(&r);
            Ok(())
        })
        .map_err(JobError::Io)?;
        if rows != self.campaign.runs.len() as u64 {
            return Err(JobError::Io(format!(
                "{}: {rows} rows for {} runs",
                runs_path.display(),
                self.campaign.runs.len()
            )));
        }
        st.complete = true;
        Ok(Finished { state: st, stats, headline: acc.finish(), n_runs: rows as usize, runs_file: runs_path })
    }
}

/// Remove the checkpoint once the outputs are in place.
pub fn finish(dir: &Path) -> Result<(), JobError> {
    let partial = dir.join(PARTIAL_DIR);
    // The state first: without it the directory is a finished one (its campaign.json is
    // written), whatever of the rest a kill leaves behind.
    let state = partial.join("state.json");
    if state.exists() {
        std::fs::remove_file(&state).map_err(io(&state))?;
    }
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
    }
    Ok(())
}

/// What `attmc merge` writes: the merged state and statistics, the headline over every run,
/// and the shards' runs files in run order.
pub struct Merged {
    /// The merged state (complete).
    pub state: State,
    /// Statistics merged in shard order.
    pub stats: EnsembleStats,
    /// Headline figures over every run.
    pub headline: Vec<Headline>,
    /// Runs.
    pub n_runs: usize,
    /// The shards' runs.csv, in shard order.
    pub runs_files: Vec<PathBuf>,
}

/// The parts of a campaign from finished shard directories, merged exactly: statistics merged
/// in shard order, runs read one at a time (each shard's must be exactly its runs). Every shard
/// of the campaign must be there exactly once.
pub fn merge(dirs: &[PathBuf]) -> Result<Merged, JobError> {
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
    let mut acc = HeadlineAcc::new(scenario.estimator_set());
    let mut n_runs = 0;
    let mut runs_files = Vec::new();
    let mut compute_s = 0.0;
    let mut devices: Vec<String> = Vec::new();
    for (d, st) in &parts {
        let s = st.stats.to_stats().map_err(|e| JobError::Input(format!("{}: {e}", d.display())))?;
        match &mut stats {
            Some(all) => all.merge(&s),
            None => stats = Some(s),
        }
        let range = st.identity.shard_range(st.shard);
        let mut next = range.start;
        let path = d.join("runs.csv");
        let not_its_runs =
            || format!("merge: {}/runs.csv does not hold exactly its shard's runs", d.display());
        let rows = output::for_each_run(&path, &draw_paths, scenario.estimator_set(), |r| {
            if r.run != next {
                return Err(not_its_runs());
            }
            next += 1;
            acc.add(&r);
            Ok(())
        })
        .map_err(JobError::Input)?;
        if rows != range.len() as u64 {
            return Err(JobError::Input(not_its_runs()));
        }
        n_runs += range.len();
        runs_files.push(path);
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
        overrides: first.overrides.clone(),
        trace_runs: first.trace_runs.clone(),
        trace_every: first.trace_every,
        stats: (&stats).into(),
    };
    Ok(Merged { state, stats, headline: acc.finish(), n_runs, runs_files })
}
