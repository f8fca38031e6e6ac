//! Campaigns on the GPU. A batch of consecutive runs goes through the `pipeline` stage (truth,
//! sensors and the estimators the campaign runs, composed for them with the controller fed as
//! the scenario says, the steady-window steps folded into each run's accumulators) in dispatches that end at logged times; there the `run` stage takes the SPEC
//! §5 metrics against the GPU's own truth, folds them into the accumulators and keeps them in
//! the batch's metrics buffer. At the end of the batch the host reads the accumulators (a few
//! hundred bytes per run) and makes each run's summary with the reference's own
//! `RunAcc::summarise`; the `metrics` stage then reduces the metrics buffer, leaving out the
//! estimators that diverged, to Welford partials per block of [`REDUCE_BLOCK`] runs and u32
//! histograms, which the host merges in f64 in block order (Chan's update). Nothing per step or
//! per logged time comes back to the host.
//!
//! Determinism: a run's record depends on nothing but its index and parameters; the blocks
//! of the reduction start at the first run of each batch and batches are whole numbers of
//! blocks (but the last), so the statistics are bit-identical however the campaign is cut into
//! batches of at least a block (smaller batches: Chan's rounding, ~1e-16 relative in f64).

use super::bindings;
use super::metrics::{REDUCE_BLOCK, reduce};
use super::pipeline::{MekfGpu, PIPELINE_TRACE_WIDTH, PipelineBatch, Variant};
use super::run_acc::{LogUniformGpu, RUN_WORK_REALS, RunUniformGpu};
use super::{GpuContext, KernelQueue, PipelineRequest, Real};
use crate::campaign::stats::{CampaignError, EnsembleStats, Instance, RunRecord, log_times, settings};
use crate::scenario::Scenario;
use attmc_reference::params::InstanceParams;
use attmc_reference::run::{self, N_METRICS, RunSettings};
use attmc_shaders::{METRICS, PIPELINE, RUN};

/// Most dispatches recorded into one encoder before it is submitted in a campaign batch.
pub const QUEUE_DISPATCHES: u32 = 64;

/// How a GPU campaign is cut up; none of it changes a run's results.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpuOptions {
    /// Most steps per dispatch (dispatches also end at logged times; capped to
    /// `LLVMPIPE_PIPELINE_MAX_STEPS` on llvmpipe).
    pub chunk: u32,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// Most instances per batch (the binding limit may make batches smaller).
    pub max_batch: u32,
    /// Treat the device's storage-binding limit as this many bytes when smaller, for the
    /// per-instance buffers (tests force batching with it).
    pub binding_limit_bytes: Option<u64>,
}

impl Default for GpuOptions {
    fn default() -> Self {
        Self {
            chunk: 256,
            workgroup_size: crate::gpu::DEFAULT_WORKGROUP_SIZE,
            max_batch: 1 << 16,
            binding_limit_bytes: None,
        }
    }
}

/// Bytes of one run's logged metrics (the `run` stage's buffer) at precision `R`.
pub fn metrics_bytes_per_run<R: Real>(set: &RunSettings) -> u64 {
    u64::from(set.steps / set.log_period_steps.max(1)) * N_METRICS as u64 * std::mem::size_of::<R>() as u64
}

/// Instances per batch of the `pipeline` stage alone: `max_batch`, limited so that the MEKF
/// states (the largest per-instance buffer) fit the storage-binding limit.
pub fn pipeline_batch_size<R: Real>(gpu: &GpuContext, o: &GpuOptions) -> Result<u32, CampaignError> {
    let per = (std::mem::size_of::<MekfGpu<R>>() as u64)
        .max((PIPELINE_TRACE_WIDTH * std::mem::size_of::<R>()) as u64);
    fit(gpu, per, o, "")
}

fn fit(gpu: &GpuContext, per: u64, o: &GpuOptions, what: &str) -> Result<u32, CampaignError> {
    let mut limit = gpu.binding_limit();
    if let Some(l) = o.binding_limit_bytes {
        limit = limit.min(l);
    }
    let n = limit / per;
    if n == 0 {
        return Err(CampaignError::TooLarge(format!(
            "one instance needs {per} bytes in one buffer, more than the {limit}-byte storage binding limit{what}"
        )));
    }
    Ok(n.min(u64::from(o.max_batch.max(1))) as u32)
}

/// Bytes of a campaign's largest per-instance buffer: of the estimators run, their states (the
/// MEKF's, with the `run` stage's workspace for its NEES, or the 7-state filters' pair), the
/// truth's parameters and accumulators, or the logged metrics.
pub fn largest_per_instance<R: Real>(set: &RunSettings) -> u64 {
    use attmc_reference::bank::{EKF, KF, MEKF};
    let size = |b: usize| b as u64;
    let e = set.estimators;
    let mut per = metrics_bytes_per_run::<R>(set)
        .max(size(std::mem::size_of::<super::TruthParamsGpu<R>>()))
        .max(size(std::mem::size_of::<super::RunAccGpu<R>>()));
    if e.has(MEKF) {
        per = per
            .max(size(std::mem::size_of::<MekfGpu<R>>()))
            .max(size(RUN_WORK_REALS * std::mem::size_of::<R>()));
    }
    if e.has(KF) || e.has(EKF) {
        per = per.max(size(2 * std::mem::size_of::<super::Filter7Gpu<R>>()));
    }
    per
}

/// Instances per batch of a campaign: `max_batch`, limited so that
/// [`largest_per_instance`] fits the binding limit, and rounded down to whole
/// [`REDUCE_BLOCK`]s when it holds one.
pub fn batch_size<R: Real>(
    gpu: &GpuContext,
    set: &RunSettings,
    o: &GpuOptions,
) -> Result<u32, CampaignError> {
    let per = largest_per_instance::<R>(set);
    let n = fit(gpu, per, o, "; log less often (log_interval_s) or run shorter")?;
    Ok(if n >= REDUCE_BLOCK { n / REDUCE_BLOCK * REDUCE_BLOCK } else { n })
}

/// Run the given instances (parameters possibly edited, e.g. by a sweep or a test) on the GPU
/// in one campaign; statistics per group, records in instance order. Each run uses its own
/// index's random streams; a batch is a block of instances of one group with consecutive run
/// indices.
pub fn run_gpu_instances<R: Real>(
    gpu: &GpuContext,
    scenario: &Scenario,
    seed: u64,
    instances: Vec<Instance>,
    groups: usize,
    o: &GpuOptions,
    mut progress: impl FnMut(u32),
) -> Result<(Vec<EnsembleStats>, Vec<RunRecord>), CampaignError> {
    let set = settings(scenario);
    let variant = Variant::of(&set);
    let defines = variant.defines();
    let request = |stage, defines| PipelineRequest {
        stage,
        precision: R::PRECISION,
        workgroup_size: o.workgroup_size,
        defines,
    };
    let [pipeline, run, metrics]: [wgpu::ComputePipeline; 3] = gpu
        .pipelines_variant(&[
            request(&PIPELINE, &defines),
            request(&RUN, &defines),
            request(&METRICS, attmc_shaders::FULL),
        ])?
        .try_into()
        .expect("three pipelines");
    let stages = Stages { pipeline, run, metrics };
    let batch = batch_size::<R>(gpu, &set, o)? as usize;
    let mut stats = vec![EnsembleStats::new(log_times(scenario, &set)); groups];
    let mut records = Vec::with_capacity(instances.len());
    let mut done = 0;
    let mut rest = instances.into_iter().peekable();
    while rest.peek().is_some() {
        // The next block of consecutive run indices of one group, at most `batch` long.
        let mut block: Vec<Instance> = Vec::new();
        while let Some(next) = rest.peek() {
            if block.len() == batch
                || block.last().is_some_and(|l| l.run + 1 != next.run || l.group != next.group)
            {
                break;
            }
            block.push(rest.next().expect("peeked"));
        }
        let group = block[0].group;
        done += block.len() as u32;
        run_batch::<R>(gpu, &stages, &set, seed, block, o, &mut stats[group], &mut records)?;
        progress(done);
    }
    Ok((stats, records))
}

/// The three compiled stages of a campaign.
struct Stages {
    pipeline: wgpu::ComputePipeline,
    run: wgpu::ComputePipeline,
    metrics: wgpu::ComputePipeline,
}

/// One batch: step it to the end with the metrics taken at logged times, summarise its runs,
/// reduce its metrics into `stats` and append its records.
#[allow(clippy::too_many_arguments)]
fn run_batch<R: Real>(
    gpu: &GpuContext,
    st: &Stages,
    set: &RunSettings,
    seed: u64,
    block: Vec<Instance>,
    o: &GpuOptions,
    stats: &mut EnsembleStats,
    records: &mut Vec<RunRecord>,
) -> Result<(), CampaignError> {
    let n = block.len();
    let first_run = block[0].run;
    let params: Vec<InstanceParams> = block.iter().map(|i| i.params).collect();
    let chunk = gpu.pipeline_chunk(o.chunk);
    let window_start = run::window_start(set);
    let period = set.log_period_steps.max(1);
    let n_log = (set.steps / period) as usize;
    let variant = Variant::of(set);
    let gb = PipelineBatch::<R>::for_variant(gpu, &params, 1, variant);
    let metrics = gpu.storage("run.metrics", (n_log * N_METRICS * n * std::mem::size_of::<R>()) as u64);
    let ru = gpu.constants("run.settings", bytemuck::bytes_of(&RunUniformGpu::<R>::new(set)));
    // The MEKF's NEES workspace, only where the MEKF is run.
    let has_mekf = variant.estimators.has(attmc_reference::bank::MEKF);
    let work =
        has_mekf.then(|| gpu.storage("run.work", (n * RUN_WORK_REALS * std::mem::size_of::<R>()) as u64));
    // The pipeline chunks and run stages recorded into one encoder, submitted every
    // QUEUE_DISPATCHES dispatches (bounded memory for their constants and bind groups).
    let mut q = KernelQueue::new(gpu);
    let mut step0 = 0;
    while step0 < set.steps {
        if crate::campaign::stats::stop_requested() {
            return Err(CampaignError::Interrupted);
        }
        let k = chunk.min(set.steps - step0).min(period - step0 % period);
        gb.record(&mut q, &st.pipeline, seed, first_run, step0, k, o.workgroup_size, false, window_start);
        step0 += k;
        if step0.is_multiple_of(period) {
            let lu = LogUniformGpu {
                count: n as u32,
                step: step0,
                slot: step0 / period - 1,
                in_window: u32::from(step0 >= window_start),
            };
            let lu = gpu.constants("run.uniform", bytemuck::bytes_of(&lu));
            use bindings::run as b;
            let mut entries = vec![(b::lu, &lu)];
            entries.extend(gb.run_stage_buffers());
            entries.extend([(b::ru, &ru), (b::metrics, &metrics)]);
            entries.extend(work.iter().map(|w| (b::work, w)));
            let bind = gpu.bind(&st.run, &entries);
            q.dispatch(&st.run, &bind, n as u32, o.workgroup_size);
        }
        if q.len() >= QUEUE_DISPATCHES {
            q.submit();
        }
    }
    q.submit();
    // Summaries: the reference's own code on the accumulators, with the final states' finiteness.
    let accs = gb.read_accs(gpu)?;
    let banks = gb.read_banks(gpu, &params)?;
    let mut excluded = Vec::with_capacity(n);
    for ((inst, acc), bank) in block.into_iter().zip(&accs).zip(&banks) {
        let mut a = acc.to_run_acc();
        a.note_finite(bank, set);
        let summary = a.summarise(&inst.params, set);
        stats.runs += 1;
        for (e, s) in summary.iter().enumerate() {
            stats.excluded[e] += u64::from(s.diverged);
        }
        // Bit s: the columns of slot s (run.rs `metric_estimator`) are left out, as
        // EnsembleStats::add leaves them out.
        excluded
            .push(summary.iter().enumerate().filter(|(_, s)| s.diverged).fold(0u32, |b, (e, _)| b | 1 << e));
        records.push(RunRecord {
            run: inst.run,
            draws: inst.draws,
            summary,
            mekf_mis_err_arcsec: if has_mekf {
                run::mekf_mis_err(&inst.params, &bank.mekf.mis)
            } else {
                [[f64::NAN; 3]; attmc_reference::mekf::CALIBRATED_HEADS]
            },
        });
    }
    if n_log > 0 {
        reduce::<R>(gpu, &st.metrics, &metrics, &excluded, n, n_log * N_METRICS, o, stats)?;
    }
    Ok(())
}
