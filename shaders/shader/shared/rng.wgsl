// Philox4x32-10 and its conversions (SPEC §7). Twin of cpu-reference/src/rng.rs, bit for bit.
#import mathfn

/// Address of a run's stream: key = campaign seed (lo, hi), counter words 2 and 3.
struct StreamCtx {
    key: vec2<u32>,
    run: u32,
    stream: u32,
}

/// (hi, lo) words of the 64-bit product a·b, from 16-bit halves (WGSL has no mulhi).
fn mulhilo(a: u32, b: u32) -> vec2<u32> {
    let a_lo = a & 0xffffu;
    let a_hi = a >> 16u;
    let b_lo = b & 0xffffu;
    let b_hi = b >> 16u;
    let lo_lo = a_lo * b_lo;
    let hi_lo = a_hi * b_lo;
    let lo_hi = a_lo * b_hi;
    let hi_hi = a_hi * b_hi;
    let cross = (lo_lo >> 16u) + (hi_lo & 0xffffu) + lo_hi;
    let hi = hi_hi + (hi_lo >> 16u) + (cross >> 16u);
    return vec2<u32>(hi, a * b);
}

/// One Philox4x32-10 block (Salmon et al. 2011).
fn philox4x32_10(ctr: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = ctr;
    var k = key;
    for (var round = 0u; round < PHILOX_ROUNDS; round = round + 1u) {
        if (round > 0u) {
            k = k + vec2<u32>(PHILOX_W0, PHILOX_W1);
        }
        let p0 = mulhilo(PHILOX_M0, c.x);
        let p1 = mulhilo(PHILOX_M1, c.z);
        c = vec4<u32>(p1.x ^ c.y ^ k.x, p1.y, p0.x ^ c.w ^ k.y, p0.y);
    }
    return c;
}

/// The 4 u32 of draw block `block` at step `step` of a stream (counter layout of SPEC §7).
fn stream_block(ctx: StreamCtx, step: u32, block: u32) -> vec4<u32> {
    return philox4x32_10(vec4<u32>(block, step, ctx.run, ctx.stream), ctx.key);
}

/// Uniform in (0, 1): ((u >> 8) + 0.5) · 2^-24.
fn uniform_real(u: u32) -> real {
    return (real(u >> 8u) + 0.5) * TWO_POW_M24;
}

/// Box–Muller with the project's own ln and sincos: two standard normals from two u32.
fn box_muller(a: u32, b: u32) -> vec2<real> {
    let u1 = uniform_real(a);
    let u2 = uniform_real(b);
    let r = sqrt(-2.0 * ln_real(u1));
    let sc = sincos_turns(u2);
    return vec2<real>(r * sc.y, r * sc.x);
}

/// Four standard normals from draw block `block` at step `step` (two Box–Muller pairs).
fn stream_normals4(ctx: StreamCtx, step: u32, block: u32) -> vec4<real> {
    let u = stream_block(ctx, step, block);
    return vec4<real>(box_muller(u.x, u.y), box_muller(u.z, u.w));
}
