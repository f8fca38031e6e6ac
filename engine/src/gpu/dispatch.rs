//! How a stepping stage (truth or pipeline) is dispatched: the per-dispatch constants, chunks of
//! steps, and the trace read back between dispatches. Results never depend on the chunk length
//! or the workgroup size.

use super::bindings;
use super::{GpuContext, GpuError, KernelQueue, Real};
use bytemuck::{Pod, Zeroable};

/// Twin of WGSL `TruthStepUniform`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TruthStepUniform {
    /// Seed (lo, hi).
    pub key: [u32; 2],
    /// Run index of instance 0.
    pub run_base: u32,
    /// Step at the start of the dispatch.
    pub step0: u32,
    /// Steps in this dispatch.
    pub n_steps: u32,
    /// Instances.
    pub count: u32,
    /// Non-zero: write the trace.
    pub trace: u32,
    /// First step of the steady-state window, whose steps the pipeline stage folds into the
    /// run accumulators ([`NO_WINDOW`]: none; the truth stage ignores it).
    pub window_start: u32,
    /// What the pipeline stage's controller is fed: 0 the truth, 1 + the estimator's index in
    /// `attmc_reference::bank` ([`feedback_code`]; the truth stage ignores it).
    pub feedback: u32,
    /// Padding to the WGSL struct's size (a multiple of its 8-byte alignment).
    pub pad: u32,
}

/// `TruthStepUniform::feedback` for the estimator in the loop (`None`: the truth).
pub fn feedback_code(feedback: Option<usize>) -> u32 {
    feedback.map_or(0, |f| 1 + f as u32)
}

/// `TruthStepUniform::window_start` for dispatches that accumulate nothing.
pub const NO_WINDOW: u32 = u32::MAX;

/// How a stepping stage is dispatched: results never depend on `chunk` or `workgroup_size`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dispatch {
    /// Steps to advance.
    pub steps: u32,
    /// Steps per dispatch (capped on llvmpipe for the pipeline stage).
    pub chunk: u32,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
}

impl Dispatch {
    /// `steps` steps, `chunk` per dispatch, the default workgroup size.
    pub fn new(steps: u32, chunk: u32) -> Self {
        Self { steps, chunk, workgroup_size: crate::gpu::DEFAULT_WORKGROUP_SIZE }
    }
}

/// Where one dispatch of a stepping stage starts and how far it goes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk {
    pub seed: u64,
    /// Run index of instance 0.
    pub run_base: u32,
    pub step0: u32,
    pub n_steps: u32,
    pub workgroup_size: u32,
    /// Write the per-step trace.
    pub trace: bool,
    /// First step of the steady window ([`NO_WINDOW`]: none).
    pub window_start: u32,
    /// The estimator in the controller's loop (`None`: the truth).
    pub feedback: Option<usize>,
}

/// Both stepping stages take their [`TruthStepUniform`] at the same binding.
const UNIFORM: u32 = bindings::truth::u;
const _: () = assert!(bindings::pipeline::u == UNIFORM);

/// One dispatch of a stepping stage over `n` instances: the [`TruthStepUniform`] at its
/// binding, then `buffers` at theirs (the trace buffer among them).
pub(crate) fn dispatch_chunk(
    q: &mut KernelQueue,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[(u32, &wgpu::Buffer)],
    n: usize,
    c: &Chunk,
) {
    let u = TruthStepUniform {
        key: attmc_reference::rng::seed_key(c.seed),
        run_base: c.run_base,
        step0: c.step0,
        n_steps: c.n_steps,
        count: n as u32,
        trace: u32::from(c.trace),
        window_start: c.window_start,
        feedback: feedback_code(c.feedback),
        pad: 0,
    };
    let gpu = q.gpu();
    let ubuf = gpu.constants("step.uniform", bytemuck::bytes_of(&u));
    let mut entries = vec![(UNIFORM, &ubuf)];
    entries.extend_from_slice(buffers);
    let bind = gpu.bind(pipeline, &entries);
    q.dispatch(pipeline, &bind, n as u32, c.workgroup_size);
}

/// Dispatch a stepping stage (truth or pipeline) over `steps` steps, `chunk` per dispatch:
/// the per-dispatch [`TruthStepUniform`], `buffers` at their bindings and a trace buffer at
/// `trace_binding`; returns the trace (per instance, per step, `trace_width` reals, widened to f64) when
/// `trace` is set.
#[allow(clippy::too_many_arguments)]
pub(crate) fn dispatch_steps<R: Real>(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[(u32, &wgpu::Buffer)],
    trace_binding: u32,
    n: usize,
    seed: u64,
    run_base: u32,
    d: &Dispatch,
    trace_width: usize,
    trace: bool,
) -> Result<Vec<f64>, GpuError> {
    let steps = d.steps;
    let chunk = d.chunk.max(1).min(steps.max(1));
    let trace_len = if trace { n * chunk as usize * trace_width } else { 1 };
    let trace_buf = gpu.storage("trace", (trace_len * std::mem::size_of::<R>()) as u64);
    let mut out = if trace { vec![0.0; n * steps as usize * trace_width] } else { Vec::new() };
    let mut step0 = 0;
    while step0 < steps {
        let n_steps = chunk.min(steps - step0);
        let at = Chunk {
            seed,
            run_base,
            step0,
            n_steps,
            workgroup_size: d.workgroup_size,
            trace,
            window_start: NO_WINDOW,
            feedback: None,
        };
        let mut entries = buffers.to_vec();
        entries.push((trace_binding, &trace_buf));
        let mut q = KernelQueue::new(gpu);
        dispatch_chunk(&mut q, pipeline, &entries, n, &at);
        q.submit();
        if trace {
            let bytes =
                gpu.read(&trace_buf, (n * n_steps as usize * trace_width * std::mem::size_of::<R>()) as u64)?;
            let vals: &[R] = bytemuck::cast_slice(&bytes);
            for i in 0..n {
                for j in 0..n_steps as usize {
                    let src = (i * n_steps as usize + j) * trace_width;
                    let dst = (i * steps as usize + step0 as usize + j) * trace_width;
                    for k in 0..trace_width {
                        out[dst + k] = vals[src + k].to_f64();
                    }
                }
            }
        }
        step0 += n_steps;
    }
    gpu.wait()?;
    Ok(out)
}
