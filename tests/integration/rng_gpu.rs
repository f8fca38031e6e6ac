use attmc::gpu::{RngFillParams, rng_fill};
use attmc_reference::constants::{STREAM_DISPERSION, STREAM_GYRO, STREAM_STR_HEAD0};
use attmc_reference::rng::{StreamCtx, philox4x32_10, seed_key};
use attmc_shaders::Precision;
use attmc_tests::gpu_or_skip;

/// f32 normals, absolute part: u1 ≥ ½ is rounded to f32 (half-ulp ties, 2^-25) and ln(u1) carries
/// ~2^-24 absolute error, and r = √(−2 ln u1) amplifies an error δ in ln u1 to δ/r, so the
/// error is ≲ 2^-23/r; 4·2^-24/r leaves a factor 2.
const NORMAL_F32_LN_ABS: f64 = 4.0 * 5.960464477539063e-8;
/// f32 normals, relative part: a few f32 ulps (2^-24 ≈ 6e-8) through sqrt, sincos and products.
const NORMAL_F32_REL: f64 = 1e-6;
/// f64 normals: the same operations in the same order, rounding only; ~1e-12 per SPEC §9.
const NORMAL_F64_REL: f64 = 1e-12;

fn params(
    seed: u64,
    run: u32,
    stream: u32,
    step: u32,
    block_base: u32,
    count: u32,
    normals: bool,
) -> RngFillParams {
    RngFillParams { key: seed_key(seed), run, stream, step, block_base, count, normals: u32::from(normals) }
}

#[test]
fn philox_known_answers_on_the_gpu() {
    let Some(gpu) = gpu_or_skip("philox_known_answers_on_the_gpu") else { return };
    // (ctr, key) of the Random123 known answers, addressed as (block, step, run, stream).
    let cases: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
        ([0, 0, 0, 0], [0, 0], [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]),
        ([u32::MAX; 4], [u32::MAX; 2], [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]),
        (
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
        ),
    ];
    for (ctr, key, want) in cases {
        let p = RngFillParams {
            key,
            run: ctr[2],
            stream: ctr[3],
            step: ctr[1],
            block_base: ctr[0],
            count: 1,
            normals: 0,
        };
        let got = rng_fill(gpu, &p, Precision::F32).unwrap();
        assert_eq!(got.blocks[0], want, "ctr {ctr:08x?} key {key:08x?}");
    }
}

#[test]
fn a_million_u32_equal_the_reference_bit_for_bit() {
    let Some(gpu) = gpu_or_skip("a_million_u32_equal_the_reference_bit_for_bit") else { return };
    eprintln!("adapter: {}", gpu.report.name);
    // 4 (run, stream, step) tuples × 65 536 blocks × 4 words = 1 048 576 u32.
    let tuples = [
        (0x0123_4567_89ab_cdefu64, 0u32, STREAM_DISPERSION, 0u32),
        (42, 17, STREAM_GYRO, 35_999),
        (42, 1_000_000, STREAM_STR_HEAD0 + 1, 7),
        (u64::MAX, u32::MAX, STREAM_STR_HEAD0, u32::MAX),
    ];
    let count = 65_536u32;
    let mut total = 0usize;
    for (seed, run, stream, step) in tuples {
        let got = rng_fill(gpu, &params(seed, run, stream, step, 0, count, false), Precision::F32).unwrap();
        let ctx = StreamCtx::new(seed, run, stream);
        for (i, blk) in got.blocks.iter().enumerate() {
            let want = ctx.block(step, i as u32);
            assert_eq!(*blk, want, "seed {seed:x} run {run} stream {stream} step {step} block {i}");
        }
        total += got.blocks.len() * 4;
    }
    assert!(total >= 1_000_000);
    // The block counter itself wraps like the reference's.
    let got = rng_fill(gpu, &params(9, 3, 1, 2, u32::MAX - 1, 4, false), Precision::F32).unwrap();
    for (i, blk) in got.blocks.iter().enumerate() {
        let b = (u32::MAX - 1).wrapping_add(i as u32);
        assert_eq!(*blk, philox4x32_10([b, 2, 3, 1], seed_key(9)));
    }
}

fn check_normals(precision: Precision) {
    let Some(gpu) = gpu_or_skip("normals") else { return };
    if precision == Precision::F64 && !gpu.report.shader_f64 {
        panic!("{} lacks SHADER_F64; the f64 path cannot be checked here", gpu.report.name);
    }
    let (seed, run, stream, step) = (7u64, 5u32, STREAM_GYRO, 123u32);
    let got = rng_fill(gpu, &params(seed, run, stream, step, 0, 65_536, true), precision).unwrap();
    let ctx = StreamCtx::new(seed, run, stream);
    let mut worst = 0.0f64;
    for (i, n) in got.normals.iter().enumerate() {
        let want = ctx.normals4(step, i as u32);
        for k in 0..4 {
            let err = (n[k] - want[k]).abs();
            // Box–Muller radius of this lane's pair.
            let pair = k & !1;
            let r = (want[pair] * want[pair] + want[pair + 1] * want[pair + 1]).sqrt();
            let ok = match precision {
                Precision::F32 => err <= NORMAL_F32_LN_ABS / r + NORMAL_F32_REL * want[k].abs().max(1.0),
                Precision::F64 => err <= NORMAL_F64_REL * want[k].abs().max(1.0),
            };
            assert!(ok, "{precision} block {i} lane {k}: gpu {} ref {}", n[k], want[k]);
            worst = worst.max(err);
        }
    }
    eprintln!("{precision} normals: worst |gpu − ref| = {worst:e} over {} draws", got.normals.len() * 4);
}

#[test]
fn normals_f32_match_the_reference() {
    check_normals(Precision::F32);
}

#[test]
fn normals_f64_match_the_reference() {
    check_normals(Precision::F64);
}
