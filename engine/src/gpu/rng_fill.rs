//! Host sides of the check kernels, each with a `#[repr(C)]` Pod twin of its WGSL struct.

use super::bindings;
use super::{GpuContext, GpuError};
use attmc_shaders::{Precision, RNG_FILL};
use bytemuck::{Pod, Zeroable};

/// Twin of `RngFillParams` in `shaders/shader/rng_fill.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RngFillParams {
    /// Key: campaign seed (lo, hi).
    pub key: [u32; 2],
    /// Run index (counter word 2).
    pub run: u32,
    /// Stream id (counter word 3).
    pub stream: u32,
    /// Step (counter word 1).
    pub step: u32,
    /// Block of thread 0 (counter word 0).
    pub block_base: u32,
    /// Number of blocks to write.
    pub count: u32,
    /// Non-zero: also write 4 normals per block.
    pub normals: u32,
}

/// Raw Philox blocks and (optionally) their Box–Muller normals, computed on the GPU.
pub struct RngFillOutput {
    /// The blocks.
    pub blocks: Vec<[u32; 4]>,
    /// Their normals, widened to f64 (empty unless asked for).
    pub normals: Vec<[f64; 4]>,
}

/// Run the `rng_fill` kernel.
pub fn rng_fill(
    gpu: &GpuContext,
    p: &RngFillParams,
    precision: Precision,
) -> Result<RngFillOutput, GpuError> {
    let pipeline = gpu.pipeline(&RNG_FILL, precision)?;
    let n = u64::from(p.count);
    let uniform = gpu.constants("rng_fill.params", bytemuck::bytes_of(p));
    let out_u32 = gpu.storage("rng_fill.out_u32", n * 16);
    let normal_bytes = if p.normals != 0 { n * 4 * precision.size() as u64 } else { 16 };
    let out_normals = gpu.storage("rng_fill.out_normals", normal_bytes);
    let bind = gpu.bind(
        &pipeline,
        &[
            (bindings::rng_fill::params, &uniform),
            (bindings::rng_fill::out_u32, &out_u32),
            (bindings::rng_fill::out_normals, &out_normals),
        ],
    );
    gpu.dispatch_1d(&pipeline, &bind, p.count);
    let raw = gpu.read(&out_u32, n * 16)?;
    let blocks = bytemuck::cast_slice::<u8, [u32; 4]>(&raw).to_vec();
    let normals = if p.normals == 0 {
        Vec::new()
    } else {
        let raw = gpu.read(&out_normals, normal_bytes)?;
        match precision {
            Precision::F32 => {
                bytemuck::cast_slice::<u8, [f32; 4]>(&raw).iter().map(|v| v.map(f64::from)).collect()
            }
            Precision::F64 => bytemuck::cast_slice::<u8, [f64; 4]>(&raw).to_vec(),
        }
    };
    Ok(RngFillOutput { blocks, normals })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_fill_params_layout_matches_wgsl() {
        for p in [Precision::F32, Precision::F64] {
            check_layout!(
                RNG_FILL,
                RngFillParams,
                "RngFillParams",
                p,
                [key, run, stream, step, block_base, count, normals]
            );
        }
    }
}
