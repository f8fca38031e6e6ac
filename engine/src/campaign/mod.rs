//! Monte Carlo campaigns: N runs of a scenario on a backend ([`Campaign`]), their ensemble
//! statistics and per-run records, the headline figures, and campaigns run into a directory
//! in checkpointed blocks ([`Job`]), resumable after a kill and mergeable across shards.

mod headline;
mod job;
mod state;
pub(crate) mod stats;

pub use crate::backend::Backend;
pub use headline::{EXACT_ORDER_STATISTICS, Headline, HeadlineAcc, headline};
pub use job::{
    CPU_BLOCK_INSTANCE_STEPS, Finished, Job, Merged, default_block_runs, finish, merge, overrides,
};
pub use state::{
    CAMPAIGN_FILE, Identity, JobError, PARTIAL_DIR, STATE_FORMAT, Shard, State, StoredStats, checkpoint,
    read_state, write_state,
};
pub use stats::{
    CampaignError, EnsembleStats, Instance, RunRecord, clear_stop, instances, log_times, request_stop,
    settings, stop_requested,
};

use crate::backend::{self, Engine};
use crate::gpu::{GpuContext, GpuOptions};
use crate::output::trace::RunTrace;
use crate::scenario::Scenario;
use attmc_shaders::Precision;

/// A Monte Carlo campaign: a scenario, the runs, the seed, where and at what precision it runs.
/// Run i of seed s gives the same result whichever batch, shard or backend computes it (to
/// rounding between precisions and backends).
///
/// ```
/// use attmc::{Backend, Campaign, Scenario};
/// let mut scenario = Scenario::load("thesis-case1").unwrap();
/// scenario.duration_s = 2.0;
/// let mut campaign = Campaign::new(scenario, 2);
/// campaign.backend = Backend::Cpu;
/// let out = campaign.run(None, |_| {}).unwrap();
/// assert_eq!(out.records.len(), 2);
/// assert_eq!(out.stats.runs, 2);
/// assert!(out.device.starts_with("reference"));
/// ```
#[derive(Clone, Debug)]
pub struct Campaign {
    /// The scenario.
    pub scenario: Scenario,
    /// Run indices.
    pub runs: std::ops::Range<u32>,
    /// Campaign seed.
    pub seed: u64,
    /// Backend (`Auto` is resolved when the campaign runs).
    pub backend: Backend,
    /// GPU precision (the CPU backend is always f64).
    pub precision: Precision,
    /// How the GPU work is cut up (never changes results).
    pub gpu_options: GpuOptions,
}

/// What a campaign produced.
#[derive(Clone, Debug)]
pub struct CampaignResult {
    /// Ensemble statistics per logged time.
    pub stats: EnsembleStats,
    /// Per-run records, in run order.
    pub records: Vec<RunRecord>,
    /// Where it ran: the adapter's name, or "reference (N threads)".
    pub device: String,
    /// The arithmetic precision used.
    pub precision: Precision,
}

impl Campaign {
    /// `runs` runs of `scenario` with seed 1 on the GPU in f32.
    pub fn new(scenario: Scenario, runs: u32) -> Self {
        Self {
            scenario,
            runs: 0..runs,
            seed: 1,
            backend: Backend::Gpu,
            precision: Precision::F32,
            gpu_options: Default::default(),
        }
    }

    /// This campaign's engine: on `gpu` when given, else on an adapter opened into `owned`
    /// (`Auto` resolved as [`Backend::resolve`] does).
    pub fn engine<'a>(
        &self,
        gpu: Option<&'a GpuContext>,
        owned: &'a mut Option<GpuContext>,
    ) -> Result<Box<dyn Engine + 'a>, CampaignError> {
        let work = backend::Workload::of(&self.scenario, self.runs.len() as u64, self.precision);
        let (backend, gpu) = match (self.backend, gpu) {
            (Backend::Cpu, _) => (self.backend, gpu),
            (b, Some(g)) => (b.with(Some(g), Some(&work)), gpu),
            (b, None) => {
                let r = b.resolve(&work)?;
                *owned = r.gpu;
                (r.backend, owned.as_ref())
            }
        };
        backend::engine(backend, self.precision, self.gpu_options, gpu)
    }

    /// The full per-step trace of run `run` (its random streams are run `run`'s of this seed)
    /// on this campaign's backend and precision.
    pub fn trace(&self, gpu: Option<&GpuContext>, run: u32) -> Result<RunTrace, CampaignError> {
        let mut owned = None;
        self.engine(gpu, &mut owned)?.trace(&self.scenario, self.seed, run)
    }

    /// Run it; `gpu` is the adapter to use (opened here when `None` and the backend needs
    /// one); `progress` is told how many runs are done.
    pub fn run(
        &self,
        gpu: Option<&GpuContext>,
        progress: impl FnMut(u32),
    ) -> Result<CampaignResult, CampaignError> {
        let mut owned = None;
        let engine = self.engine(gpu, &mut owned)?;
        self.run_on(engine.as_ref(), progress)
    }

    /// Run it on `engine` (whatever this campaign's backend field says).
    pub fn run_on(
        &self,
        engine: &dyn Engine,
        mut progress: impl FnMut(u32),
    ) -> Result<CampaignResult, CampaignError> {
        let instances = instances(&self.scenario, self.seed, self.runs.clone())?;
        let (mut stats, records) = engine.run(&self.scenario, self.seed, instances, 1, &mut progress)?;
        Ok(CampaignResult {
            stats: stats.pop().expect("one group"),
            records,
            device: engine.device(),
            precision: engine.precision(),
        })
    }
}
