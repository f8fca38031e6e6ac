// Star-tracker heads (SPEC §3, eq 3.61). Twin of cpu-reference/src/star_tracker.rs.
#import rng
#import quaternion
#import params

/// Table 3.2 noise 1σ per sensor axis at body rate `rate`, linear between breakpoints, clamped.
fn str_noise_sigma(p: TruthParamsGpu, hd: HeadGpu, rate: real) -> vec3<real> {
    let r = p.noise_rates;
    var out = vec3<real>(0.0, 0.0, 0.0);
    for (var axis = 0u; axis < 3u; axis = axis + 1u) {
        let s0 = hd.noise_sigma[axis * 4u];
        let s3 = hd.noise_sigma[axis * 4u + 3u];
        var v: real = s3;
        if (rate <= r[0]) {
            v = s0;
        } else if (rate < r[3]) {
            for (var i = 0u; i < 3u; i = i + 1u) {
                if (rate >= r[i] && rate < r[i + 1u]) {
                    let f = (rate - r[i]) / (r[i + 1u] - r[i]);
                    let a = hd.noise_sigma[axis * 4u + i];
                    let b = hd.noise_sigma[axis * 4u + i + 1u];
                    v = a + f * (b - a);
                }
            }
        }
        out[axis] = v;
    }
    return out;
}

/// Low-frequency error rotation vector A sin(ω t + φ) per axis.
fn str_low_frequency(p: TruthParamsGpu, hd: HeadGpu, t: real) -> vec3<real> {
    var v = vec3<real>(0.0, 0.0, 0.0);
    for (var axis = 0u; axis < 3u; axis = axis + 1u) {
        let sc = sincos_real(p.lf_omega * t + hd.lf_phase[axis]);
        v[axis] = hd.lf_amplitude[axis] * sc.x;
    }
    return v;
}

/// Head `hd`'s measured q_SI (eq 3.61), 3 normals from block 0 of its stream at `step`:
/// D ⊗ (q_S0←B ⊗ q_BI), D = δq_noise ⊗ δq_lf ⊗ δq_bias ⊗ δq_mis composed near the identity
/// (quat_near), q_S0←B ⊗ q_BI a Dot2 pair over the truth's whole attitude (q_bi + q_bi_lo), and
/// the sum rounded once: no f32 rounding that stays put from step to step (docs/validation.md).
fn str_measure(p: TruthParamsGpu, hd: HeadGpu, q_bi: vec4<real>, q_bi_lo: vec4<real>, rate: real, t: real, ctx: StreamCtx, step: u32) -> vec4<real> {
    let n = stream_normals4(ctx, step, 0u).xyz;
    let noise = n * str_noise_sigma(p, hd, rate);
    let q_noise = quat_from_rotvec(noise);
    let q_lf = quat_from_rotvec(str_low_frequency(p, hd, t));
    let d = quat_near_mul(quat_near_mul(quat_near_mul(quat_near(q_noise), quat_near(q_lf)), quat_near(v4(hd.q_bias))), quat_near(v4(hd.q_mis)));
    let mount = v4(hd.q_s0b);
    let r = quat_mul_dot2(mount, q_bi, p.unit);
    return r[0] + ((r[1] + quat_mul(mount, q_bi_lo)) + quat_mul(vec4<real>(-d.x, d.yzw), r[0]));
}
