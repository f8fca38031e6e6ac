//! Host side of the `metrics` stage (`shaders/shader/metrics.wgsl`): a batch's logged metrics
//! reduced on the device to Welford partials per block of [`REDUCE_BLOCK`] runs (phase 0),
//! merged on the host in f64 in block order (Chan's update), then to quantile-sketch counts in
//! a window per row sized from those partials' minimum, maximum and smallest magnitude (phase 1).

use super::bindings;
use super::campaign::GpuOptions;
use super::real::real_pod;
use super::{GpuContext, Real};
use crate::campaign::stats::{CampaignError, EnsembleStats};
use attmc_reference::metrics::{Moments, sketch_key, sketch_octaves};
use bytemuck::{Pod, Zeroable};

/// Runs per block of the `metrics` reduction (one invocation folds a block in run order):
/// 64 values stay far below llvmpipe's 65 535-iteration guard, and the partials read back are
/// 6/64 of the metrics they summarise.
pub const REDUCE_BLOCK: u32 = 64;

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ReduceUniformGpu {
    /// Instances in the batch.
    pub count: u32,
    /// Instances per block.
    pub block: u32,
    /// Blocks.
    pub n_blocks: u32,
    /// 0: moments; 1: sketch counts.
    pub phase: u32,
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
    /// Smallest |x| (with the extremes, it bounds the sketch keys a row's values can take).
    pub min_abs: R,
}

real_pod!(MomentsGpu);

/// The `metrics` stage over a batch's metrics buffer (`rows` = logged samples × metrics, each
/// `n` runs): phase 0 in row ranges whose partials fit one binding, merged into `stats` in
/// block order; then phase 1 in row ranges whose sketch windows fit one binding.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reduce<R: Real>(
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
    let mask = gpu.storage_init("metrics.excluded", bytemuck::cast_slice(excluded));
    let octaves: Vec<R> = sketch_octaves().into_iter().map(R::from_f64).collect();
    let octaves = gpu.storage_init("metrics.octaves", bytemuck::cast_slice(&octaves));
    // Bound but unused in the other phase.
    let no_windows = gpu.storage("metrics.windows", 16);
    let no_partials = gpu.storage("metrics.partials", part_bytes as u64);
    let no_hist = gpu.storage("metrics.hist", 4);
    let mut flat: Vec<_> = stats.stats.iter_mut().flat_map(|t| t.iter_mut()).collect();
    let dispatch = |phase: u32, row0: usize, nr: usize, bufs: [&wgpu::Buffer; 3]| {
        let u = ReduceUniformGpu {
            count: n as u32,
            block: REDUCE_BLOCK,
            n_blocks: n_blocks as u32,
            phase,
            n_rows: nr as u32,
            row0: row0 as u32,
            ..Default::default()
        };
        let ubuf = gpu.constants("metrics.uniform", bytemuck::bytes_of(&u));
        use bindings::metrics as b;
        let bind = gpu.bind(
            pipeline,
            &[
                (b::r, &ubuf),
                (b::metrics, metrics),
                (b::excluded, &mask),
                (b::windows, bufs[0]),
                (b::partials, bufs[1]),
                (b::hist, bufs[2]),
                (b::octaves, &octaves),
            ],
        );
        gpu.dispatch_1d_wg(pipeline, &bind, (nr * n_blocks) as u32, o.workgroup_size);
    };
    // Phase 0: moments; this batch's values of each row, counted and bounded.
    let mut batch = vec![Moments::default(); rows];
    let mut min_abs = vec![f64::INFINITY; rows];
    let rows_per = (gpu.binding_limit() / (n_blocks * part_bytes) as u64).clamp(1, rows as u64) as usize;
    let mut row0 = 0;
    while row0 < rows {
        let nr = rows_per.min(rows - row0);
        let partials = gpu.storage("metrics.partials", (nr * n_blocks * part_bytes) as u64);
        dispatch(0, row0, nr, [&no_windows, &partials, &no_hist]);
        let parts: Vec<MomentsGpu<R>> =
            bytemuck::pod_collect_to_vec(&gpu.read(&partials, (nr * n_blocks * part_bytes) as u64)?);
        for r in 0..nr {
            for g in &parts[r * n_blocks..(r + 1) * n_blocks] {
                let part = Moments {
                    count: g.count.to_f64() as u64,
                    mean: g.mean.to_f64(),
                    m2: g.m2.to_f64(),
                    min: g.min.to_f64(),
                    max: g.max.to_f64(),
                    sum_sq: g.sum_sq.to_f64(),
                };
                // Into the campaign's statistics block by block, whatever the batch size.
                flat[row0 + r].moments.merge(&part);
                batch[row0 + r].merge(&part);
                if part.count > 0 {
                    min_abs[row0 + r] = min_abs[row0 + r].min(g.min_abs.to_f64());
                }
            }
        }
        row0 += nr;
    }
    // Each row's window of keys: from its smallest to its largest value, in two segments when
    // the values have both signs, which leave out the keys of magnitudes below the smallest
    // |x| (a signed error's row would otherwise hold every octave down to 2^-126 on both
    // sides). (first key of segment A, its length, first key of B, its length).
    let windows: Vec<[u32; 4]> = batch
        .iter()
        .zip(&min_abs)
        .map(|(m, &a)| {
            if m.count == 0 {
                return [0; 4];
            }
            let (lo, hi) = (sketch_key(m.min), sketch_key(m.max));
            if m.min < 0.0 && m.max > 0.0 {
                let a_end = sketch_key(-a);
                let b0 = sketch_key(a).max(a_end + 1);
                [lo, a_end - lo + 1, b0, if hi >= b0 { hi - b0 + 1 } else { 0 }]
            } else {
                [lo, hi - lo + 1, hi + 1, 0]
            }
        })
        .collect();
    let width = |w: &[u32; 4]| (w[1] + w[3]) as usize;
    // Phase 1: sketch counts, rows grouped while their windows fit one binding.
    let limit = (gpu.binding_limit() / 4) as usize;
    let mut row0 = 0;
    while row0 < rows {
        let mut nr = 0;
        let mut len = 0usize;
        while row0 + nr < rows && (nr == 0 || len + width(&windows[row0 + nr]) <= limit) {
            len += width(&windows[row0 + nr]);
            nr += 1;
        }
        if len == 0 {
            row0 += nr;
            continue;
        }
        // Two vec4 per row: (offset in `hist`, A's first key, A's length, B's first key),
        // (B's length, 0, 0, 0).
        let mut table = Vec::with_capacity(8 * nr);
        let mut off = 0u32;
        for w in &windows[row0..row0 + nr] {
            table.extend([off, w[0], w[1], w[2], w[3], 0, 0, 0]);
            off += w[1] + w[3];
        }
        let table = gpu.storage_init("metrics.windows", bytemuck::cast_slice(&table));
        let hist = gpu.storage("metrics.hist", (len * 4) as u64);
        dispatch(1, row0, nr, [&table, &no_partials, &hist]);
        let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&gpu.read(&hist, (len * 4) as u64)?);
        let mut off = 0;
        for (r, w) in windows[row0..row0 + nr].iter().enumerate() {
            let sketch = &mut flat[row0 + r].hist;
            let mut counted = 0;
            for (k, &c) in counts[off..off + width(w)].iter().enumerate() {
                let k = k as u32;
                let key = if k < w[1] { w[0] + k } else { w[2] + (k - w[1]) };
                sketch.add(key, u64::from(c));
                counted += u64::from(c);
            }
            if counted != batch[row0 + r].count {
                return Err(CampaignError::Gpu(super::GpuError::Readback(format!(
                    "the metrics stage binned {counted} of row {}'s {} values",
                    row0 + r,
                    batch[row0 + r].count
                ))));
            }
            off += width(w);
        }
        row0 += nr;
    }
    Ok(())
}

/// The `metrics` stage alone over `values` (`rows` × `n` runs, row-major, a row = one logged
/// sample × metric column, none excluded), into statistics over `rows / N_METRICS` logged
/// times: what the parity tests compare with [`EnsembleStats::add`]'s.
pub fn reduce_values<R: Real>(
    gpu: &GpuContext,
    values: &[f64],
    n: usize,
) -> Result<EnsembleStats, CampaignError> {
    use attmc_reference::run::N_METRICS;
    let rows = values.len() / n.max(1);
    assert!(
        n > 0 && rows * n == values.len() && rows.is_multiple_of(N_METRICS),
        "rows × n values, whole samples"
    );
    let reals: Vec<R> = values.iter().map(|&v| R::from_f64(v)).collect();
    let metrics = gpu.storage_init("metrics.values", bytemuck::cast_slice(&reals));
    let pipeline = gpu.pipeline(&attmc_shaders::METRICS, R::PRECISION)?;
    let mut stats = EnsembleStats::new((0..rows / N_METRICS).map(|t| t as f64).collect());
    reduce::<R>(gpu, &pipeline, &metrics, &vec![0; n], n, rows, &GpuOptions::default(), &mut stats)?;
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_shaders::{METRICS, Precision};

    macro_rules! all {
        ($r:ty, $p:expr) => {
            check_layout!(
                METRICS,
                ReduceUniformGpu,
                "ReduceUniformGpu",
                $p,
                [count, block, n_blocks, phase, n_rows, row0, pad1, pad2]
            );
            check_layout!(
                METRICS,
                MomentsGpu<$r>,
                "MomentsGpu",
                $p,
                [count, mean, m2, min, max, sum_sq, min_abs]
            );
        };
    }

    #[test]
    fn host_structs_match_their_wgsl_twins() {
        all!(f32, Precision::F32);
        all!(f64, Precision::F64);
    }
}
