//! Campaigns on the GPU. A batch of consecutive runs goes through the `pipeline` stage (truth,
//! sensors and the four estimators, the steady-window steps folded into each run's
//! accumulators) in dispatches that end at logged times; there the `run` stage takes the SPEC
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

use crate::campaign::{CampaignError, EnsembleStats, Instance, RunRecord, log_times, settings};
use crate::gpu::GpuContext;
use crate::gpu_pipeline::{MekfGpu, PIPELINE_TRACE_WIDTH, PipelineBatch};
use crate::gpu_truth::{Real, real_pod};
use crate::scenario::Scenario;
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::metrics::{HIST_BINS, LogHistogram, Moments};
use attmc_reference::nalgebra::Vector3;
use attmc_reference::params::InstanceParams;
use attmc_reference::run::{self, N_METRICS, RunAcc, RunSettings};
use attmc_shaders::{METRICS, PIPELINE, RUN};
use bytemuck::{Pod, Zeroable};

/// Runs per block of the `metrics` reduction (one invocation folds a block in run order):
/// 64 values × a 9-step binary search stays far below llvmpipe's 65 535-iteration guard, and
/// the partials read back are 6/64 of the metrics they summarise.
pub const REDUCE_BLOCK: u32 = 64;

/// Workspace reals per instance of the `run` stage's NEES solver (a shared constant).
pub const RUN_WORK_REALS: usize = attmc_reference::constants::RUN_WORK as usize;

/// Twin of WGSL `RunUniformGpu` (shaders/shared/run_acc.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunUniformGpu<R> {
    /// Convergence threshold, rad.
    pub convergence_rad: R,
    /// A quiet NaN.
    pub nan: R,
}

/// Twin of WGSL `RunAccGpu` (shaders/shared/run_acc.wgsl): run.rs `RunAcc`, flags and counts
/// as reals.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunAccGpu<R> {
    /// Σ e² of the logged window errors, rad².
    pub sum_sq: [R; 4],
    /// Logged samples in the window.
    pub n_win: [R; 4],
    /// Window maximum, rad.
    pub max_err: [R; 4],
    /// Last logged time at or above the convergence threshold, s.
    pub last_above: [R; 4],
    /// 1 when the latest sample was at or above it.
    pub above_now: [R; 4],
    /// 1 once non-finite.
    pub non_finite: [R; 4],
    /// Σ thesis residual, (e·2 + h)·3 + axis, rad.
    pub mis_sum: [R; 24],
    /// Residual counts, e·2 + h.
    pub mis_n: [R; 8],
    /// Σ squared step-to-step changes of the attitude-error vector, rad².
    pub chat_sum_sq: [R; 4],
    /// Differences in `chat_sum_sq`.
    pub chat_n: [R; 4],
    /// The previous window step's attitude-error vector, e·3 + axis.
    pub prev_err: [R; 12],
    /// 1 where `prev_err` holds one.
    pub has_prev: [R; 4],
}

/// Twin of WGSL `LogUniformGpu` (shaders/run.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LogUniformGpu {
    /// Instances.
    pub count: u32,
    /// The step just reached.
    pub step: u32,
    /// Row of the metrics buffer (logged sample index).
    pub slot: u32,
    /// 1 when `step` is in the steady window.
    pub in_window: u32,
}

/// Twin of WGSL `ReduceUniformGpu` (shaders/metrics.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ReduceUniformGpu {
    /// Instances in the batch.
    pub count: u32,
    /// Instances per block.
    pub block: u32,
    /// Blocks.
    pub n_blocks: u32,
    /// Histogram bins.
    pub hist_bins: u32,
    /// Rows (logged samples × metrics) in this dispatch.
    pub n_rows: u32,
    /// First row of this dispatch.
    pub row0: u32,
    /// Padding.
    pub pad1: u32,
    /// Padding.
    pub pad2: u32,
}

/// Twin of WGSL `MomentsGpu` (shaders/metrics.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MomentsGpu<R> {
    /// Values folded in.
    pub count: R,
    /// Mean.
    pub mean: R,
    /// Σ squared deviations from the mean.
    pub m2: R,
    /// Smallest.
    pub min: R,
    /// Largest.
    pub max: R,
    /// Σ x².
    pub sum_sq: R,
}

real_pod!(RunUniformGpu, RunAccGpu, MomentsGpu);

impl<R: Real> RunUniformGpu<R> {
    /// From a campaign's run settings.
    pub fn new(set: &RunSettings) -> Self {
        Self { convergence_rad: R::from_f64(set.convergence_rad), nan: R::from_f64(f64::NAN) }
    }
}

impl<R: Real> RunAccGpu<R> {
    /// The reference's accumulators, widened to f64.
    pub fn to_run_acc(&self) -> RunAcc {
        let f = |v: R| v.to_f64();
        let mut a = RunAcc::default();
        for e in 0..4 {
            a.sum_sq[e] = f(self.sum_sq[e]);
            a.n_win[e] = f(self.n_win[e]) as u32;
            a.max_err[e] = f(self.max_err[e]);
            a.last_above[e] = f(self.last_above[e]);
            a.above_now[e] = f(self.above_now[e]) != 0.0;
            a.non_finite[e] = f(self.non_finite[e]) != 0.0;
            for h in 0..CALIBRATED_HEADS {
                let b = (e * 2 + h) * 3;
                a.mis_sum[e][h] =
                    Vector3::new(f(self.mis_sum[b]), f(self.mis_sum[b + 1]), f(self.mis_sum[b + 2]));
                a.mis_n[e][h] = f(self.mis_n[e * 2 + h]) as u32;
            }
            a.chat_sum_sq[e] = f(self.chat_sum_sq[e]);
            a.chat_n[e] = f(self.chat_n[e]) as u32;
            a.prev_err[e] = (f(self.has_prev[e]) != 0.0).then(|| {
                Vector3::new(
                    f(self.prev_err[3 * e]),
                    f(self.prev_err[3 * e + 1]),
                    f(self.prev_err[3 * e + 2]),
                )
            });
        }
        a
    }
}

const _: () = assert!(
    CALIBRATED_HEADS == 2 && N_METRICS == 17,
    "WGSL run_acc.wgsl, run.wgsl and metrics.wgsl hard-code this layout"
);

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

/// The device's storage-binding limit, bytes.
fn binding_limit(gpu: &GpuContext) -> u64 {
    gpu.report.max_storage_buffer_binding_size.min(gpu.report.max_buffer_size)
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
    let mut limit = binding_limit(gpu);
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

/// Bytes of a campaign's largest per-instance buffer: the MEKF states, the `run` stage's
/// workspace or the logged metrics.
pub fn largest_per_instance<R: Real>(set: &RunSettings) -> u64 {
    let work = (RUN_WORK_REALS * std::mem::size_of::<R>()) as u64;
    (std::mem::size_of::<MekfGpu<R>>() as u64).max(metrics_bytes_per_run::<R>(set)).max(work)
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

/// Run `runs` of a scenario on the GPU at precision `R`; `progress` is told how many runs are
/// done. Same outputs as [`crate::campaign::run_cpu`].
pub fn run_gpu<R: Real>(
    gpu: &GpuContext,
    scenario: &Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
    o: &GpuOptions,
    progress: impl FnMut(u32),
) -> Result<(EnsembleStats, Vec<RunRecord>), CampaignError> {
    let instances = crate::campaign::instances(scenario, seed, runs)?;
    let (mut stats, records) = run_gpu_instances::<R>(gpu, scenario, seed, instances, 1, o, progress)?;
    Ok((stats.pop().expect("one group"), records))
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
    let stages = Stages {
        pipeline: gpu.pipeline_wg(&PIPELINE, R::PRECISION, o.workgroup_size)?,
        run: gpu.pipeline_wg(&RUN, R::PRECISION, o.workgroup_size)?,
        metrics: gpu.pipeline_wg(&METRICS, R::PRECISION, o.workgroup_size)?,
    };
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
    let gb = PipelineBatch::<R>::new(gpu, &params, 1);
    let metrics = gpu.storage("run.metrics", (n_log * N_METRICS * n * std::mem::size_of::<R>()) as u64);
    let ru = gpu.uniform("run.settings", bytemuck::bytes_of(&RunUniformGpu::<R>::new(set)));
    let work = gpu.storage("run.work", (n * RUN_WORK_REALS * std::mem::size_of::<R>()) as u64);
    let mut step0 = 0;
    while step0 < set.steps {
        let k = chunk.min(set.steps - step0).min(period - step0 % period);
        gb.dispatch(gpu, &st.pipeline, seed, first_run, step0, k, o.workgroup_size, false, window_start)?;
        step0 += k;
        if step0.is_multiple_of(period) {
            let lu = LogUniformGpu {
                count: n as u32,
                step: step0,
                slot: step0 / period - 1,
                in_window: u32::from(step0 >= window_start),
            };
            let lu = gpu.uniform("run.uniform", bytemuck::bytes_of(&lu));
            let mut entries = vec![(0, &lu)];
            entries.extend(gb.run_stage_buffers().into_iter().enumerate().map(|(k, b)| (k as u32 + 1, b)));
            entries.extend([(7, &ru), (8, &metrics), (9, &work)]);
            let bind = gpu.bind(&st.run, &entries);
            gpu.dispatch_1d_wg(&st.run, &bind, n as u32, o.workgroup_size);
        }
    }
    // Summaries: the reference's own code on the accumulators, with the final states' finiteness.
    let accs = gb.read_accs(gpu)?;
    let banks = gb.read_banks(gpu)?;
    let mut excluded = Vec::with_capacity(n);
    for ((inst, acc), bank) in block.into_iter().zip(&accs).zip(&banks) {
        let mut a = acc.to_run_acc();
        a.note_finite(bank);
        let summary = a.summarise(&inst.params, set);
        stats.runs += 1;
        for (e, s) in summary.iter().enumerate() {
            stats.excluded[e] += u64::from(s.diverged);
        }
        // Bit k: metric column k is left out, as EnsembleStats::add leaves it out.
        excluded.push(
            (0..N_METRICS)
                .filter(|&k| summary[run::metric_estimator(k)].diverged)
                .fold(0u32, |b, k| b | 1 << k),
        );
        records.push(RunRecord {
            run: inst.run,
            draws: inst.draws,
            summary,
            mekf_mis_err_arcsec: run::mekf_mis_err(&inst.params, &bank.mekf.mis),
        });
    }
    if n_log > 0 {
        reduce::<R>(gpu, &st.metrics, &metrics, &excluded, n, n_log * N_METRICS, o, stats)?;
    }
    Ok(())
}

/// The `metrics` stage over a batch's metrics buffer (`rows` = logged samples × metrics, each
/// `n` runs), in row ranges whose histograms fit one binding; partials merged into `stats` in
/// block order.
#[allow(clippy::too_many_arguments)]
fn reduce<R: Real>(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    metrics: &wgpu::Buffer,
    excluded: &[u32],
    n: usize,
    rows: usize,
    o: &GpuOptions,
    stats: &mut EnsembleStats,
) -> Result<(), CampaignError> {
    let n_blocks = n.div_ceil(REDUCE_BLOCK as usize);
    let part_bytes = std::mem::size_of::<MomentsGpu<R>>();
    let edges: Vec<R> = LogHistogram::lower_edges().iter().map(|&e| R::from_f64(e)).collect();
    let edges = gpu.storage_init("metrics.edges", bytemuck::cast_slice(&edges));
    let mask = gpu.storage_init("metrics.excluded", bytemuck::cast_slice(excluded));
    // Rows per dispatch: their histograms and partials within one binding (the whole metrics
    // buffer fits one: `batch_size`).
    let per_row = (HIST_BINS * 4).max(n_blocks * part_bytes) as u64;
    let rows_per = (binding_limit(gpu) / per_row).clamp(1, rows as u64) as usize;
    let mut flat: Vec<_> = stats.stats.iter_mut().flat_map(|t| t.iter_mut()).collect();
    let mut row0 = 0;
    while row0 < rows {
        let nr = rows_per.min(rows - row0);
        let u = ReduceUniformGpu {
            count: n as u32,
            block: REDUCE_BLOCK,
            n_blocks: n_blocks as u32,
            hist_bins: HIST_BINS as u32,
            n_rows: nr as u32,
            row0: row0 as u32,
            ..Default::default()
        };
        let ubuf = gpu.uniform("metrics.uniform", bytemuck::bytes_of(&u));
        let partials = gpu.storage("metrics.partials", (nr * n_blocks * part_bytes) as u64);
        let hist = gpu.storage("metrics.hist", (nr * HIST_BINS * 4) as u64);
        let bind = gpu
            .bind(pipeline, &[(0, &ubuf), (1, metrics), (2, &mask), (3, &edges), (4, &partials), (5, &hist)]);
        gpu.dispatch_1d_wg(pipeline, &bind, (nr * n_blocks) as u32, o.workgroup_size);
        let parts: Vec<MomentsGpu<R>> =
            bytemuck::pod_collect_to_vec(&gpu.read(&partials, (nr * n_blocks * part_bytes) as u64)?);
        let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&gpu.read(&hist, (nr * HIST_BINS * 4) as u64)?);
        for r in 0..nr {
            let ms = &mut flat[row0 + r];
            for g in &parts[r * n_blocks..(r + 1) * n_blocks] {
                ms.moments.merge(&Moments {
                    count: g.count.to_f64() as u64,
                    mean: g.mean.to_f64(),
                    m2: g.m2.to_f64(),
                    min: g.min.to_f64(),
                    max: g.max.to_f64(),
                    sum_sq: g.sum_sq.to_f64(),
                });
            }
            for (a, c) in ms.hist.counts.iter_mut().zip(&counts[r * HIST_BINS..(r + 1) * HIST_BINS]) {
                *a += *c;
            }
        }
        row0 += nr;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_shaders::Precision;

    macro_rules! all {
        ($r:ty, $p:expr) => {
            check_layout!(RUN, RunUniformGpu<$r>, "RunUniformGpu", $p, [convergence_rad, nan]);
            // One shared module (run_acc.wgsl) declares it for the pipeline and run stages.
            check_layout!(
                RUN,
                RunAccGpu<$r>,
                "RunAccGpu",
                $p,
                [
                    sum_sq,
                    n_win,
                    max_err,
                    last_above,
                    above_now,
                    non_finite,
                    mis_sum,
                    mis_n,
                    chat_sum_sq,
                    chat_n,
                    prev_err,
                    has_prev,
                ]
            );
            check_layout!(RUN, LogUniformGpu, "LogUniformGpu", $p, [count, step, slot, in_window]);
            check_layout!(
                METRICS,
                ReduceUniformGpu,
                "ReduceUniformGpu",
                $p,
                [count, block, n_blocks, hist_bins, n_rows, row0, pad1, pad2]
            );
            check_layout!(METRICS, MomentsGpu<$r>, "MomentsGpu", $p, [count, mean, m2, min, max, sum_sq]);
        };
    }

    #[test]
    fn host_structs_match_their_wgsl_twins() {
        all!(f32, Precision::F32);
        all!(f64, Precision::F64);
    }

    /// Zeroed accumulators (how the batch allocates them) are the reference's fresh ones.
    #[test]
    fn zeroed_accumulators_are_a_fresh_run_acc() {
        assert_eq!(RunAccGpu::<f32>::zeroed().to_run_acc(), RunAcc::default());
        assert_eq!(RunAccGpu::<f64>::zeroed().to_run_acc(), RunAcc::default());
    }
}
