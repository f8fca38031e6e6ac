//! The GPU engine's host side: adapters and devices ([`GpuContext`]), the shader real
//! ([`Real`]), dispatch, and one module per stage with the `#[repr(C)]` twins of its WGSL
//! structs (each checked against naga's layout) and its runner. The campaign path through
//! these stages is [`campaign`]; the stage runners are public for the parity tests and the
//! benchmarks.

pub mod bindings;
mod campaign;
mod context;
mod dispatch;
mod metrics;
mod pipeline;
mod real;
mod rng_fill;
mod run_acc;
mod truth;

pub use campaign::{
    GpuOptions, batch_size, largest_per_instance, metrics_bytes_per_run, pipeline_batch_size,
    run_gpu_instances,
};
pub use context::{
    ADAPTER_ENV, AdapterReport, DEFAULT_WORKGROUP_SIZE, GpuContext, GpuError, INSTALL_HINT, KernelQueue,
    LLVMPIPE_PIPELINE_MAX_STEPS, PipelineRequest, list_adapters,
};
pub use dispatch::{Dispatch, NO_WINDOW, TruthStepUniform};
pub use metrics::{MomentsGpu, REDUCE_BLOCK, ReduceUniformGpu, reduce_values};
pub use pipeline::{
    EstimatorParamsGpu, Filter7Gpu, MekfGpu, PIPELINE_TRACE_WIDTH, PipelineBatch, PipelineRun, SmoGpu,
    Variant, run_pipeline,
};
pub use real::Real;
pub use rng_fill::{RngFillOutput, RngFillParams, rng_fill};
pub use run_acc::{LogUniformGpu, RUN_WORK_REALS, RunAccGpu, RunUniformGpu};
pub use truth::{HeadGpu, TRACE_WIDTH, TruthParamsGpu, TruthRun, TruthStateGpu, run_truth};
