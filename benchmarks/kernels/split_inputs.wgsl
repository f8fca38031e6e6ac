// Benchmark-only (the "split" section of benchmarks/README.md): the estimators fed the step
// inputs that the `truth` stage recorded in its trace (truth_step.wgsl `truth_record`), to
// time split kernels against the fused `pipeline` stage. Not a product stage.
#import truth_step
#import kf
#import smo
#import mekf

@group(0) @binding(0) var<storage, read> u: TruthStepUniform;
@group(0) @binding(1) var<storage, read> params: array<TruthParamsGpu>;
@group(0) @binding(2) var<storage, read> est_params: array<EstimatorParamsGpu>;
/// The truth stage's trace of this dispatch's steps: TRACE_WIDTH reals per instance and step.
@group(0) @binding(3) var<storage, read> inputs: array<real>;

override WORKGROUP_SIZE: u32 = 64u;

/// What truth_advance returned at step u.step0 + j, rebuilt from its truth record.
fn recorded_inputs(p: TruthParamsGpu, i: u32, j: u32) -> StepInputs {
    let b = (i * u.n_steps + j) * TRACE_WIDTH;
    var inp: StepInputs;
    inp.t = real(u.step0 + j + 1u) * p.dt;
    inp.control = vec3<real>(inputs[b + 29u], inputs[b + 30u], inputs[b + 31u]);
    inp.has_gyro = inputs[b + 7u] != 0.0;
    inp.gyro = vec3<real>(inputs[b + 8u], inputs[b + 9u], inputs[b + 10u]);
    for (var h = 0u; h < 3u; h = h + 1u) {
        let c = b + 11u + 5u * h;
        inp.has_head[h] = inputs[c] != 0.0;
        inp.heads[h] = vec4<real>(inputs[c + 1u], inputs[c + 2u], inputs[c + 3u], inputs[c + 4u]);
    }
    return inp;
}
