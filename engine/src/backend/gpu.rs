//! The GPU engine, generic over the shader real: campaigns through the `pipeline`, `run` and
//! `metrics` stages (`crate::gpu::run_gpu_instances`), traces through the pipeline stage alone.

use super::{Backend, Engine, Outcome};
use crate::campaign::{CampaignError, Instance, settings};
use crate::gpu::{
    Dispatch, GpuContext, GpuOptions, PIPELINE_TRACE_WIDTH, Real, Variant, run_gpu_instances, run_pipeline,
};
use crate::output::trace::{RunTrace, TraceStep};
use crate::scenario::Scenario;
use attmc_shaders::Precision;

/// The WGSL pipeline on one adapter at precision `R`.
pub struct GpuEngine<'g, R> {
    gpu: &'g GpuContext,
    options: GpuOptions,
    _real: std::marker::PhantomData<R>,
}

impl<'g, R: Real> GpuEngine<'g, R> {
    /// On `gpu`, cut up as `options` says (which never changes results).
    pub fn new(gpu: &'g GpuContext, options: GpuOptions) -> Self {
        Self { gpu, options, _real: std::marker::PhantomData }
    }
}

impl<R: Real> Engine for GpuEngine<'_, R> {
    fn backend(&self) -> Backend {
        Backend::Gpu
    }

    fn precision(&self) -> Precision {
        R::PRECISION
    }

    fn device(&self) -> String {
        self.gpu.report.name.clone()
    }

    fn run(
        &self,
        scenario: &Scenario,
        seed: u64,
        instances: Vec<Instance>,
        groups: usize,
        progress: &mut dyn FnMut(u32),
    ) -> Result<Outcome, CampaignError> {
        run_gpu_instances::<R>(self.gpu, scenario, seed, instances, groups, &self.options, progress)
    }

    /// The run advanced alone with the pipeline's trace on: a run's results do not depend on
    /// the runs beside it, the chunk length or the workgroup size
    /// (tests/integration/gpu_trace.rs checks this bit for bit).
    fn trace(&self, scenario: &Scenario, seed: u64, run: u32) -> Result<RunTrace, CampaignError> {
        let (p, _) = scenario.instance(seed, run)?;
        let set = settings(scenario);
        let o = &self.options;
        let d = Dispatch { steps: set.steps, chunk: o.chunk, workgroup_size: o.workgroup_size };
        let t = run_pipeline::<R>(self.gpu, std::slice::from_ref(&p), seed, run, d, true, Variant::of(&set))?;
        let steps = t
            .trace
            .chunks(PIPELINE_TRACE_WIDTH)
            .enumerate()
            .map(|(j, rec)| TraceStep::from_pipeline_record(&p, j as u32 + 1, rec))
            .collect();
        Ok(RunTrace { run, precision: R::PRECISION, steps })
    }
}
