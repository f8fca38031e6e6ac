//! A finished campaign's directory, written file by file in an order that leaves no result
//! file behind a failure.

use super::campaign_plots::campaign_plots;
use super::html::Figure;
use super::html::write_report;
use super::manifest::Manifest;
use super::{tables, trace, write_file, write_json_pretty};
use crate::campaign::{CAMPAIGN_FILE, EnsembleStats, Headline, State, finish, write_state};
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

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
    /// The runs files of the campaign's parts in run order (one for a run, one per shard for a
    /// merge): runs.csv is the first whole and the others' rows. They stay where they are, so
    /// a write-out cut short can be done again from the checkpoint.
    pub runs_files: &'a [PathBuf],
    /// Runs in those files.
    pub n_runs: usize,
    /// Headline figures over those runs.
    pub headline: &'a [Headline],
    /// Runs whose full per-step traces go to timeseries.csv, each made by `trace` (on the
    /// backend the campaign ran on) while the file is written, one run at a time.
    pub traced: &'a [u32],
    /// Every how many steps their rows are written (1: every step).
    pub trace_every: u32,
    /// Makes run r's trace.
    pub trace: &'a dyn Fn(u32) -> anyhow::Result<trace::RunTrace>,
    /// The tables' formats beyond CSV.
    pub formats: super::parquet::Formats,
}

/// Write a campaign directory file by file, each under a temporary name then renamed (a kill at
/// any moment leaves the checkpoint whole, and `--resume` writes the directory again):
/// timeseries.csv (its traces are computed here, so it comes first), stats.csv, runs.csv,
/// their Parquet twins when asked for, plots, campaign.json, report.html and last manifest.json; then remove the checkpoint.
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
                trace::write_rows(
                    &mut w,
                    &(o.trace)(r)?,
                    n_heads,
                    o.scenario.estimator_set(),
                    o.trace_every,
                )?;
            }
            Ok(w.flush()?)
        })?;
        files.push("timeseries.csv".into());
    }
    write_file(&dir.join("stats.csv"), |w| Ok(tables::write_stats(w, o.stats, o.scenario.estimator_set())?))?;
    let runs_path = dir.join("runs.csv");
    let tmp = dir.join(format!(".runs.csv.tmp.{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    let joined = tables::join_runs_files(&tmp, o.runs_files).and_then(|()| std::fs::rename(&tmp, &runs_path));
    // A resumed write-out may link the same file again: rename then leaves the link behind.
    let _ = std::fs::remove_file(&tmp);
    joined.map_err(|e| anyhow::anyhow!("{}: {e}", runs_path.display()))?;
    let tables: &[&str] =
        if o.traced.is_empty() { &["stats", "runs"] } else { &["stats", "runs", "timeseries"] };
    files.extend(o.formats.write(dir, tables)?);
    let id = &o.state.identity;
    let plots = campaign_plots(dir, o.stats, o.scenario.estimator_set())?;
    files.extend(plots.iter().map(|p| p.0.clone()));
    let figures: Vec<Figure> = plots
        .iter()
        .filter(|p| p.0.ends_with(".svg"))
        .map(|(svg, rows)| Figure { svg: svg.clone(), csv: "stats.csv".into(), rows: rows.clone() })
        .collect();
    write_state(&dir.join(CAMPAIGN_FILE), o.state)?;
    files.extend([CAMPAIGN_FILE.into(), "report.html".into(), "manifest.json".into()]);
    let manifest = Manifest {
        seed: id.seed,
        shard: format!("{}/{}", o.state.shard.index, o.state.shard.count),
        backend: id.backend.clone(),
        adapter: o.state.device.clone(),
        precision: id.precision.clone(),
        start_time: o.state.started.clone(),
        headline: o.headline.to_vec(),
        overrides: o.state.overrides.clone(),
        files,
        ..Manifest::new(o.kind, o.scenario, o.n_runs, o.state.compute_s)
    };
    write_report(dir, &manifest, &[], &figures)?;
    write_json_pretty(&dir.join("manifest.json"), &manifest)?;
    finish(dir)?;
    Ok(manifest)
}
