//! Philox4x32-10 counter-based random numbers and their conversions (SPEC §7).
//!
//! A draw is a pure function of (key, counter): key = the 64-bit campaign seed, counter =
//! (draw block, step, run index, stream id). So a run's numbers depend only on
//! (seed, run, stream, step) and never on batch size, device, workgroup size or shard.
//! `shaders/shader/shared/rng.wgsl` is the bit-identical twin.

use crate::constants::{PHILOX_M0, PHILOX_M1, PHILOX_ROUNDS, PHILOX_W0, PHILOX_W1, TWO_POW_M24};
use crate::mathfn;

/// One Philox4x32-10 block: 4 random u32 from a 128-bit counter and a 64-bit key
/// (Salmon et al. 2011, Random123 `philox4x32_R(10, …)`).
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = ctr;
    let mut k = key;
    for round in 0..PHILOX_ROUNDS {
        if round > 0 {
            k[0] = k[0].wrapping_add(PHILOX_W0);
            k[1] = k[1].wrapping_add(PHILOX_W1);
        }
        let p0 = u64::from(PHILOX_M0) * u64::from(c[0]);
        let p1 = u64::from(PHILOX_M1) * u64::from(c[2]);
        let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
        let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
        c = [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0];
    }
    c
}

/// The key words of a 64-bit campaign seed: (low word, high word).
pub fn seed_key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Address of one Philox block inside a campaign (SPEC §7 counter layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamCtx {
    /// Key: the campaign seed.
    pub key: [u32; 2],
    /// Run index inside the campaign (counter word 2).
    pub run: u32,
    /// Stream id (counter word 3), one of the `STREAM_*` constants.
    pub stream: u32,
}

impl StreamCtx {
    /// The stream `stream` of run `run` under campaign seed `seed`.
    pub fn new(seed: u64, run: u32, stream: u32) -> Self {
        Self { key: seed_key(seed), run, stream }
    }

    /// The 4 u32 of draw block `block` at step `step`.
    pub fn block(&self, step: u32, block: u32) -> [u32; 4] {
        philox4x32_10([block, step, self.run, self.stream], self.key)
    }

    /// Four standard normals from draw block `block` at step `step` (two Box–Muller pairs).
    pub fn normals4(&self, step: u32, block: u32) -> [f64; 4] {
        let u = self.block(step, block);
        let (a, b) = box_muller(u[0], u[1]);
        let (c, d) = box_muller(u[2], u[3]);
        [a, b, c, d]
    }

    /// Four uniforms in (0, 1) from draw block `block` at step `step`.
    pub fn uniforms4(&self, step: u32, block: u32) -> [f64; 4] {
        self.block(step, block).map(uniform)
    }
}

/// One random stream read as a sequence of u32 words: the blocks of stream `ctx` at step
/// `step`, block 0, 1, 2, … in order, each block's four words lane by lane, exactly the bits
/// [`StreamCtx::block`] gives. It implements `rand_core`'s traits (`TryRng` with no error,
/// hence `Rng`), so host code draws through `rand`'s distributions and slice methods.
#[derive(Clone, Debug)]
pub struct PhiloxRng {
    ctx: StreamCtx,
    step: u32,
    block: u32,
    words: [u32; 4],
    next: usize,
}

impl PhiloxRng {
    /// The words of stream `stream` of run `run` under seed `seed`, at step `step`.
    pub fn new(seed: u64, run: u32, stream: u32, step: u32) -> Self {
        Self { ctx: StreamCtx::new(seed, run, stream), step, block: 0, words: [0; 4], next: 4 }
    }
}

impl rand_core::TryRng for PhiloxRng {
    type Error = core::convert::Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        if self.next == 4 {
            self.words = self.ctx.block(self.step, self.block);
            self.block = self.block.wrapping_add(1);
            self.next = 0;
        }
        self.next += 1;
        Ok(self.words[self.next - 1])
    }

    /// Two consecutive words, the first in the low half.
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        let lo = self.try_next_u32()?;
        let hi = self.try_next_u32()?;
        Ok(u64::from(lo) | u64::from(hi) << 32)
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(4) {
            let w = self.try_next_u32()?.to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

/// Uniform in (0, 1) from a u32: ((u >> 8) + 0.5) · 2^-24 (SPEC §7); exact in f64.
pub fn uniform(u: u32) -> f64 {
    (f64::from(u >> 8) + 0.5) * TWO_POW_M24
}

/// Box–Muller: two independent standard normals from two u32 (SPEC §7),
/// r = √(−2 ln u1), (r cos 2πu2, r sin 2πu2), with the project's own `ln` and `sincos_turns`.
pub fn box_muller(a: u32, b: u32) -> (f64, f64) {
    let u1 = uniform(a);
    let u2 = uniform(b);
    let r = (-2.0 * mathfn::ln(u1)).sqrt();
    let (s, c) = mathfn::sincos_turns(u2);
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rand_core view of a stream is its Philox blocks, word by word.
    #[test]
    fn philox_rng_reads_the_stream_blocks_in_order() {
        use rand_core::Rng;
        let ctx = StreamCtx::new(42, 7, 3);
        let mut rng = PhiloxRng::new(42, 7, 3, 5);
        let words: Vec<u32> = (0..12).map(|_| rng.next_u32()).collect();
        let want: Vec<u32> = (0..3).flat_map(|b| ctx.block(5, b)).collect();
        assert_eq!(words, want);
        let b3 = ctx.block(5, 3);
        assert_eq!(rng.next_u64(), u64::from(b3[0]) | u64::from(b3[1]) << 32);
        let mut bytes = [0u8; 6];
        rng.fill_bytes(&mut bytes);
        assert_eq!(bytes[..4], b3[2].to_le_bytes());
        assert_eq!(bytes[4..], b3[3].to_le_bytes()[..2]);
    }

    #[test]
    fn philox_known_answers() {
        // Random123 kat_vectors for philox4x32_10 (SPEC §7).
        assert_eq!(philox4x32_10([0, 0, 0, 0], [0, 0]), [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]);
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32_10([0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344], [0xa4093822, 0x299f31d0]),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn uniform_is_open_interval() {
        assert_eq!(uniform(0), 0.5 * TWO_POW_M24);
        assert_eq!(uniform(u32::MAX), 1.0 - 0.5 * TWO_POW_M24);
        assert!(uniform(u32::MAX) < 1.0);
    }

    #[test]
    fn counter_layout() {
        let ctx = StreamCtx::new(0x1234_5678_9abc_def0, 7, 3);
        assert_eq!(ctx.key, [0x9abc_def0, 0x1234_5678]);
        assert_eq!(ctx.block(11, 2), philox4x32_10([2, 11, 7, 3], [0x9abc_def0, 0x1234_5678]));
    }

    #[test]
    fn normals_have_unit_moments() {
        // 4e5 draws: the sample mean has σ 1.6e-3, the variance 2.2e-3, kurtosis 8e-3.
        let ctx = StreamCtx::new(42, 0, 1);
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        let n = 100_000u32;
        for step in 0..n {
            for x in ctx.normals4(step, 0) {
                s1 += x;
                s2 += x * x;
                s4 += x * x * x * x;
            }
        }
        let m = f64::from(4 * n);
        assert!((s1 / m).abs() < 0.01);
        assert!((s2 / m - 1.0).abs() < 0.015);
        assert!((s4 / m - 3.0).abs() < 0.05);
    }
}
