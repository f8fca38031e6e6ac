// The `metrics` stage: ensemble statistics of a batch on the device (SPEC §5), in two phases
// over the same rows (logged sample × metric). Phase 0: each invocation folds a fixed block of
// instances, in instance order, into Welford moments (a partial that the host merges in f64
// with Chan's update, in block order). Phase 1: the same blocks add their values' quantile-sketch
// buckets to u32 counts with atomics (integer sums: order-free), in a window per row that the
// host sizes from phase 0's minimum, maximum and smallest magnitude, so that every finite value
// has its bucket.
// Values of an estimator that diverged in that run (the host's per-metric mask) are left out,
// as are non-finite values. Twin of cpu-reference/src/metrics.rs (`Moments::push`,
// `sketch_key`) as driven by attmc's `EnsembleStats::add`.
#import run_acc

/// Host twin: attmc::gpu::ReduceUniformGpu.
struct ReduceUniformGpu {
    /// Instances in the batch.
    count: u32,
    /// Instances per block (one invocation each).
    block: u32,
    n_blocks: u32,
    /// 0: moments into `partials`; 1: sketch counts into `hist`.
    phase: u32,
    /// Rows (logged samples × metrics) in this dispatch.
    n_rows: u32,
    /// First row of this dispatch (the partials and windows are this dispatch's rows only).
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
    /// Smallest |x|.
    min_abs: real,
}

@group(0) @binding(0) var<storage, read> r: ReduceUniformGpu;
/// The `run` stage's metrics: [(sample · RUN_N_METRICS + metric) · count + instance].
@group(0) @binding(1) var<storage, read> metrics: array<real>;
/// Per instance, bit s set: the metric columns of summary slot s are left out (that estimator
/// diverged in that run; run.rs `metric_estimator`, `EstimatorSummary::diverged`).
@group(0) @binding(2) var<storage, read> excluded: array<u32>;
/// Phase 1, two per row of this dispatch: (first element in `hist`, segment A's first key, its
/// number of keys, segment B's first key), (B's number of keys, 0, 0, 0); the segments leave
/// out the keys of magnitudes below the row's smallest |x| when its values have both signs.
/// Keys outside are not counted (the host checks every value was).
@group(0) @binding(3) var<storage, read> windows: array<vec4<u32>>;
/// Phase 0: [(row − row0) · n_blocks + block].
@group(0) @binding(4) var<storage, read_write> partials: array<MomentsGpu>;
/// Phase 1: sketch counts, each row's window after the previous row's.
@group(0) @binding(5) var<storage, read_write> hist: array<atomic<u32>>;
/// 2^(k − SKETCH_OCTAVE0) for every octave k of the sketch (metrics.rs `sketch_octaves`; +∞
/// where f32 has no such power).
@group(0) @binding(6) var<storage, read> octaves: array<real>;

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

/// Quantile-sketch bucket of x (metrics.rs `sketch_key`): SKETCH_ZERO_KEY plus the bucket of
/// |x|, minus it for x < 0, so that keys ascend with the values.
fn sketch_key(x: real) -> u32 {
    let m = magnitude_key(abs(x));
    return select(SKETCH_ZERO_KEY + m, SKETCH_ZERO_KEY - m, x < 0.0);
}

/// Quantile-sketch bucket of |x| (metrics.rs `magnitude_key`): 0 below 2^-SKETCH_OCTAVE0, else
/// (octave + SKETCH_OCTAVE0) · 2^SKETCH_SUB_BITS + the mantissa's first SKETCH_SUB_BITS bits + 1,
/// with |x| = 1.m · 2^octave. Found by comparisons only, with exact operands: the octave by a
/// binary search of `octaves`, the leading bits by one of 2^octave · (1 + j / 2^SKETCH_SUB_BITS),
/// a product of a power of two and a short number, exact in f32 and f64 on every device.
fn magnitude_key(a: real) -> u32 {
    if (!(a >= octaves[0])) {
        return 0u;
    }
    var lo = 0u;
    var hi = arrayLength(&octaves);
    while (hi - lo > 1u) {
        let mid = (lo + hi) / 2u;
        if (octaves[mid] <= a) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = octaves[lo];
    let subs = 1u << SKETCH_SUB_BITS;
    var j0 = 0u;
    var j1 = subs;
    while (j1 - j0 > 1u) {
        let mid = (j0 + j1) / 2u;
        if (p * (1.0 + real(mid) / real(subs)) <= a) {
            j0 = mid;
        } else {
            j1 = mid;
        }
    }
    return lo * subs + j0 + 1u;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (g >= r.n_rows * r.n_blocks) {
        return;
    }
    let b = g % r.n_blocks;
    let row = g / r.n_blocks;
    let bit = 1u << run_metric_slot((r.row0 + row) % RUN_N_METRICS);
    let end = min((b + 1u) * r.block, r.count);
    if (r.phase == 1u) {
        let w = windows[2u * row];
        let n_b = windows[2u * row + 1u].x;
        for (var i = b * r.block; i < end; i = i + 1u) {
            let x = metrics[(r.row0 + row) * r.count + i];
            if ((excluded[i] & bit) != 0u || !is_finite_real(x)) {
                continue;
            }
            // Segment A from key w.y (w.z keys), then segment B from key w.w (n_b keys); a key
            // outside both wraps past the window's length and is not counted (the host checks).
            let key = sketch_key(x);
            var k = key - w.y;
            if (k >= w.z) {
                k = w.z + (key - w.w);
            }
            if (k < w.z + n_b) {
                atomicAdd(&hist[w.x + k], 1u);
            }
        }
        return;
    }
    var mo = MomentsGpu(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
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
            mo.min_abs = abs(x);
        } else {
            mo.min = min(mo.min, x);
            mo.max = max(mo.max, x);
            mo.min_abs = min(mo.min_abs, abs(x));
        }
        mo.sum_sq = mo.sum_sq + x * x;
    }
    partials[g] = mo;
}
