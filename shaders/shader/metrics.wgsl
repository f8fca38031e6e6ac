// The `metrics` stage: ensemble statistics of a batch on the device (SPEC §5). Per logged
// sample × metric, each invocation folds a fixed block of instances, in instance order, into
// Welford moments (a partial that the host merges in f64 with Chan's update, in block order)
// and adds the values' log bins to a u32 histogram with atomics (integer sums: order-free).
// Values of an estimator that diverged in that run (the host's per-metric mask) are left out, as are
// non-finite values. Twin of cpu-reference/src/metrics.rs (`Moments::push`,
// `LogHistogram::bin`) as driven by attmc's `EnsembleStats::add`.
#import run_acc

/// Host twin: attmc::gpu::ReduceUniformGpu.
struct ReduceUniformGpu {
    /// Instances in the batch.
    count: u32,
    /// Instances per block (one invocation each).
    block: u32,
    n_blocks: u32,
    /// Histogram bins per (sample, metric): metrics.rs HIST_BINS.
    hist_bins: u32,
    /// Rows (logged samples × metrics) in this dispatch.
    n_rows: u32,
    /// First row of this dispatch (the partials and histograms are this dispatch's rows only).
    row0: u32,
    pad1: u32,
    pad2: u32,
}

/// Welford moments of one block. Host twin: attmc::gpu::MomentsGpu.
struct MomentsGpu {
    count: real,
    mean: real,
    m2: real,
    min: real,
    max: real,
    sum_sq: real,
}

@group(0) @binding(0) var<uniform> r: ReduceUniformGpu;
/// The `run` stage's metrics: [(sample · RUN_N_METRICS + metric) · count + instance].
@group(0) @binding(1) var<storage, read> metrics: array<real>;
/// Per instance, bit k set: metric column k is left out (its estimator diverged in that run;
/// the host's run.rs `metric_estimator` and `EstimatorSummary::diverged`).
@group(0) @binding(2) var<storage, read> excluded: array<u32>;
/// Lower edges of histogram bins 1 … hist_bins − 1 (metrics.rs LogHistogram::lower_edges).
@group(0) @binding(3) var<storage, read> edges: array<real>;
/// [(sample · RUN_N_METRICS + metric) · n_blocks + block].
@group(0) @binding(4) var<storage, read_write> partials: array<MomentsGpu>;
/// [(sample · RUN_N_METRICS + metric) · hist_bins + bin].
@group(0) @binding(5) var<storage, read_write> hist: array<atomic<u32>>;

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

/// Log bin of |x| (metrics.rs LogHistogram::bin): 0 at or below the first edge, else the
/// number of edges ≤ |x| (binary search over the sorted edges).
fn log_bin(x: real) -> u32 {
    let a = abs(x);
    if (!(a > edges[0])) {
        return 0u;
    }
    var lo = 0u;
    var hi = r.hist_bins - 1u;
    while (lo < hi) {
        let mid = (lo + hi) / 2u;
        if (edges[mid] <= a) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return lo;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (g >= r.n_rows * r.n_blocks) {
        return;
    }
    let b = g % r.n_blocks;
    let row = g / r.n_blocks;
    let bit = 1u << ((r.row0 + row) % RUN_N_METRICS);
    var mo = MomentsGpu(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let end = min((b + 1u) * r.block, r.count);
    for (var i = b * r.block; i < end; i = i + 1u) {
        let x = metrics[(r.row0 + row) * r.count + i];
        if ((excluded[i] & bit) != 0u || !is_finite_real(x)) {
            continue;
        }
        mo.count = mo.count + 1.0;
        let d = x - mo.mean;
        mo.mean = mo.mean + d / mo.count;
        mo.m2 = mo.m2 + d * (x - mo.mean);
        if (mo.count == 1.0) {
            mo.min = x;
            mo.max = x;
        } else {
            mo.min = min(mo.min, x);
            mo.max = max(mo.max, x);
        }
        mo.sum_sq = mo.sum_sq + x * x;
        atomicAdd(&hist[row * r.hist_bins + log_bin(x)], 1u);
    }
    partials[g] = mo;
}
