//! `attmc run` (new, resumed, one shard) and `attmc merge`.

use super::args::{MergeArgs, PrecisionArg, RunArgs};
use super::{CliError, Progress, input_err, load_scenario};
use crate::backend::{Backend, Workload};
use crate::campaign::Campaign;
use std::path::Path;

/// `--trace-runs` must name runs of the shard.
fn in_shard(
    runs: &[u32],
    shard: crate::campaign::Shard,
    range: std::ops::Range<u32>,
) -> Result<(), CliError> {
    match runs.iter().find(|r| !range.contains(r)) {
        Some(r) => Err(CliError::Input(format!(
            "--trace-runs: run {r} is not in shard {}/{} (runs {}..{})",
            shard.index, shard.count, range.start, range.end
        ))),
        None => Ok(()),
    }
}

/// `--trace-every`: at least 1 (every step).
fn trace_every(given: Option<u32>) -> Result<u32, CliError> {
    match given {
        Some(0) => Err(CliError::Input("--trace-every must be at least 1 (1: every step)".into())),
        Some(n) => Ok(n),
        None => Ok(1),
    }
}

/// Runs of a new campaign whose draws are checked before it starts.
const PRE_DRAWN_RUNS: usize = 4096;

pub(super) fn parse_trace_runs(text: &str, runs: u32) -> Result<Vec<u32>, CliError> {
    let mut v = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let r: u32 = part
            .parse()
            .map_err(|_| CliError::Input(format!("--trace-runs: `{part}` is not a run index")))?;
        if r >= runs {
            return Err(CliError::Input(format!("--trace-runs: run {r} is not in 0..{runs}")));
        }
        if !v.contains(&r) {
            v.push(r);
        }
    }
    v.sort_unstable();
    Ok(v)
}

fn print_headline(headline: &[crate::campaign::Headline]) {
    eprintln!(
        "  {:<7} {:>8} {:>14} {:>14} {:>12} {:>12} {:>14} {:>14}",
        "",
        "diverged",
        "att rms mean\"",
        "att rms p95\"",
        "conv med s",
        "chatter\"",
        "thesis mis\"",
        "mekf mis\""
    );
    for h in headline {
        eprintln!(
            "  {:<7} {:>8} {:>14.3} {:>14.3} {:>12.1} {:>12.3} {:>14.3} {:>14.3}",
            h.estimator,
            h.diverged,
            h.att_rms_mean_arcsec,
            h.att_rms_p95_arcsec,
            h.convergence_median_s,
            h.chatter_mean_arcsec,
            h.thesis_mis_rms_arcsec,
            h.mekf_mis_rms_arcsec
        );
    }
}

/// Check that an option given together with --resume agrees with the checkpoint.
fn agree<T: PartialEq + std::fmt::Debug>(
    opt: &str,
    given: Option<T>,
    stored: T,
    dir: &Path,
) -> Result<(), CliError> {
    match given {
        Some(g) if g != stored => Err(CliError::Input(format!(
            "--resume {}: {opt} {g:?} disagrees with the checkpoint's {stored:?} (leave it out to resume)",
            dir.display()
        ))),
        _ => Ok(()),
    }
}

pub(super) fn run(a: RunArgs) -> Result<(), CliError> {
    let formats = crate::output::parquet::Formats::parse(&a.format).map_err(CliError::Input)?;
    let dir = a.resume.clone().unwrap_or_else(|| a.out.clone());
    let (job, resume_from, resolved) = if let Some(rdir) = &a.resume {
        let (mut job, st) = crate::campaign::Job::resume(rdir, Default::default()).map_err(input_err)?;
        let id = &st.identity;
        if let Some(name) = &a.scenario {
            let given = load_scenario(name, a.duration, &a.set, a.estimators.as_deref())?;
            if given.to_toml() != id.scenario_toml {
                return Err(CliError::Input(format!(
                    "--resume {}: the checkpoint is a campaign of scenario `{}`; --scenario {name}{} is another scenario",
                    rdir.display(),
                    job.campaign.scenario.name,
                    a.duration.map(|d| format!(" --duration {d}")).unwrap_or_default()
                )));
            }
        } else {
            if a.duration.is_some() {
                agree("--duration", a.duration, job.campaign.scenario.duration_s, rdir)?;
            }
            let mut s = job.campaign.scenario.with_settings(&a.set)?;
            if let Some(list) = &a.estimators {
                s = s.with_estimators(list)?;
            }
            if s.to_toml() != id.scenario_toml {
                let mut what: Vec<String> = a.set.iter().map(|x| format!("--set {x}")).collect();
                what.extend(a.estimators.iter().map(|l| format!("--estimators {l}")));
                return Err(CliError::Input(format!(
                    "--resume {}: {} changes the checkpoint's scenario (leave it out to resume)",
                    rdir.display(),
                    what.join(" ")
                )));
            }
        }
        agree("--runs", a.runs, id.runs, rdir)?;
        agree("--seed", a.seed, id.seed, rdir)?;
        agree("--block-runs", a.block_runs, id.block_runs, rdir)?;
        let shard =
            a.shard.as_deref().map(crate::campaign::Shard::parse).transpose().map_err(CliError::Input)?;
        agree("--shard", shard, st.shard, rdir)?;
        let stored_backend = id.backend();
        agree("--backend", a.backend.filter(|b| *b != Backend::Auto), stored_backend, rdir)?;
        if stored_backend == Backend::Gpu {
            agree("--precision", a.precision.map(|p| p.precision().to_string()), id.precision.clone(), rdir)?;
        }
        if a.trace_every.is_some() {
            agree("--trace-every", Some(trace_every(a.trace_every)?), job.trace_every, rdir)?;
        }
        if let Some(t) = &a.trace_runs {
            let given = parse_trace_runs(t, id.runs)?;
            in_shard(&given, st.shard, id.shard_range(st.shard))?;
            if let Some(stored) = &job.trace_runs {
                agree("--trace-runs", Some(given.clone()), stored.clone(), rdir)?;
            }
            job.trace_runs = Some(given);
        }
        let work =
            Workload::of(&job.campaign.scenario, job.campaign.runs.len() as u64, job.campaign.precision);
        let resolved = super::resolve(stored_backend, &work)?;
        (job, Some(st), resolved)
    } else {
        let runs = a.runs.unwrap_or(1);
        if runs == 0 {
            return Err(CliError::Input("--runs must be at least 1".into()));
        }
        let shard = match &a.shard {
            Some(t) => crate::campaign::Shard::parse(t).map_err(CliError::Input)?,
            None => crate::campaign::Shard::WHOLE,
        };
        if a.block_runs == Some(0) {
            return Err(CliError::Input("--block-runs must be at least 1".into()));
        }
        let scenario = load_scenario(
            a.scenario.as_deref().unwrap_or("thesis-case1"),
            a.duration,
            &a.set,
            a.estimators.as_deref(),
        )?;
        let seed = a.seed.unwrap_or(1);
        let trace_runs = parse_trace_runs(a.trace_runs.as_deref().unwrap_or(""), runs)?;
        let range = shard.range(runs);
        in_shard(&trace_runs, shard, range.clone())?;
        // The first runs' parameters must be drawable before any work starts (a draw that the
        // scenario's checks let through but a run cannot use); the others are drawn, and so
        // checked, with their block, so that a campaign of 2^32 − 1 runs starts at once.
        for r in range.clone().take(PRE_DRAWN_RUNS) {
            scenario.instance(seed, r)?;
        }
        if crate::campaign::checkpoint(&dir).is_some() {
            return Err(CliError::Input(format!(
                "--out {}: holds an unfinished campaign; finish it with `attmc run --resume {}` or remove the directory",
                dir.display(),
                dir.display()
            )));
        }
        let precision = a.precision.unwrap_or(PrecisionArg::F32).precision();
        let work = Workload::of(&scenario, shard.range(runs).len() as u64, precision);
        let resolved = super::resolve(a.backend.unwrap_or(Backend::Auto), &work)?;
        let mut campaign = Campaign::new(scenario, runs);
        campaign.seed = seed;
        campaign.precision = precision;
        campaign.backend = resolved.backend;
        let block = a.block_runs.unwrap_or_else(|| {
            crate::campaign::default_block_runs(resolved.backend, campaign.scenario.timing().steps)
        });
        let mut job = crate::campaign::Job::new(campaign, runs, shard, block, dir.clone());
        job.overrides = crate::campaign::overrides(&a.set, a.estimators.as_deref());
        job.trace_runs = Some(trace_runs);
        job.trace_every = trace_every(a.trace_every)?;
        (job, None, resolved)
    };
    // The directory: locked for the whole run; a fresh run may replace an earlier result only
    // of this same campaign and shard, or with --force.
    let _lock = if resume_from.is_some() {
        crate::output::claim::lock(&dir).map_err(CliError::Input)?
    } else {
        super::claim_out_dir(&dir, a.force, |d| {
            crate::campaign::read_state(&d.join(crate::campaign::CAMPAIGN_FILE))
                .is_ok_and(|st| st.identity == job.identity && st.shard == job.shard)
        })?
    };
    let scenario = job.campaign.scenario.clone();
    let shard_runs = job.campaign.runs.clone();
    // The runs to trace: as given, else the checkpoint's.
    let traced: Vec<u32> =
        job.trace_runs.clone().unwrap_or_default().into_iter().filter(|r| shard_runs.contains(r)).collect();
    let c = &job.campaign;
    let engine = crate::backend::engine(resolved.backend, c.precision, c.gpu_options, resolved.gpu.as_ref())?;
    if !a.quiet {
        let how = engine.describe();
        let part = if job.shard == crate::campaign::Shard::WHOLE {
            String::new()
        } else {
            format!(
                ", shard {}/{} = runs {}..{}",
                job.shard.index, job.shard.count, shard_runs.start, shard_runs.end
            )
        };
        let resumed = resume_from.as_ref().map_or(String::new(), |st| {
            format!(", resuming after {} block(s) of {}", st.blocks_done, st.identity.block_runs)
        });
        eprintln!(
            "attmc: {} — {} run(s) of {} s, seed {}{part}{resumed}, {how}",
            scenario.name, job.identity.runs, scenario.duration_s, job.identity.seed
        );
    }
    let already =
        resume_from.as_ref().map_or(0, |st| u64::from(st.blocks_done) * u64::from(st.identity.block_runs));
    let mut progress = Progress::new(
        shard_runs.len() as u64,
        already.min(shard_runs.len() as u64),
        scenario.timing().steps,
        a.quiet,
    );
    let fin =
        job.run(engine.as_ref(), resume_from, |done| progress.set(u64::from(done))).map_err(|e| match e {
            e @ crate::campaign::JobError::Interrupted { .. } => {
                progress.finish();
                CliError::Interrupted(format!(
                    "{e} in {}; finish it with `attmc run --resume {}`",
                    dir.display(),
                    dir.display()
                ))
            }
            e => input_err(e),
        })?;
    progress.finish();
    let manifest = crate::output::write_campaign_dir(&crate::output::CampaignDir {
        kind: "run",
        dir: &dir,
        scenario: &scenario,
        state: &fin.state,
        stats: &fin.stats,
        runs_files: std::slice::from_ref(&fin.runs_file),
        n_runs: fin.n_runs,
        headline: &fin.headline,
        traced: &traced,
        trace_every: job.trace_every,
        trace: &|r| Ok(engine.trace(&scenario, job.campaign.seed, r)?),
        formats,
    })?;
    if !a.quiet {
        eprintln!(
            "  {:.2} s of computation, {:.3e} instance-steps/s (truth, sensors and {})",
            manifest.compute_s,
            manifest.instance_steps_per_s,
            scenario.estimator_set().names().join(", ")
        );
        print_headline(&fin.headline);
        eprintln!("attmc: wrote {} in {}", manifest.files.join(", "), dir.display());
    }
    Ok(())
}

pub(super) fn merge(a: MergeArgs) -> Result<(), CliError> {
    let formats = crate::output::parquet::Formats::parse(&a.format).map_err(CliError::Input)?;
    let m = crate::campaign::merge(&a.dirs).map_err(input_err)?;
    let (state, stats) = (&m.state, &m.stats);
    let scenario = state.identity.scenario()?;
    let _lock = super::claim_out_dir(&a.out, a.force, |_| false)?;
    let manifest = crate::output::write_campaign_dir(&crate::output::CampaignDir {
        kind: "merge",
        dir: &a.out,
        scenario: &scenario,
        state,
        stats,
        runs_files: &m.runs_files,
        n_runs: m.n_runs,
        headline: &m.headline,
        traced: &[],
        trace_every: 1,
        trace: &|_| Err(anyhow::anyhow!("a merge writes no traces")),
        formats,
    })?;
    if !a.quiet {
        eprintln!("attmc merge: {} shard(s), {} runs of {}", a.dirs.len(), m.n_runs, scenario.name);
        print_headline(&m.headline);
        eprintln!("attmc: wrote {} in {}", manifest.files.join(", "), a.out.display());
    }
    Ok(())
}
