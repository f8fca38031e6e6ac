//! Metrics (SPEC §5) and ensemble statistics that merge exactly (count, mean and M2 with Chan's
//! update, min/max, fixed log-spaced histograms for p50/p95/p99), so that GPU partials and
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

/// Bins per decade of the histograms.
pub const HIST_BINS_PER_DECADE: usize = 20;
/// Lowest decade: 10^HIST_LOG10_MIN.
pub const HIST_LOG10_MIN: i32 = -12;
/// Decades covered.
pub const HIST_DECADES: usize = 18;
/// Bins: one underflow (≤ 10^min, zero included), the log bins, one overflow.
pub const HIST_BINS: usize = HIST_DECADES * HIST_BINS_PER_DECADE + 2;

/// Fixed log-spaced histogram of |x| (metrics are magnitudes), for quantiles; merging adds counts.
#[derive(Clone, Debug, PartialEq)]
pub struct LogHistogram {
    /// Counts per bin.
    pub counts: Vec<u32>,
}

impl Default for LogHistogram {
    fn default() -> Self {
        Self { counts: vec![0; HIST_BINS] }
    }
}

impl LogHistogram {
    /// Bin of a value.
    pub fn bin(x: f64) -> usize {
        let a = x.abs();
        let edges = Self::lower_edges();
        if a.is_nan() || a <= edges[0] {
            return 0;
        }
        // Bin b ≥ 1 holds [edge(b), edge(b + 1)): b = the number of edges ≤ a, with the same
        // edges `quantile` interpolates between (a device-side reduction must use this table).
        edges.partition_point(|&e| e <= a)
    }

    /// Lower edges of bins 1 … HIST_BINS − 1: 10^(HIST_LOG10_MIN + k / HIST_BINS_PER_DECADE).
    pub fn lower_edges() -> &'static [f64] {
        static EDGES: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
        EDGES.get_or_init(|| (1..HIST_BINS).map(Self::edge).collect())
    }

    /// Lower edge of a log bin.
    fn edge(b: usize) -> f64 {
        10f64.powf(f64::from(HIST_LOG10_MIN) + (b as f64 - 1.0) / HIST_BINS_PER_DECADE as f64)
    }

    /// Add one value.
    pub fn push(&mut self, x: f64) {
        self.counts[Self::bin(x)] += 1;
    }

    /// Merge counts.
    pub fn merge(&mut self, o: &LogHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += *b;
        }
    }

    /// Quantile p ∈ (0, 1): geometric interpolation inside the bin (relative resolution
    /// 10^(1/20) ≈ 12 %).
    pub fn quantile(&self, p: f64) -> f64 {
        let total: u64 = self.counts.iter().map(|&c| u64::from(c)).sum();
        if total == 0 {
            return f64::NAN;
        }
        let target = p * total as f64;
        let mut acc = 0.0;
        for (b, &c) in self.counts.iter().enumerate() {
            let next = acc + f64::from(c);
            if next >= target && c > 0 {
                if b == 0 {
                    return 0.0;
                }
                if b == HIST_BINS - 1 {
                    return Self::edge(b);
                }
                let f = ((target - acc) / f64::from(c)).clamp(0.0, 1.0);
                let (lo, hi) = (Self::edge(b), Self::edge(b + 1));
                return lo * (hi / lo).powf(f);
            }
            acc = next;
        }
        Self::edge(HIST_BINS - 1)
    }
}

/// Moments and histogram of one metric at one logged time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricStats {
    /// Moments.
    pub moments: Moments,
    /// Histogram.
    pub hist: LogHistogram,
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

    /// Quantile from the histogram, clamped to the exact [min, max].
    pub fn quantile(&self, p: f64) -> f64 {
        if self.moments.count == 0 {
            return f64::NAN;
        }
        self.hist.quantile(p).clamp(self.moments.min, self.moments.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chan's merge and a single Welford pass agree to rounding.
    const MERGE_REL: f64 = 1e-12;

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

    #[test]
    fn quantiles_are_within_a_bin() {
        let mut h = LogHistogram::default();
        for i in 1..=10000 {
            h.push(f64::from(i) * 1e-3);
        }
        for p in [0.5, 0.95, 0.99] {
            let q = h.quantile(p);
            let want = p * 10.0;
            assert!((q / want - 1.0).abs() < 0.13, "p{p}: {q} vs {want}");
        }
    }
}
