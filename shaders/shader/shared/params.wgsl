// Per-instance parameters and truth state as the GPU stores them: structs of `real` scalars and
// arrays only (no vectors, whose f64 alignment is 32), so the layout is the same dense array in
// f32 and f64, without padding. Host twins:
// attmc::gpu::{TruthParamsGpu, TruthStateGpu}; built from attmc_reference::params.

/// One star-tracker head (cpu-reference params::HeadParams).
struct HeadGpu {
    q_s0b: array<real, 4>,
    q_mis: array<real, 4>,
    q_bias: array<real, 4>,
    lf_amplitude: array<real, 3>,
    lf_phase: array<real, 3>,
    /// 1σ noise per sensor axis (rows X, Y, Z) at each of the 4 rate breakpoints, rad.
    noise_sigma: array<real, 12>,
}

/// Everything the truth step needs (cpu-reference params::InstanceParams, flattened).
struct TruthParamsGpu {
    dt: real,
    omega0: real,
    q_li0: array<real, 4>,
    inertia: array<real, 9>,
    inertia_inv: array<real, 9>,
    gg_scale: real,
    drag_force: real,
    drag_cp: array<real, 3>,
    srp_force: real,
    srp_cp: array<real, 3>,
    sun_eci: array<real, 3>,
    mag_field: real,
    mag_dipole: array<real, 3>,
    kp: array<real, 3>,
    kd: array<real, 3>,
    q_des: array<real, 4>,
    saturation: array<real, 3>,
    /// 1 when the per-axis saturation applies, else 0.
    saturate: real,
    gyro_period_steps: real,
    sigma_v: real,
    sigma_u: real,
    scale_factor: array<real, 3>,
    str_period_steps: real,
    n_heads: real,
    /// Normal Mode rate limit, rad/s; negative = gate off.
    max_rate: real,
    lf_omega: real,
    noise_rates: array<real, 4>,
    heads: array<HeadGpu, 3>,
    /// 1.0 from the host: the factor that keeps compensated sums from being folded.
    unit: real,
}

/// Truth state of one instance (cpu-reference truth::TruthState; the step index is shared).
struct TruthStateGpu {
    q_bi: array<real, 4>,
    w_bi: array<real, 3>,
    gyro_bias: array<real, 3>,
    q_bi_gyro: array<real, 4>,
    q_bi_lo: array<real, 4>,
    q_bi_gyro_lo: array<real, 4>,
}

fn v4(a: array<real, 4>) -> vec4<real> {
    return vec4<real>(a[0], a[1], a[2], a[3]);
}

fn a4(v: vec4<real>) -> array<real, 4> {
    return array<real, 4>(v.x, v.y, v.z, v.w);
}

fn v3(a: array<real, 3>) -> vec3<real> {
    return vec3<real>(a[0], a[1], a[2]);
}

fn a3(v: vec3<real>) -> array<real, 3> {
    return array<real, 3>(v.x, v.y, v.z);
}

/// Row-major 3×3 array times a vector.
fn mat_vec(m: array<real, 9>, x: vec3<real>) -> vec3<real> {
    return vec3<real>(
        m[0] * x.x + m[1] * x.y + m[2] * x.z,
        m[3] * x.x + m[4] * x.y + m[5] * x.z,
        m[6] * x.x + m[7] * x.y + m[8] * x.z,
    );
}
