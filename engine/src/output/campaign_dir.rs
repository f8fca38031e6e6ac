//! A finished campaign's directory, written file by file in an order that leaves no result
//! file behind a failure.

use super::html::write_report;
use super::manifest::Manifest;
use super::plots::campaign_plots;
use super::{tables, trace, write_file, write_json_pretty};
use crate::campaign::{CAMPAIGN_FILE, EnsembleStats, RunRecord, State, finish, headline, write_json};
use crate::scenario::Scenario;
use std::path::Path;

/// What a finished campaign (a run, a shard, or merged shards) leaves in its directory.
pub struct CampaignDir<'a> {
    /// `run` or `merge`.
    pub kind: &'a str,
    /// The directory.
    pub dir: &'a Path,
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The final state (written as `campaign.json`).
    pub state: &'a State,
    /// Statistics.
    pub stats: &'a EnsembleStats,
    /// Per-run records in run order.
    pub records: &'a [RunRecord],
    /// A runs file to copy into place as runs.csv (else runs.csv is written from `records`); it
    /// stays where it is, so a write-out cut short can be done again from the checkpoint.
    pub runs_file: Option<&'a Path>,
    /// Runs whose full per-step traces go to timeseries.csv, each made by `trace` (on the
    /// backend the campaign ran on) while the file is written, one run at a time.
    pub traced: &'a [u32],
    /// Makes run r's trace.
    pub trace: &'a dyn Fn(u32) -> anyhow::Result<trace::RunTrace>,
}

/// Write a campaign directory file by file, each under a temporary name then renamed (a kill at
/// any moment leaves the checkpoint whole, and `--resume` writes the directory again):
/// timeseries.csv (its traces are computed here, so it comes first), stats.csv, runs.csv,
/// plots, campaign.json, report.html and last manifest.json; then remove the checkpoint.
pub fn write_campaign_dir(o: &CampaignDir) -> anyhow::Result<Manifest> {
    let dir = o.dir;
    let mut files: Vec<String> = vec!["stats.csv".into(), "runs.csv".into()];
    // The traces first: they are computed here, and a failure leaves no result file behind.
    if !o.traced.is_empty() {
        write_file(&dir.join("timeseries.csv"), |f| {
            let n_heads = o.scenario.star_tracker.heads.len();
            let mut w = csv::Writer::from_writer(f);
            w.write_record(trace::header(n_heads, o.scenario.estimator_set()))?;
            for &r in o.traced {
                trace::write_rows(&mut w, &(o.trace)(r)?, n_heads, o.scenario.estimator_set())?;
            }
            Ok(w.flush()?)
        })?;
        files.push("timeseries.csv".into());
    }
    write_file(&dir.join("stats.csv"), |w| Ok(tables::write_stats(w, o.stats, o.scenario.estimator_set())?))?;
    let runs_path = dir.join("runs.csv");
    match o.runs_file {
        Some(src) => write_file(&runs_path, |w| {
            let mut f = std::fs::File::open(src).map_err(|e| anyhow::anyhow!("{}: {e}", src.display()))?;
            std::io::copy(&mut f, w)?;
            Ok(())
        })?,
        None => write_file(&runs_path, |w| {
            Ok(tables::write_runs(w, o.records, &o.scenario.dispersed_paths(), o.scenario.estimator_set())?)
        })?,
    }
    let id = &o.state.identity;
    let plots = campaign_plots(dir, o.stats, o.scenario.estimator_set())?;
    files.extend(plots.iter().cloned());
    write_json(&dir.join(CAMPAIGN_FILE), o.state)?;
    files.extend([CAMPAIGN_FILE.into(), "report.html".into(), "manifest.json".into()]);
    let manifest = Manifest {
        seed: id.seed,
        shard: format!("{}/{}", o.state.shard.index, o.state.shard.count),
        backend: id.backend.clone(),
        adapter: o.state.device.clone(),
        precision: id.precision.clone(),
        start_time: o.state.started.clone(),
        headline: headline(o.records, o.scenario.estimator_set()),
        overrides: o.state.overrides.clone(),
        files,
        ..Manifest::new(o.kind, o.scenario, o.records.len(), o.state.compute_s)
    };
    write_report(dir, &manifest, &[], &plots)?;
    write_json_pretty(&dir.join("manifest.json"), &manifest)?;
    finish(dir)?;
    Ok(manifest)
}
