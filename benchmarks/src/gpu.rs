//! The engine's WGSL stages timed on the selected adapter: device work only (buffers are
//! uploaded and the first step, which initialises the MEKF, is dispatched before the clock
//! starts; it stops when the device is idle).

use crate::reference::SEED;
use attmc::gpu::GpuContext;
use attmc::gpu::{Dispatch, NO_WINDOW, Real, TruthParamsGpu, TruthStateGpu, run_truth};
use attmc::gpu::{EstimatorParamsGpu, Filter7Gpu, MekfGpu, PipelineBatch, SmoGpu};
use attmc::gpu::{GpuOptions, pipeline_batch_size};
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

/// The estimators fed the truth stage's recorded step inputs (benchmarks/kernels/, timing only).
const SPLIT_BANK: attmc_shaders::Stage = attmc_shaders::Stage {
    name: "split_bank",
    source: concat!(include_str!("../kernels/split_inputs.wgsl"), include_str!("../kernels/split_bank.wgsl")),
    entry: "main",
};
const SPLIT_MEKF: attmc_shaders::Stage = attmc_shaders::Stage {
    name: "split_mekf",
    source: concat!(include_str!("../kernels/split_inputs.wgsl"), include_str!("../kernels/split_mekf.wgsl")),
    entry: "main",
};
const SPLIT_FILTERS: attmc_shaders::Stage = attmc_shaders::Stage {
    name: "split_filters",
    source: concat!(
        include_str!("../kernels/split_inputs.wgsl"),
        include_str!("../kernels/split_filters.wgsl")
    ),
    entry: "main",
};

/// Fused against split kernels: seconds of `n` instances × `steps` steps (after the first,
/// which initialises the MEKF), `k` per dispatch, for [fused `pipeline`; `truth` recording the
/// step inputs + all four estimators from them (2 dispatches per chunk); `truth` + MEKF +
/// KF/EKF/SMO (3 per chunk); each of those kernels alone on the last chunk's inputs, repeated
/// as often: truth, four estimators, MEKF, KF/EKF/SMO], and whether a batch of 64 stepped
/// split (truth + four estimators) ends bit-identical to one stepped fused.
pub fn split<R: Real>(
    gpu: &GpuContext,
    sc: &Scenario,
    n: u64,
    steps: u32,
    k: u32,
    wg: u32,
) -> anyhow::Result<([f64; 7], bool)> {
    use attmc::gpu::{TRACE_WIDTH, TruthStepUniform};
    let fused = gpu.pipeline_wg(&PIPELINE, R::PRECISION, wg)?;
    let truth = gpu.pipeline_wg(&attmc_shaders::TRUTH, R::PRECISION, wg)?;
    let bank = gpu.pipeline_wg(&SPLIT_BANK, R::PRECISION, wg)?;
    let mekf = gpu.pipeline_wg(&SPLIT_MEKF, R::PRECISION, wg)?;
    let filters = gpu.pipeline_wg(&SPLIT_FILTERS, R::PRECISION, wg)?;
    let k = gpu.pipeline_chunk(k).min(steps.max(1));
    // One chunk's dispatches on a batch: 0 fused, 1 truth, 2 four estimators, 3 MEKF, 4 filters.
    let run = |batch: &PipelineBatch<R>, rec: &wgpu::Buffer, count: usize, which: usize, s: u32, kk: u32| {
        let u = TruthStepUniform {
            key: attmc_reference::rng::seed_key(SEED),
            run_base: 0,
            step0: s,
            n_steps: kk,
            count: count as u32,
            trace: 1,
            window_start: NO_WINDOW,
            feedback: 0,
            pad: 0,
        };
        let ub = gpu.constants("split.u", bytemuck::bytes_of(&u));
        let b = batch.buffers();
        let (pipe, entries): (&wgpu::ComputePipeline, Vec<(u32, &wgpu::Buffer)>) = match which {
            1 => (&truth, vec![(0, &ub), (1, b[0].1), (2, b[2].1), (3, rec)]),
            2 => (
                &bank,
                vec![(0, &ub), (1, b[0].1), (2, b[1].1), (3, rec), (4, b[3].1), (5, b[4].1), (6, b[5].1)],
            ),
            3 => (&mekf, vec![(0, &ub), (1, b[0].1), (2, b[1].1), (3, rec), (4, b[5].1)]),
            _ => (&filters, vec![(0, &ub), (1, b[0].1), (2, b[1].1), (3, rec), (4, b[3].1), (5, b[4].1)]),
        };
        let bind = gpu.bind(pipe, &entries);
        gpu.dispatch_1d_wg(pipe, &bind, count as u32, wg);
    };
    let inputs = |count: usize| {
        gpu.storage("split.inputs", (count * k as usize * TRACE_WIDTH * std::mem::size_of::<R>()) as u64)
    };
    // Same results? 64 instances, fused against truth + four estimators.
    let p64 = params(sc, 0, 64.min(n))?;
    let (a, b) = (PipelineBatch::<R>::new(gpu, &p64, 1), PipelineBatch::<R>::new(gpu, &p64, 1));
    let rec64 = inputs(p64.len());
    for batch in [&a, &b] {
        batch.dispatch(gpu, &fused, SEED, 0, 0, 1, wg, false, NO_WINDOW)?;
    }
    let mut s = 1;
    while s < 1 + steps {
        let kk = k.min(1 + steps - s);
        a.dispatch(gpu, &fused, SEED, 0, s, kk, wg, false, NO_WINDOW)?;
        run(&b, &rec64, p64.len(), 1, s, kk);
        run(&b, &rec64, p64.len(), 2, s, kk);
        s += kk;
    }
    let same = format!("{:?}", a.read_banks(gpu, &p64)?) == format!("{:?}", b.read_banks(gpu, &p64)?);
    // The MEKF and filter kernels' first dispatch (llvmpipe compiles there), outside the clock.
    run(&b, &rec64, p64.len(), 3, 1, 1);
    run(&b, &rec64, p64.len(), 4, 1, 1);
    gpu.wait()?;
    // Timings on n instances.
    let p = params(sc, 0, n)?;
    let batch = PipelineBatch::<R>::new(gpu, &p, 1);
    let rec = inputs(p.len());
    batch.dispatch(gpu, &fused, SEED, 0, 0, 1, wg, false, NO_WINDOW)?;
    gpu.wait()?;
    let chunks = steps.div_ceil(k);
    let time = |kinds: &[usize], fixed: bool| -> anyhow::Result<f64> {
        let t0 = Instant::now();
        let mut s = 1;
        for _ in 0..chunks {
            let kk = k.min(1 + steps - s);
            for &w in kinds {
                if w == 0 {
                    batch.dispatch(gpu, &fused, SEED, 0, s, kk, wg, false, NO_WINDOW)?;
                } else {
                    run(&batch, &rec, p.len(), w, if fixed { 1 } else { s }, kk);
                }
            }
            if !fixed {
                s += kk;
            }
        }
        gpu.wait()?;
        Ok(t0.elapsed().as_secs_f64())
    };
    let out = [
        time(&[0], false)?,
        time(&[1, 2], false)?,
        time(&[1, 3, 4], false)?,
        time(&[1], true)?,
        time(&[2], true)?,
        time(&[3], true)?,
        time(&[4], true)?,
    ];
    Ok((out, same))
}

#[cfg(test)]
mod tests {
    /// The split section's kernels compose and pass naga's validation in both precisions (no
    /// device needed), like the product stages in attmc-shaders' own tests.
    #[test]
    fn split_kernels_validate_in_both_precisions() {
        for stage in [super::SPLIT_BANK, super::SPLIT_MEKF, super::SPLIT_FILTERS] {
            for p in [attmc_shaders::Precision::F32, attmc_shaders::Precision::F64] {
                attmc_shaders::validate(&stage, p).unwrap_or_else(|e| panic!("{} {p:?}: {e}", stage.name));
            }
        }
    }
}
