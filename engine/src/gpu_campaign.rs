//! Campaigns on the GPU. The `pipeline` stage advances a batch of instances (truth, sensors and
//! the four estimators) in dispatches that end at logged times; there the estimator banks are
//! read back and the SPEC §5 metrics are taken on the host with the reference's own
//! `metrics_at` against the f64 reference truth, which the host advances alongside (the same
//! random streams; the GPU's f64 truth is bit-identical to it). In the steady window the GPU
//! traces every step's estimates for the thesis misalignment residual. Statistics are
//! accumulated in run order exactly as [`crate::campaign::run_cpu`] does.
//!
//! Not on the device yet (measured and noted in the engine issue): the metrics, the summary
//! accumulators and the ensemble reduction. A fused kernel holding them made llvmpipe's JIT
//! take more than 10 minutes; see docs/gpu.md.

use crate::campaign::{CampaignError, EnsembleStats, Instance, RunRecord, log_times, settings};
use crate::gpu::GpuContext;
use crate::gpu_pipeline::{PIPELINE_TRACE_WIDTH, PipelineBatch};
use crate::gpu_truth::Real;
use crate::scenario::Scenario;
use attmc_reference::params::InstanceParams;
use attmc_reference::quaternion::Quat;
use attmc_reference::run::{self, N_METRICS, RunAcc, RunOutput};
use attmc_reference::truth::{self, RunStreams, TruthState};
use attmc_shaders::PIPELINE;
use rayon::prelude::*;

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
    /// Treat the device's storage-binding limit as this many bytes when smaller (tests force
    /// batching with it).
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

/// Instances per batch: `max_batch`, limited so that the largest per-instance buffer (the
/// MEKF states, or the window trace) fits the storage-binding limit.
pub fn batch_size<R: Real>(gpu: &GpuContext, chunk: u32, o: &GpuOptions) -> Result<u32, CampaignError> {
    let mut limit = gpu.report.max_storage_buffer_binding_size.min(gpu.report.max_buffer_size);
    if let Some(l) = o.binding_limit_bytes {
        limit = limit.min(l);
    }
    let mekf = std::mem::size_of::<crate::gpu_pipeline::MekfGpu<R>>() as u64;
    let trace = u64::from(chunk) * (PIPELINE_TRACE_WIDTH * std::mem::size_of::<R>()) as u64;
    let per = mekf.max(trace);
    let fit = limit / per;
    if fit == 0 {
        return Err(CampaignError::TooLarge(format!(
            "one instance needs {per} bytes in one buffer, more than the {limit}-byte binding limit"
        )));
    }
    Ok(fit.min(u64::from(o.max_batch.max(1))) as u32)
}

/// The state one run carries on the host.
struct HostRun {
    run: u32,
    group: usize,
    p: InstanceParams,
    rng: RunStreams,
    s: TruthState,
    acc: RunAcc,
    /// Metric rows and times of the logged samples so far.
    metrics: Vec<[f64; N_METRICS]>,
    times_s: Vec<f64>,
}

/// Estimates q̂ of KF, EKF, SMO, MEKF in one trace record (layout of WGSL pipeline.wgsl).
fn trace_estimates(rec: &[f64]) -> (Quat, Quat, Quat, Option<Quat>) {
    let q = |k: usize| Quat([rec[k], rec[k + 1], rec[k + 2], rec[k + 3]]);
    (q(0), q(7), q(14), (rec[28] != 0.0).then(|| q(21)))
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
/// index's random streams; a batch is a block of instances with consecutive run indices.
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
    let pipeline = gpu.pipeline_wg(&PIPELINE, R::PRECISION, o.workgroup_size)?;
    let chunk = gpu.pipeline_chunk(o.chunk);
    let batch = batch_size::<R>(gpu, chunk, o)? as usize;
    let window_start = run::window_start(&set);
    let period = set.log_period_steps.max(1);
    let mut stats = vec![EnsembleStats::new(log_times(scenario, &set)); groups];
    let mut records = Vec::with_capacity(instances.len());
    let mut done = 0;
    let mut rest = instances.into_iter().peekable();
    while rest.peek().is_some() {
        // The next block of consecutive run indices, at most `batch` long.
        let mut block: Vec<Instance> = Vec::new();
        while let Some(next) = rest.peek() {
            if block.len() == batch || block.last().is_some_and(|l| l.run + 1 != next.run) {
                break;
            }
            block.push(rest.next().expect("peeked"));
        }
        let first_run = block[0].run;
        let mut draws = Vec::with_capacity(block.len());
        let mut host = Vec::with_capacity(block.len());
        for Instance { run: r, group, params: p, draws: d } in block {
            draws.push(d);
            let s = truth::initial_state(&p);
            let (acc, metrics, times_s) = (RunAcc::default(), Vec::new(), Vec::new());
            host.push(HostRun { run: r, group, rng: RunStreams::new(seed, r), s, acc, metrics, times_s, p });
        }
        let params: Vec<InstanceParams> = host.iter().map(|h| h.p).collect();
        let gb = PipelineBatch::<R>::new(gpu, &params, chunk);
        let mut step0 = 0;
        while step0 < set.steps {
            let k = chunk.min(set.steps - step0).min(period - step0 % period);
            let traced = step0 + k >= window_start;
            let tr = gb.dispatch(gpu, &pipeline, seed, first_run, step0, k, o.workgroup_size, traced)?;
            // The host truth over the same steps, and the window residuals from the trace.
            host.par_iter_mut().enumerate().for_each(|(i, h)| {
                for j in 0..k as usize {
                    let u = truth::control_torque(&h.p, &h.s, None);
                    let meas = truth::step(&h.p, &mut h.s, &u, &h.rng);
                    if h.s.step >= window_start {
                        let rec = &tr[(i * k as usize + j) * PIPELINE_TRACE_WIDTH..][..PIPELINE_TRACE_WIDTH];
                        let (kf, ekf, smo, mekf) = trace_estimates(rec);
                        let t = truth::time_of(&h.p, h.s.step);
                        let q_hat = run::estimates_bi(&h.p, t, &kf, &ekf, &smo, mekf);
                        h.acc.add_residuals(&h.p, &q_hat, &meas.heads);
                        h.acc.add_step_errors(&h.s.q_bi, &q_hat);
                    }
                }
            });
            step0 += k;
            if step0.is_multiple_of(period) {
                let banks = gb.read_banks(gpu)?;
                host.par_iter_mut().zip(banks).for_each(|(h, b)| {
                    h.acc.note_finite(&b);
                    let m = run::metrics_at(&h.p, &h.s, &b);
                    let t = truth::time_of(&h.p, h.s.step);
                    h.acc.log_sample(&m, t, h.s.step >= window_start, &set);
                    h.metrics.push(m);
                    h.times_s.push(t);
                });
            }
        }
        let banks = gb.read_banks(gpu)?;
        done += host.len() as u32;
        for ((mut h, b), d) in host.into_iter().zip(banks).zip(draws) {
            h.acc.note_finite(&b);
            let out = RunOutput {
                summary: h.acc.summarise(&h.p, &set),
                mekf_mis_err_arcsec: run::mekf_mis_err(&h.p, &b.mekf.mis),
                metrics: h.metrics,
                times_s: h.times_s,
            };
            stats[h.group].add(&out);
            records.push(RunRecord {
                run: h.run,
                draws: d,
                summary: out.summary,
                mekf_mis_err_arcsec: out.mekf_mis_err_arcsec,
            });
        }
        progress(done);
    }
    Ok((stats, records))
}
