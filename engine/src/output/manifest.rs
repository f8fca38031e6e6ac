//! `manifest.json`: what ran, where, when, and the headline figures.

use crate::campaign::Headline;
use crate::scenario::Scenario;
use serde::Serialize;

/// Git revision of the build (from build.rs; `unknown` outside a git checkout).
pub const GIT_REVISION: &str = env!("ATTMC_GIT_REVISION");

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Manifest {
    /// `run`, `sweep` or `merge`.
    pub kind: String,
    /// attmc version.
    pub tool_version: String,
    /// Git revision it was built from.
    pub git_revision: String,
    /// Scenario name.
    pub scenario_name: String,
    /// The scenario as TOML (loads back to the same scenario).
    pub scenario_toml: String,
    /// Campaign seed.
    pub seed: u64,
    /// Runs (of this directory: one shard's, or per sweep point × points).
    pub runs: u32,
    /// Shard `i/n` (`0/1` for a whole campaign).
    pub shard: String,
    /// `gpu` or `cpu`.
    pub backend: String,
    /// Adapter name, or the reference and its threads.
    pub adapter: String,
    /// Arithmetic precision.
    pub precision: String,
    /// When it started and ended (RFC 3339).
    pub start_time: String,
    /// End time.
    pub end_time: String,
    /// Seconds of computation (summed over resumed invocations and shards).
    pub compute_s: f64,
    /// Instance-steps per second of computation.
    pub instance_steps_per_s: f64,
    /// Headline figures per estimator.
    pub headline: Vec<Headline>,
    /// The `--set PATH=VALUE` overrides applied to the scenario, in order (`scenario_toml`
    /// holds the result).
    pub overrides: Vec<String>,
    /// Files in the directory, relative paths.
    pub files: Vec<String>,
}

impl Manifest {
    /// A manifest's fields that every kind fills the same way (tool version, git revision,
    /// scenario, end time now, throughput of `runs` runs in `compute_s`); the caller sets the
    /// rest with struct-update syntax.
    pub fn new(kind: &str, scenario: &Scenario, runs: usize, compute_s: f64) -> Manifest {
        let steps = runs as f64 * f64::from(scenario.timing().steps);
        Manifest {
            kind: kind.into(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
            git_revision: GIT_REVISION.into(),
            scenario_name: scenario.name.clone(),
            scenario_toml: scenario.to_toml(),
            seed: 0,
            runs: runs as u32,
            shard: "0/1".into(),
            backend: String::new(),
            adapter: String::new(),
            precision: String::new(),
            start_time: String::new(),
            end_time: jiff::Timestamp::now().to_string(),
            compute_s,
            instance_steps_per_s: steps / compute_s.max(1e-9),
            headline: Vec::new(),
            files: Vec::new(),
            overrides: Vec::new(),
        }
    }
}
