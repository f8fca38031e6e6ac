//! Host side of the `metrics` stage (`shaders/shader/metrics.wgsl`): a batch's logged metrics
//! reduced on the device to Welford partials per block of [`REDUCE_BLOCK`] runs and u32
//! histograms, merged on the host in f64 in block order (Chan's update).

use super::bindings;
use super::campaign::GpuOptions;
use super::real::real_pod;
use super::{GpuContext, Real};
use crate::campaign::stats::{CampaignError, EnsembleStats};
use attmc_reference::metrics::{HIST_BINS, LogHistogram, Moments};
use bytemuck::{Pod, Zeroable};

/// Runs per block of the `metrics` reduction (one invocation folds a block in run order):
/// 64 values × a 9-step binary search stays far below llvmpipe's 65 535-iteration guard, and
/// the partials read back are 6/64 of the metrics they summarise.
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

real_pod!(MomentsGpu);

/// The `metrics` stage over a batch's metrics buffer (`rows` = logged samples × metrics, each
/// `n` runs), in row ranges whose histograms fit one binding; partials merged into `stats` in
/// block order.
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
    let edges: Vec<R> = LogHistogram::lower_edges().iter().map(|&e| R::from_f64(e)).collect();
    let edges = gpu.storage_init("metrics.edges", bytemuck::cast_slice(&edges));
    let mask = gpu.storage_init("metrics.excluded", bytemuck::cast_slice(excluded));
    // Rows per dispatch: their histograms and partials within one binding (the whole metrics
    // buffer fits one: `batch_size`).
    let per_row = (HIST_BINS * 4).max(n_blocks * part_bytes) as u64;
    let rows_per = (gpu.binding_limit() / per_row).clamp(1, rows as u64) as usize;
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
        use bindings::metrics as b;
        let bind = gpu.bind(
            pipeline,
            &[
                (b::r, &ubuf),
                (b::metrics, metrics),
                (b::excluded, &mask),
                (b::edges, &edges),
                (b::partials, &partials),
                (b::hist, &hist),
            ],
        );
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
    use attmc_shaders::{METRICS, Precision};

    macro_rules! all {
        ($r:ty, $p:expr) => {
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
}
