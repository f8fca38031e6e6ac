//! The engine's WGSL stages timed on the selected adapter: device work only (buffers are
//! uploaded and the first step, which initialises the MEKF, is dispatched before the clock
//! starts; it stops when the device is idle).

use crate::reference::SEED;
use attmc::gpu::GpuContext;
use attmc::gpu_campaign::{GpuOptions, pipeline_batch_size};
use attmc::gpu_pipeline::{EstimatorParamsGpu, Filter7Gpu, MekfGpu, PipelineBatch, SmoGpu};
use attmc::gpu_truth::{Dispatch, NO_WINDOW, Real, TruthParamsGpu, TruthStateGpu, run_truth};
use attmc::scenario::Scenario;
use attmc_reference::InstanceParams;
use attmc_shaders::PIPELINE;
use std::time::Instant;

fn params(sc: &Scenario, b0: u64, b1: u64) -> anyhow::Result<Vec<InstanceParams>> {
    use rayon::prelude::*;
    Ok((b0..b1)
        .into_par_iter()
        .map(|r| sc.instance(SEED, r as u32).map(|(p, _)| p))
        .collect::<Result<_, _>>()?)
}

/// Timed device work of one measurement.
pub struct Timed {
    /// Seconds.
    pub secs: f64,
    /// Dispatches submitted.
    pub dispatches: u64,
    /// Batches the instances were cut into (the storage-binding limit).
    pub batches: u64,
}

/// `n` instances × `steps` steps of the fused `pipeline` stage after the first step, `chunk`
/// steps per dispatch (capped on llvmpipe), `wg` invocations per workgroup; batches as large
/// as the binding limit allows, one after another.
pub fn pipeline<R: Real>(
    gpu: &GpuContext,
    sc: &Scenario,
    n: u64,
    steps: u32,
    chunk: u32,
    wg: u32,
) -> anyhow::Result<Timed> {
    let pipe = gpu.pipeline_wg(&PIPELINE, R::PRECISION, wg)?;
    let chunk = gpu.pipeline_chunk(chunk);
    let per_batch = u64::from(pipeline_batch_size::<R>(gpu, &GpuOptions::default())?);
    let mut t = Timed { secs: 0.0, dispatches: 0, batches: 0 };
    let mut b0 = 0;
    while b0 < n {
        let b1 = (b0 + per_batch).min(n);
        let batch = PipelineBatch::<R>::new(gpu, &params(sc, b0, b1)?, 1);
        batch.dispatch(gpu, &pipe, SEED, b0 as u32, 0, 1, wg, false, NO_WINDOW)?;
        gpu.wait()?;
        let t0 = Instant::now();
        let mut s = 1;
        while s < 1 + steps {
            let k = chunk.min(1 + steps - s);
            batch.dispatch(gpu, &pipe, SEED, b0 as u32, s, k, wg, false, NO_WINDOW)?;
            t.dispatches += 1;
            s += k;
        }
        gpu.wait()?;
        t.secs += t0.elapsed().as_secs_f64();
        t.batches += 1;
        b0 = b1;
    }
    Ok(t)
}

/// Seconds for `n` instances × `steps` steps of the `truth` stage alone (truth and sensors),
/// 32 steps per dispatch, upload and read-back of the states included (a few hundred bytes per
/// instance).
pub fn truth<R: Real>(gpu: &GpuContext, sc: &Scenario, n: u64, steps: u32) -> anyhow::Result<f64> {
    let p = params(sc, 0, n)?;
    run_truth::<R>(gpu, &p, SEED, 0, Dispatch::new(1, 32), false)?;
    let t0 = Instant::now();
    run_truth::<R>(gpu, &p, SEED, 0, Dispatch::new(steps, 32), false)?;
    Ok(t0.elapsed().as_secs_f64())
}

/// Seconds of `total` pipeline steps dispatched `k` at a time for each `k` in `ks` (0: empty
/// dispatches, `total` of them), on one batch of `n` instances: submission overhead against
/// steps per dispatch.
pub fn dispatch_cost<R: Real>(
    gpu: &GpuContext,
    sc: &Scenario,
    n: u64,
    total: u32,
    ks: &[u32],
    wg: u32,
) -> anyhow::Result<Vec<(u32, u32, f64)>> {
    let pipe = gpu.pipeline_wg(&PIPELINE, R::PRECISION, wg)?;
    let batch = PipelineBatch::<R>::new(gpu, &params(sc, 0, n)?, 1);
    batch.dispatch(gpu, &pipe, SEED, 0, 0, 1, wg, false, NO_WINDOW)?;
    gpu.wait()?;
    let mut step = 1;
    let mut out = Vec::new();
    for &k in ks {
        let count = if k == 0 { total } else { total.div_ceil(k) };
        let t0 = Instant::now();
        for _ in 0..count {
            batch.dispatch(gpu, &pipe, SEED, 0, step, k, wg, false, NO_WINDOW)?;
            step += k;
        }
        gpu.wait()?;
        out.push((k, count, t0.elapsed().as_secs_f64()));
    }
    Ok(out)
}

/// Device bytes per instance of the pipeline stage at precision `R` (parameters, truth state,
/// KF + EKF, SMO, MEKF; no trace).
pub fn bytes_per_instance<R: Real>() -> usize {
    use std::mem::size_of;
    size_of::<TruthParamsGpu<R>>()
        + size_of::<EstimatorParamsGpu<R>>()
        + size_of::<TruthStateGpu<R>>()
        + 2 * size_of::<Filter7Gpu<R>>()
        + size_of::<SmoGpu<R>>()
        + size_of::<MekfGpu<R>>()
}
