// The full per-instance pipeline: truth, sensors and the four estimators side by side, n_steps
// steps per dispatch with every state in registers inside the loop (SPEC §2–§4).
// In the steady window it folds each step into the run's accumulators (run_acc.wgsl); the
// logged-time metrics are the `run` stage's. Twin of cpu-reference/src/bank.rs and the step
// loop of run.rs `simulate`.
#import truth_step
#import kf
#import smo
#import mekf
#import run_acc

// The trace holds PIPELINE_TRACE_WIDTH reals per instance and step (a shared constant): q (4)
// and ω (3) of KF, EKF, SMO and MEKF, then the MEKF's initialised flag (ESTIMATES_TRACE_WIDTH
// reals), then the step's truth record (truth_step.wgsl `truth_record`).

@group(0) @binding(0) var<uniform> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read> est_params: array<EstimatorParamsGpu>;
@group(0) @binding(3) var<storage, read_write> states: array<TruthStateGpu>;
/// KF of instance i at 2i, EKF at 2i + 1.
@group(0) @binding(4) var<storage, read_write> filters: array<Filter7Gpu>;
@group(0) @binding(5) var<storage, read_write> smos: array<SmoGpu>;
@group(0) @binding(6) var<storage, read_write> mekfs: array<MekfGpu>;
/// Summary accumulators, advanced in the steady window (steps ≥ u.window_start).
@group(0) @binding(7) var<storage, read_write> accs: array<RunAccGpu>;
@group(0) @binding(8) var<storage, read_write> trace: array<real>;

/// Invocations per workgroup, set when the pipeline is built (results never depend on it).
override WORKGROUP_SIZE: u32 = 64u;

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
    if (i >= u.count) {
        return;
    }
    let p = params[i];
    let e = est_params[i];
    var c = truth_load(states[i]);
    var kf = filters[2u * i];
    var ekf = filters[2u * i + 1u];
    var smo = smos[i];
    var mk = mekfs[i];
    // Steps step0 + 1 … step0 + n_steps are reached here; any of them in the window?
    let window = u.step0 + u.n_steps >= u.window_start;
    var acc: RunAccGpu;
    if (window) {
        acc = accs[i];
    }
    for (var j = 0u; j < u.n_steps; j = j + 1u) {
        let inp = truth_advance(p, &c, u.step0 + j, u.key, u.run_base + i);
        kf_step(&kf, p, e, inp);
        ekf_step(&ekf, p, e, inp);
        mekf_step(&mk, p, e, inp);
        smo_step(&smo, p, e, inp);
        if (u.step0 + j + 1u >= u.window_start) {
            run_window_step(&acc, p, inp, c.q, filter7_q(&kf), filter7_q(&ekf), v4(smo.q), v4(mk.q), mk.initialised != 0.0);
        }
        if (u.trace != 0u) {
            let base = (i * u.n_steps + j) * PIPELINE_TRACE_WIDTH;
            for (var c = 0u; c < 7u; c = c + 1u) {
                trace[base + EST_KF_X + c] = kf.x[c];
                trace[base + EST_EKF_X + c] = ekf.x[c];
            }
            for (var c = 0u; c < 4u; c = c + 1u) {
                trace[base + EST_SMO_Q + c] = smo.q[c];
                trace[base + EST_MEKF_Q + c] = mk.q[c];
            }
            for (var c = 0u; c < 3u; c = c + 1u) {
                trace[base + EST_SMO_W + c] = smo.w[c];
                trace[base + EST_MEKF_W + c] = mk.w[c];
            }
            trace[base + EST_MEKF_ON] = mk.initialised;
            let rec = truth_record(c, inp);
            for (var r = 0u; r < TRACE_WIDTH; r = r + 1u) {
                trace[base + ESTIMATES_TRACE_WIDTH + r] = rec[r];
            }
        }
    }
    states[i] = truth_store(c);
    filters[2u * i] = kf;
    filters[2u * i + 1u] = ekf;
    smos[i] = smo;
    mekfs[i] = mk;
    if (window) {
        accs[i] = acc;
    }
}
