//! Metrics (SPEC §5) and ensemble statistics that merge exactly (count, mean and M2 with Chan's
//! update, min/max, log-bucketed quantile sketches for p50/p95/p99), so that GPU partials and
//! cluster shards combine into the same numbers.

/// Count, mean, M2, min and max of a sample, mergeable (Chan, Golub & LeVeque 1979).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments {
    /// Number of values.
    pub count: u64,
    /// Mean.
    pub mean: f64,
    /// Sum of squared deviations from the mean.
    pub m2: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Sum of squares (for the RMS).
    pub sum_sq: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self { count: 0, mean: 0.0, m2: 0.0, min: f64::INFINITY, max: f64::NEG_INFINITY, sum_sq: 0.0 }
    }
}

impl Moments {
    /// Add one value (Welford).
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
        self.sum_sq += x * x;
    }

    /// Merge another sample's moments (Chan's parallel update).
    pub fn merge(&mut self, o: &Moments) {
        if o.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *o;
            return;
        }
        let n = (self.count + o.count) as f64;
        let d = o.mean - self.mean;
        self.mean += d * o.count as f64 / n;
        self.m2 += o.m2 + d * d * self.count as f64 * o.count as f64 / n;
        self.count += o.count;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
        self.sum_sq += o.sum_sq;
    }

    /// Sample standard deviation (n − 1).
    pub fn std(&self) -> f64 {
        if self.count < 2 { 0.0 } else { (self.m2 / (self.count - 1) as f64).sqrt() }
    }

    /// Root mean square.
    pub fn rms(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { (self.sum_sq / self.count as f64).sqrt() }
    }
}

use crate::constants::{SKETCH_OCTAVE0, SKETCH_SUB_BITS, SKETCH_ZERO_KEY};

/// Largest relative error of a quantile read from a [`QuantileSketch`]: a bucket's midpoint is
/// within 2^-(SKETCH_SUB_BITS + 1) = 1/128 of every value in the bucket.
pub const SKETCH_QUANTILE_REL: f64 = 1.0 / (2u32 << SKETCH_SUB_BITS) as f64;

/// Bucket of x: [`SKETCH_ZERO_KEY`] plus the bucket of |x| ([`magnitude_key`]), minus it for
/// x < 0, so that the keys ascend with the values (metrics may be signed per-axis errors).
pub fn sketch_key(x: f64) -> u32 {
    if x < 0.0 { SKETCH_ZERO_KEY - magnitude_key(x) } else { SKETCH_ZERO_KEY + magnitude_key(x) }
}

/// Bucket of |x|: 0 for |x| < 2^-SKETCH_OCTAVE0 (zero included) and for NaN, else
/// (octave + SKETCH_OCTAVE0) · 2^SKETCH_SUB_BITS + (the mantissa's first SKETCH_SUB_BITS bits) + 1,
/// with |x| = 1.m · 2^octave. Read from the bits of the f64; the `metrics` shader computes the
/// same key by comparisons, which give the same octave and leading mantissa bits.
pub fn magnitude_key(x: f64) -> u32 {
    let a = x.abs();
    if a.is_nan() || a < f64::from_bits(((1023 - SKETCH_OCTAVE0) as u64) << 52) {
        return 0;
    }
    let bits = a.to_bits();
    let octave = ((bits >> 52) & 0x7ff) as u32 + SKETCH_OCTAVE0 - 1023;
    let sub = ((bits >> (52 - SKETCH_SUB_BITS)) & ((1 << SKETCH_SUB_BITS) - 1)) as u32;
    (octave << SKETCH_SUB_BITS) + sub + 1
}

/// 2^(k − SKETCH_OCTAVE0) for every octave k of the sketch (2^-126 … 2^1023), the table the
/// `metrics` shader finds a value's octave in.
pub fn sketch_octaves() -> Vec<f64> {
    (0..=(1023 + SKETCH_OCTAVE0) as i32).map(|k| 2f64.powi(k - SKETCH_OCTAVE0 as i32)).collect()
}

/// The value a bucket stands for: its midpoint (0 for the zero bucket), signed.
pub fn sketch_value(key: u32) -> f64 {
    if key < SKETCH_ZERO_KEY {
        -magnitude_value(SKETCH_ZERO_KEY - key)
    } else {
        magnitude_value(key - SKETCH_ZERO_KEY)
    }
}

/// The magnitude a bucket of [`magnitude_key`] stands for: its midpoint (0 for bucket 0).
fn magnitude_value(key: u32) -> f64 {
    if key == 0 {
        return 0.0;
    }
    let k = key - 1;
    let octave = (k >> SKETCH_SUB_BITS) as i32 - SKETCH_OCTAVE0 as i32;
    let sub = f64::from(k & ((1 << SKETCH_SUB_BITS) - 1));
    (1.0 + (sub + 0.5) / f64::from(1u32 << SKETCH_SUB_BITS)) * 2f64.powi(octave)
}

/// The 1-based rank of quantile p of n values by nearest rank: ⌈p n⌉, at least 1.
fn nearest_rank(p: f64, n: u64) -> u64 {
    ((p * n as f64).ceil() as u64).clamp(1, n)
}

/// Log-bucketed counts of signed values for quantiles of any finite value
/// within [`SKETCH_QUANTILE_REL`]: the occupied buckets only, sorted by key. Merging adds the
/// counts of equal keys, so parts of a campaign merge exactly, in any order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuantileSketch {
    /// (bucket key, count), keys ascending, counts non-zero.
    pub bins: Vec<(u32, u64)>,
}

impl QuantileSketch {
    /// Add one value.
    pub fn push(&mut self, x: f64) {
        self.add(sketch_key(x), 1);
    }

    /// Add `count` values of bucket `key`.
    pub fn add(&mut self, key: u32, count: u64) {
        if count == 0 {
            return;
        }
        match self.bins.binary_search_by_key(&key, |b| b.0) {
            Ok(i) => self.bins[i].1 += count,
            Err(i) => self.bins.insert(i, (key, count)),
        }
    }

    /// Merge counts.
    pub fn merge(&mut self, o: &QuantileSketch) {
        if o.bins.is_empty() {
            return;
        }
        let (x, y) = (&self.bins, &o.bins);
        let mut out = Vec::with_capacity(x.len() + y.len());
        let (mut i, mut j) = (0, 0);
        while i < x.len() && j < y.len() {
            match x[i].0.cmp(&y[j].0) {
                std::cmp::Ordering::Less => {
                    out.push(x[i]);
                    i += 1;
                }
                std::cmp::Ordering::Greater => {
                    out.push(y[j]);
                    j += 1;
                }
                std::cmp::Ordering::Equal => {
                    out.push((x[i].0, x[i].1 + y[j].1));
                    i += 1;
                    j += 1;
                }
            }
        }
        out.extend_from_slice(&x[i..]);
        out.extend_from_slice(&y[j..]);
        self.bins = out;
    }

    /// Values counted.
    pub fn total(&self) -> u64 {
        self.bins.iter().map(|b| b.1).sum()
    }

    /// Quantile p ∈ [0, 1] by nearest rank (the ⌈p n⌉-th smallest value, the smallest for
    /// p = 0): its bucket's midpoint, within [`SKETCH_QUANTILE_REL`] of that value.
    pub fn quantile(&self, p: f64) -> f64 {
        let total = self.total();
        if total == 0 {
            return f64::NAN;
        }
        self.at_rank(nearest_rank(p, total))
    }

    /// The value of 1-based rank `rank` in ascending order (its bucket's midpoint; NaN past
    /// the last value).
    pub fn at_rank(&self, rank: u64) -> f64 {
        let mut acc = 0;
        for &(key, c) in &self.bins {
            acc += c;
            if acc >= rank {
                return sketch_value(key);
            }
        }
        f64::NAN
    }
}

/// Moments and quantile sketch of one metric at one logged time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricStats {
    /// Moments.
    pub moments: Moments,
    /// Quantile sketch.
    pub hist: QuantileSketch,
}

impl MetricStats {
    /// Add a value; non-finite values are not added (the caller counts them).
    pub fn push(&mut self, x: f64) {
        if x.is_finite() {
            self.moments.push(x);
            self.hist.push(x);
        }
    }

    /// Merge.
    pub fn merge(&mut self, o: &MetricStats) {
        self.moments.merge(&o.moments);
        self.hist.merge(&o.hist);
    }

    /// Quantile p by nearest rank: the smallest and the largest value exactly (the moments
    /// hold them), any other rank from the sketch (within [`SKETCH_QUANTILE_REL`]) clamped to
    /// [min, max].
    pub fn quantile(&self, p: f64) -> f64 {
        let n = self.moments.count;
        if n == 0 {
            return f64::NAN;
        }
        match nearest_rank(p, n) {
            1 => self.moments.min,
            r if r == n => self.moments.max,
            r => self.hist.at_rank(r).clamp(self.moments.min, self.moments.max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chan's merge and a single Welford pass agree to rounding.
    const MERGE_REL: f64 = 1e-12;
    /// A few ulps of the ratio that checks the sketch's bound.
    const ROUNDING: f64 = 1e-15;

    #[test]
    fn merged_halves_equal_the_whole() {
        let xs: Vec<f64> = (0..1001).map(|i| ((i * 7919) % 1000) as f64 * 1e-3 + 0.5).collect();
        let mut whole = MetricStats::default();
        xs.iter().for_each(|&x| whole.push(x));
        let (mut a, mut b) = (MetricStats::default(), MetricStats::default());
        xs[..400].iter().for_each(|&x| a.push(x));
        xs[400..].iter().for_each(|&x| b.push(x));
        a.merge(&b);
        assert_eq!(a.moments.count, whole.moments.count);
        assert_eq!(a.hist, whole.hist);
        assert_eq!(a.moments.min, whole.moments.min);
        assert_eq!(a.moments.max, whole.moments.max);
        assert!((a.moments.mean / whole.moments.mean - 1.0).abs() < MERGE_REL);
        assert!((a.moments.m2 / whole.moments.m2 - 1.0).abs() < MERGE_REL);
    }

    /// Nearest-rank quantile of a sample, exactly.
    fn exact(xs: &[f64], p: f64) -> f64 {
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
    }

    #[test]
    fn quantiles_are_within_the_stated_bound_over_the_whole_range() {
        // Values from 1e-30 to 1e300 (the range where a fixed histogram failed above 1e6), one
        // sample per decade band, plus the reported case (KF NEES 2.0864e7 … 2.1144e7).
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut samples: Vec<Vec<f64>> = (-30..300)
            .step_by(10)
            .map(|d| (0..997).map(|_| 10f64.powf(f64::from(d) + 3.0 * next())).collect())
            .collect();
        samples.push((0..8).map(|i| 2.0864e7 + f64::from(i) * 4.0e4).collect());
        for xs in &samples {
            let mut m = MetricStats::default();
            xs.iter().for_each(|&x| m.push(x));
            for p in [0.0, 0.05, 0.5, 0.95, 0.99, 1.0] {
                let (q, want) = (m.quantile(p), exact(xs, p));
                // The bound itself is reached at a bucket's lower edge; ROUNDING covers the
                // division that checks it.
                assert!((q / want - 1.0).abs() <= SKETCH_QUANTILE_REL + ROUNDING, "p{p}: {q} vs {want}");
            }
        }
        // Zero and values below the sketch's range: the zero bucket, reported as 0; the
        // extremes exactly, also inside one bucket.
        let mut m = MetricStats::default();
        [0.0, 1e-40, 1e-39, 3.0].iter().for_each(|&x| m.push(x));
        assert_eq!(m.quantile(0.5), 0.0);
        assert_eq!(m.quantile(1.0), 3.0);
        let mut m = MetricStats::default();
        [1.0, 1.005, 1.01].iter().for_each(|&x| m.push(x));
        assert_eq!((m.quantile(0.0), m.quantile(0.99), m.quantile(1.0)), (1.0, 1.01, 1.01));
    }

    #[test]
    fn sketch_keys_are_monotone_and_their_values_within_the_bound() {
        let mut last = SKETCH_ZERO_KEY;
        let mut x = f64::from_bits(((1023 - SKETCH_OCTAVE0) as u64) << 52);
        while x < 1e307 {
            let k = sketch_key(x);
            assert!(k >= last, "{x}: key {k} < {last}");
            assert!((sketch_value(k) / x - 1.0).abs() <= SKETCH_QUANTILE_REL + ROUNDING, "{x}");
            // A negative value mirrors its magnitude below the zero bucket.
            assert_eq!(sketch_key(-x), 2 * SKETCH_ZERO_KEY - k, "{x}");
            assert_eq!(sketch_value(sketch_key(-x)), -sketch_value(k), "{x}");
            last = k;
            x *= 1.003;
        }
        assert_eq!((sketch_key(-f64::MAX), sketch_key(f64::MAX)), (0, 2 * SKETCH_ZERO_KEY));
        assert_eq!(sketch_key(0.0), SKETCH_ZERO_KEY);
        assert_eq!(sketch_key(-0.0), SKETCH_ZERO_KEY);
        assert_eq!(sketch_key(-1e-40), SKETCH_ZERO_KEY);
        assert!(sketch_key(-2.5) < sketch_key(-2.4) && sketch_key(-2.4) < sketch_key(2.5));
        // The same key for an f32 value widened to f64 (the GPU's f32 path bins f32 values).
        for v in [1.0f32, 1.015_625, 3.7e-38, 2.0864e7, 3.4e38] {
            let b = v.to_bits();
            let want = if b >> 23 == 0 { 0 } else { ((b >> 23) - 1) * 64 + ((b >> 17) & 63) + 1 };
            assert_eq!(sketch_key(f64::from(v)), SKETCH_ZERO_KEY + want, "{v}");
        }
    }

    #[test]
    fn quantiles_of_signed_values_are_within_the_bound() {
        let xs: Vec<f64> =
            (0..2001).map(|i| (f64::from(i) * 0.61).sin() * 10f64.powf(f64::from(i % 7) - 3.0)).collect();
        let mut m = MetricStats::default();
        xs.iter().for_each(|&x| m.push(x));
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        for p in [0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99] {
            let want = sorted[nearest_rank(p, xs.len() as u64) as usize - 1];
            let q = m.quantile(p);
            assert!((q - want).abs() <= want.abs() * (SKETCH_QUANTILE_REL + ROUNDING), "p{p}: {q} vs {want}");
        }
    }

    #[test]
    fn merging_in_any_order_gives_the_same_sketch() {
        let xs: Vec<f64> = (0..3000).map(|i| (f64::from(i) * 0.37).exp() % 1e9 + 1e-3).collect();
        let mut whole = QuantileSketch::default();
        xs.iter().for_each(|&x| whole.push(x));
        let mut parts: Vec<QuantileSketch> = xs
            .chunks(700)
            .map(|c| {
                let mut s = QuantileSketch::default();
                c.iter().for_each(|&x| s.push(x));
                s
            })
            .collect();
        parts.reverse();
        let mut merged = QuantileSketch::default();
        parts.iter().for_each(|p| merged.merge(p));
        assert_eq!(merged, whole);
        assert_eq!(merged.total(), 3000);
    }
}
