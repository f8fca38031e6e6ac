// Rate-integrating gyro (SPEC §3, eq 3.63–3.66). Twin of cpu-reference/src/gyro.rs.
#import rng
#import quaternion
#import params

/// Mean rate over the interval from the attitude change (taken from the difference), as the two
/// parts of quat_rotvec_parts over the interval (gyro.rs `mean_rate`).
fn gyro_mean_rate(q_now: vec4<real>, q_now_lo: vec4<real>, q_prev: vec4<real>, q_prev_lo: vec4<real>, interval: real) -> array<vec3<real>, 2> {
    let r = quat_rotvec_parts(quat_relative(q_now, q_now_lo, q_prev, q_prev_lo));
    return array<vec3<real>, 2>(r[0] / interval, r[1] / interval);
}

/// A gyro sample and the next bias.
struct GyroSample {
    w_m: vec3<real>,
    bias: vec3<real>,
}

/// One sample: N1 from block 0, N2 from block 1 of the gyro stream at `step`.
fn gyro_sample(p: TruthParamsGpu, interval: real, w_mean: array<vec3<real>, 2>, bias: vec3<real>, ctx: StreamCtx, step: u32) -> GyroSample {
    let n1 = stream_normals4(ctx, step, 0u).xyz;
    let n2 = stream_normals4(ctx, step, 1u).xyz;
    let bias_next = bias + n2 * (p.sigma_u * sqrt(interval));
    let white = sqrt(p.sigma_v * p.sigma_v / interval + p.sigma_u * p.sigma_u * interval / 12.0);
    // ω̄'s large part last (gyro.rs `sample`).
    let w = w_mean[0] + w_mean[1];
    let rest = w_mean[1] + v3(p.scale_factor) * w + 0.5 * (bias_next + bias) + n1 * white;
    return GyroSample(w_mean[0] + rest, bias_next);
}
