//! Campaigns on the CPU reference: N runs of a scenario in parallel (rayon), their per-run
//! summaries, and the ensemble statistics per logged time × estimator × metric (SPEC §5).
//! Statistics are accumulated in run order, so a campaign's numbers do not depend on threads.

use crate::scenario::{Draws, Scenario, ScenarioError};
use attmc_reference::bank::NAMES;
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::metrics::MetricStats;
use attmc_reference::run::{self, EstimatorSummary, N_METRICS, RunOutput, RunSettings};
use rayon::prelude::*;

/// One run's record for `runs.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    /// Run index.
    pub run: u32,
    /// What it drew for each dispersed parameter.
    pub draws: Draws,
    /// Per estimator.
    pub summary: [EstimatorSummary; 4],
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
    /// Runs excluded per estimator because they diverged.
    pub excluded: [u64; 4],
    /// Runs accumulated.
    pub runs: u64,
}

impl EnsembleStats {
    /// Empty statistics over `times_s`.
    pub fn new(times_s: Vec<f64>) -> Self {
        let n = times_s.len();
        Self { times_s, stats: vec![vec![MetricStats::default(); N_METRICS]; n], excluded: [0; 4], runs: 0 }
    }

    /// Add one run; a diverged estimator's values are counted as excluded, never averaged in.
    pub fn add(&mut self, out: &RunOutput) {
        self.runs += 1;
        for e in 0..4 {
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
        for e in 0..4 {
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
    }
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

/// Run `runs` of a scenario on the CPU; `progress` is told how many runs are done.
pub fn run_cpu(
    scenario: &Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
    progress: impl FnMut(u32),
) -> Result<(EnsembleStats, Vec<RunRecord>), ScenarioError> {
    let (mut stats, records) =
        run_cpu_instances(scenario, seed, instances(scenario, seed, runs)?, 1, progress);
    Ok((stats.pop().expect("one group"), records))
}

/// Run the given instances on the CPU (timing from `scenario`); statistics per group
/// (`groups` of them), records in instance order. Statistics are folded in instance order.
pub fn run_cpu_instances(
    scenario: &Scenario,
    seed: u64,
    instances: Vec<Instance>,
    groups: usize,
    mut progress: impl FnMut(u32),
) -> (Vec<EnsembleStats>, Vec<RunRecord>) {
    let set = settings(scenario);
    let mut stats = vec![EnsembleStats::new(log_times(scenario, &set)); groups];
    let mut records = Vec::with_capacity(instances.len());
    // Bounded memory: a batch of runs in parallel, folded in instance order.
    let batch = (rayon::current_num_threads() * 4).max(1);
    let mut done = 0;
    for block in instances.chunks(batch) {
        let outs: Vec<RunOutput> =
            block.par_iter().map(|i| run::simulate(&i.params, seed, i.run, &set)).collect();
        for (i, out) in block.iter().zip(outs) {
            stats[i.group].add(&out);
            records.push(RunRecord {
                run: i.run,
                draws: i.draws.clone(),
                summary: out.summary,
                mekf_mis_err_arcsec: out.mekf_mis_err_arcsec,
            });
        }
        done += block.len() as u32;
        progress(done);
    }
    (stats, records)
}

/// Headline figures per estimator over a campaign's runs (non-diverged ones); `manifest.json`
/// stores them as they are (serde_json writes NaN as null).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Headline {
    /// Estimator name.
    pub estimator: &'static str,
    /// Runs.
    pub runs: usize,
    /// Diverged runs.
    pub diverged: usize,
    /// Mean over runs of the steady-state RMS attitude error, arcsec.
    pub att_rms_mean_arcsec: f64,
    /// 95th percentile over runs of the steady-state RMS attitude error, arcsec.
    pub att_rms_p95_arcsec: f64,
    /// Median convergence time, s (NaN if fewer than half converged).
    pub convergence_median_s: f64,
    /// Runs that never converged below the threshold.
    #[serde(skip)]
    pub not_converged: usize,
    /// Mean over runs of the chattering measure (SPEC §5 extension, `EstimatorSummary`), arcsec.
    pub chatter_mean_arcsec: f64,
    /// RMS per axis over runs and heads of the thesis-method misalignment error, arcsec.
    pub thesis_mis_rms_arcsec: f64,
    /// RMS per axis over runs and heads of the MEKF misalignment error, arcsec (MEKF only).
    pub mekf_mis_rms_arcsec: f64,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * p).round() as usize;
    v[i]
}

/// Headline figures of a campaign.
pub fn headline(records: &[RunRecord]) -> Vec<Headline> {
    (0..4)
        .map(|e| {
            let ok: Vec<&RunRecord> = records.iter().filter(|r| !r.summary[e].diverged).collect();
            let mut rms: Vec<f64> = ok.iter().map(|r| r.summary[e].att_rms_arcsec).collect();
            let mut conv: Vec<f64> = ok.iter().map(|r| r.summary[e].convergence_s).collect();
            let not_converged = conv.iter().filter(|c| c.is_nan()).count();
            let conv_median = if not_converged * 2 > conv.len() {
                f64::NAN
            } else {
                conv.iter_mut().for_each(|c| {
                    if c.is_nan() {
                        *c = f64::INFINITY
                    }
                });
                percentile(&mut conv, 0.5)
            };
            let sq = |vals: &mut dyn Iterator<Item = f64>| {
                let (s, n) = vals.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
                if n == 0 { f64::NAN } else { (s / n as f64).sqrt() }
            };
            let thesis =
                sq(&mut ok.iter().flat_map(|r| r.summary[e].thesis_mis_err_arcsec.iter().flatten().copied()));
            let mekf = if e == attmc_reference::bank::MEKF {
                sq(&mut ok.iter().flat_map(|r| r.mekf_mis_err_arcsec.iter().flatten().copied()))
            } else {
                f64::NAN
            };
            let mean = if rms.is_empty() { f64::NAN } else { rms.iter().sum::<f64>() / rms.len() as f64 };
            let chat: Vec<f64> =
                ok.iter().map(|r| r.summary[e].chatter_arcsec).filter(|c| c.is_finite()).collect();
            let chatter =
                if chat.is_empty() { f64::NAN } else { chat.iter().sum::<f64>() / chat.len() as f64 };
            Headline {
                estimator: NAMES[e],
                runs: records.len(),
                diverged: records.len() - ok.len(),
                att_rms_mean_arcsec: mean,
                att_rms_p95_arcsec: percentile(&mut rms, 0.95),
                convergence_median_s: conv_median,
                not_converged,
                chatter_mean_arcsec: chatter,
                thesis_mis_rms_arcsec: thesis,
                mekf_mis_rms_arcsec: mekf,
            }
        })
        .collect()
}

/// `gpu`, or else the adapter opened into `owned` (the best one, as `GpuContext::new` picks).
fn given_or_opened<'a>(
    gpu: Option<&'a crate::gpu::GpuContext>,
    owned: &'a mut Option<crate::gpu::GpuContext>,
) -> Result<&'a crate::gpu::GpuContext, CampaignError> {
    match gpu {
        Some(g) => Ok(g),
        None => Ok(owned.insert(crate::gpu::GpuContext::new()?)),
    }
}

/// Where a campaign runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The WGSL pipeline on the selected adapter (a real GPU first, then software Vulkan).
    Gpu,
    /// The f64 reference on all CPU cores.
    Cpu,
}

/// A Monte Carlo campaign: a scenario, the runs, the seed, where and at what precision it runs.
/// Run i of seed s gives the same result whichever batch, shard or backend computes it (to
/// rounding between precisions and backends).
#[derive(Clone, Debug)]
pub struct Campaign {
    /// The scenario.
    pub scenario: Scenario,
    /// Run indices.
    pub runs: std::ops::Range<u32>,
    /// Campaign seed.
    pub seed: u64,
    /// Backend.
    pub backend: Backend,
    /// GPU precision (the CPU backend is always f64).
    pub precision: attmc_shaders::Precision,
    /// How the GPU work is cut up (never changes results).
    pub gpu_options: crate::gpu_campaign::GpuOptions,
}

/// What a campaign produced.
#[derive(Clone, Debug)]
pub struct CampaignOutput {
    /// Ensemble statistics per logged time.
    pub stats: EnsembleStats,
    /// Per-run records, in run order.
    pub records: Vec<RunRecord>,
    /// Where it ran: the adapter's name, or "reference (N threads)".
    pub device: String,
    /// The arithmetic precision used.
    pub precision: attmc_shaders::Precision,
}

impl Campaign {
    /// `runs` runs of `scenario` with seed 1 on the GPU in f32.
    pub fn new(scenario: Scenario, runs: u32) -> Self {
        Self {
            scenario,
            runs: 0..runs,
            seed: 1,
            backend: Backend::Gpu,
            precision: attmc_shaders::Precision::F32,
            gpu_options: Default::default(),
        }
    }

    /// The full per-step trace of run `run` (its random streams are run `run`'s of this seed)
    /// on this campaign's backend and precision. On the GPU the run is advanced alone with the
    /// pipeline's trace on: a run's results do not depend on the runs beside it, the chunk
    /// length or the workgroup size (tests/integration/gpu_trace.rs checks this bit for bit);
    /// on the CPU by the reference's `simulate_traced`.
    pub fn trace(
        &self,
        gpu: Option<&crate::gpu::GpuContext>,
        run: u32,
    ) -> Result<crate::trace::RunTrace, CampaignError> {
        use crate::trace::{RunTrace, TraceStep};
        let (p, _) = self.scenario.instance(self.seed, run)?;
        let set = settings(&self.scenario);
        match self.backend {
            Backend::Cpu => {
                let mut steps = Vec::with_capacity(set.steps as usize);
                run::simulate_traced(&p, self.seed, run, &set, |v| steps.push(TraceStep::from_view(&p, v)));
                Ok(RunTrace { run, precision: attmc_shaders::Precision::F64, steps })
            }
            Backend::Gpu => {
                let mut owned = None;
                let gpu = given_or_opened(gpu, &mut owned)?;
                use crate::gpu_pipeline::{PIPELINE_TRACE_WIDTH, run_pipeline};
                let o = &self.gpu_options;
                let d = crate::gpu_truth::Dispatch {
                    steps: set.steps,
                    chunk: o.chunk,
                    workgroup_size: o.workgroup_size,
                };
                let one = std::slice::from_ref(&p);
                let t = match self.precision {
                    attmc_shaders::Precision::F32 => run_pipeline::<f32>(gpu, one, self.seed, run, d, true)?,
                    attmc_shaders::Precision::F64 => run_pipeline::<f64>(gpu, one, self.seed, run, d, true)?,
                };
                let steps = t
                    .trace
                    .chunks(PIPELINE_TRACE_WIDTH)
                    .enumerate()
                    .map(|(j, rec)| TraceStep::from_pipeline_record(&p, j as u32 + 1, rec))
                    .collect();
                Ok(RunTrace { run, precision: self.precision, steps })
            }
        }
    }

    /// Run it; `gpu` is the adapter to use (opened here when `None` and the backend is GPU);
    /// `progress` is told how many runs are done.
    pub fn run(
        &self,
        gpu: Option<&crate::gpu::GpuContext>,
        progress: impl FnMut(u32),
    ) -> Result<CampaignOutput, CampaignError> {
        match self.backend {
            Backend::Cpu => {
                let (stats, records) = run_cpu(&self.scenario, self.seed, self.runs.clone(), progress)?;
                Ok(CampaignOutput {
                    stats,
                    records,
                    device: format!("reference ({} threads)", rayon::current_num_threads()),
                    precision: attmc_shaders::Precision::F64,
                })
            }
            Backend::Gpu => {
                let mut owned = None;
                let gpu = given_or_opened(gpu, &mut owned)?;
                use crate::gpu_campaign::run_gpu;
                let (s, r, o) = (&self.scenario, self.runs.clone(), &self.gpu_options);
                let (stats, records) = match self.precision {
                    attmc_shaders::Precision::F32 => run_gpu::<f32>(gpu, s, self.seed, r, o, progress)?,
                    attmc_shaders::Precision::F64 => run_gpu::<f64>(gpu, s, self.seed, r, o, progress)?,
                };
                Ok(CampaignOutput {
                    stats,
                    records,
                    device: gpu.report.name.clone(),
                    precision: self.precision,
                })
            }
        }
    }
}
