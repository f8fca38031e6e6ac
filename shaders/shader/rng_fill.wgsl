// Tier-1 check kernel (SPEC §9): fills a buffer with raw Philox blocks so the host can compare
// them bit for bit with cpu-reference's rng. Twin: attmc_reference::rng::StreamCtx::block.
#import rng

/// Host twin: `attmc::gpu::kernels::RngFillParams`.
struct RngFillParams {
    key: vec2<u32>,
    run: u32,
    stream: u32,
    step: u32,
    block_base: u32,
    count: u32,
    normals: u32,
}

@group(0) @binding(0) var<storage, read> params: RngFillParams;
@group(0) @binding(1) var<storage, read_write> out_u32: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> out_normals: array<vec4<real>>;

/// Thread i writes block (block_base + i) at (step, run, stream), and its 4 normals when asked.
/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= params.count) {
        return;
    }
    let ctx = StreamCtx(params.key, params.run, params.stream);
    out_u32[i] = stream_block(ctx, params.step, params.block_base + i);
    if (params.normals != 0u) {
        out_normals[i] = stream_normals4(ctx, params.step, params.block_base + i);
    }
}
