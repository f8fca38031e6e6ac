//! What a campaign is made of and what it yields: its instances, the SPEC §5 run settings and
//! logged times, one record per run for `runs.csv`, and the ensemble statistics per logged time
//! × estimator × metric (parts of a campaign merge exactly), and a campaign's errors. The GPU
//! path imports only this file of `campaign/`, so backend/ → gpu/ → here has no circle.

use crate::scenario::{Draws, Scenario, ScenarioError};
use attmc_reference::bank::SLOTS;
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::metrics::MetricStats;
use attmc_reference::run::{self, EstimatorSummary, N_METRICS, RunOutput, RunSettings};

/// One run's record for `runs.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// Run index.
    pub run: u32,
    /// What it drew for each dispersed parameter.
    pub draws: Draws,
    /// Per slot (the four estimators, then the controller; the estimators not run hold
    /// `EstimatorSummary::NONE`).
    pub summary: [EstimatorSummary; SLOTS],
    /// MEKF misalignment error at the end per head and axis, arcsec.
    pub mekf_mis_err_arcsec: [[f64; 3]; CALIBRATED_HEADS],
}

/// Ensemble statistics of a campaign (or of a part of one; parts merge exactly).
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleStats {
    /// Logged times, s.
    pub times_s: Vec<f64>,
    /// Per logged time, per metric column.
    pub stats: Vec<Vec<MetricStats>>,
    /// Runs excluded per slot (estimator, controller) because they diverged.
    pub excluded: [u64; SLOTS],
    /// Runs accumulated.
    pub runs: u64,
}

impl EnsembleStats {
    /// Empty statistics over `times_s`.
    pub fn new(times_s: Vec<f64>) -> Self {
        let n = times_s.len();
        Self {
            times_s,
            stats: vec![vec![MetricStats::default(); N_METRICS]; n],
            excluded: [0; SLOTS],
            runs: 0,
        }
    }

    /// Add one run; a diverged estimator's values are counted as excluded, never averaged in.
    pub fn add(&mut self, out: &RunOutput) {
        self.runs += 1;
        for e in 0..SLOTS {
            if out.summary[e].diverged {
                self.excluded[e] += 1;
            }
        }
        for (t, row) in out.metrics.iter().enumerate() {
            for (k, v) in row.iter().enumerate() {
                if !out.summary[run::metric_estimator(k)].diverged {
                    self.stats[t][k].push(*v);
                }
            }
        }
    }

    /// Merge another part (same scenario and times).
    pub fn merge(&mut self, o: &EnsembleStats) {
        for (a, b) in self.stats.iter_mut().zip(&o.stats) {
            for (x, y) in a.iter_mut().zip(b) {
                x.merge(y);
            }
        }
        for e in 0..SLOTS {
            self.excluded[e] += o.excluded[e];
        }
        self.runs += o.runs;
    }
}

/// The SPEC §5 settings of a scenario's runs.
pub fn settings(s: &Scenario) -> RunSettings {
    let t = s.timing();
    RunSettings {
        steps: t.steps,
        log_period_steps: t.log_period_steps,
        steady_fraction: 0.2,
        convergence_rad: 0.01f64.to_radians(),
        divergence_rad: 10f64.to_radians(),
        estimators: s.estimator_set(),
        feedback: s.control.feedback.estimator().map(|e| e.index()),
    }
}

/// Logged times of a scenario's runs, s.
pub fn log_times(scenario: &Scenario, set: &RunSettings) -> Vec<f64> {
    (1..=set.steps / set.log_period_steps)
        .map(|i| f64::from(i * set.log_period_steps) * scenario.dt_s)
        .collect()
}

/// One instance of a campaign: its run index (which selects its random streams), the group its
/// statistics go to (a sweep point; 0 in a plain campaign), its parameters and its draws.
#[derive(Clone, Debug)]
pub struct Instance {
    /// Run index.
    pub run: u32,
    /// Statistics group.
    pub group: usize,
    /// Parameters.
    pub params: attmc_reference::params::InstanceParams,
    /// What it drew for each dispersed parameter.
    pub draws: Draws,
}

/// The instances of runs `runs` of a scenario, all in group 0.
pub fn instances(
    scenario: &Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
) -> Result<Vec<Instance>, ScenarioError> {
    runs.map(|r| {
        scenario.instance(seed, r).map(|(params, draws)| Instance { run: r, group: 0, params, draws })
    })
    .collect()
}

/// Errors of a campaign.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The scenario could not be instantiated.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The GPU failed.
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    /// One instance does not fit the device's buffer limits.
    #[error("{0}")]
    TooLarge(String),
    /// Writing a result file failed.
    #[error("{0}")]
    Io(String),
    /// A stop was requested ([`request_stop`]: SIGINT or SIGTERM in the CLI) and the work
    /// ended early; nothing of the unfinished part was kept.
    #[error("interrupted")]
    Interrupted,
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ask every running campaign to stop at its next check (between the CPU's parallel chunks of
/// runs, between the GPU's logged samples); async-signal-safe, for a signal handler.
pub fn request_stop() {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Withdraw a stop request, before a new campaign in a process whose earlier one was stopped
/// (a notebook after Ctrl-C); the CLI never needs it.
pub fn clear_stop() {
    STOP.store(false, std::sync::atomic::Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::SeqCst)
}
