// Estimator inputs and shared measurement preprocessing (SPEC §4).
// Twin of cpu-reference/src/estimator.rs.
#import quaternion
#import params
#import lvlh

/// Estimator settings per instance (cpu-reference params::EstimatorParams, flattened).
/// Host twin: attmc::gpu::EstimatorParamsGpu.
struct EstimatorParamsGpu {
    initial_q_bl: array<real, 4>,
    initial_rate: array<real, 3>,
    /// KF then EKF tuning: p0, q_quat, q_rate, r_gyro, r_quat.
    kf: array<real, 5>,
    ekf: array<real, 5>,
    smo_luenberger: array<real, 7>,
    smo_switching: array<real, 7>,
    smo_boundary_layer: real,
    smo_substeps: real,
    mekf_p0_attitude: real,
    mekf_p0_bias: real,
    mekf_p0_scale: real,
    mekf_p0_mis: array<real, 3>,
    mekf_q_mis: real,
    /// σ² of the low-frequency error, head-major (3 heads × 3 axes).
    mekf_lf_variance: array<real, 9>,
}

/// (q̇_BL, ω̇_BI) of the model the EKF and the SMO propagate: Euler's equations with u, and
/// q̇ = ½[0; ω_BI] ⊗ q − ½ q ⊗ [0; ω_LI]. Twin of estimator::lvlh_model.
struct LvlhDeriv {
    q: vec4<real>,
    w: vec3<real>,
}

fn lvlh_model(p: TruthParamsGpu, q: vec4<real>, w: vec3<real>, u: vec3<real>) -> LvlhDeriv {
    let w_li = vec4<real>(0.0, omega_li(p));
    let qd = quat_derivative(q, w) + (-0.5) * quat_mul(q, w_li);
    return LvlhDeriv(qd, mat_vec(p.inertia_inv, -cross3(w, mat_vec(p.inertia, w)) + u));
}

/// What every estimator is fed at the end of a step.
struct StepInputs {
    t: real,
    control: vec3<real>,
    has_gyro: bool,
    gyro: vec3<real>,
    has_head: array<bool, 3>,
    heads: array<vec4<real>, 3>,
}

/// q_BI,m = q_S0←B⁻¹ ⊗ q_SI,m.
fn body_attitude(p: TruthParamsGpu, h: u32, q_si: vec4<real>) -> vec4<real> {
    return quat_mul(quat_conj(v4(p.heads[h].q_s0b)), q_si);
}

/// q_BL,m = q_BI,m ⊗ q_LI(t)⁻¹.
fn body_lvlh_attitude(p: TruthParamsGpu, h: u32, q_si: vec4<real>, t: real) -> vec4<real> {
    return quat_mul(body_attitude(p, h, q_si), quat_conj(q_li(p, t)));
}

/// q or −q, whichever has a non-negative dot product with `reference`.
fn match_hemisphere(q: vec4<real>, reference: vec4<real>) -> vec4<real> {
    if (dot(q, reference) < 0.0) {
        return -q;
    }
    return q;
}

/// Mean of the available heads' q_BL (hemisphere-aligned, normalised); w = 0 marks none.
fn mean_body_lvlh(p: TruthParamsGpu, inp: StepInputs, reference: vec4<real>) -> vec4<real> {
    // Heads 0, 1, 2 written out, each head index a literal (see truth_advance).
    var sum = vec4<real>(0.0, 0.0, 0.0, 0.0);
    var n = 0u;
    let nh = u32(p.n_heads);
    if (nh > 0u && inp.has_head[0]) {
        sum = sum + match_hemisphere(body_lvlh_attitude(p, 0u, inp.heads[0], inp.t), reference);
        n = n + 1u;
    }
    if (nh > 1u && inp.has_head[1]) {
        sum = sum + match_hemisphere(body_lvlh_attitude(p, 1u, inp.heads[1], inp.t), reference);
        n = n + 1u;
    }
    if (nh > 2u && inp.has_head[2]) {
        sum = sum + match_hemisphere(body_lvlh_attitude(p, 2u, inp.heads[2], inp.t), reference);
        n = n + 1u;
    }
    if (n == 0u) {
        return vec4<real>(0.0, 0.0, 0.0, 0.0);
    }
    return quat_normalize(sum);
}

/// Inverse of a symmetric positive definite 3×3 (row-major), by the adjugate.
fn inverse3(m: array<real, 9>) -> array<real, 9> {
    let c00 = m[4] * m[8] - m[5] * m[7];
    let c01 = m[5] * m[6] - m[3] * m[8];
    let c02 = m[3] * m[7] - m[4] * m[6];
    let det = m[0] * c00 + m[1] * c01 + m[2] * c02;
    let inv_det = 1.0 / det;
    return array<real, 9>(
        c00 * inv_det, (m[2] * m[7] - m[1] * m[8]) * inv_det, (m[1] * m[5] - m[2] * m[4]) * inv_det,
        c01 * inv_det, (m[0] * m[8] - m[2] * m[6]) * inv_det, (m[2] * m[3] - m[0] * m[5]) * inv_det,
        c02 * inv_det, (m[1] * m[6] - m[0] * m[7]) * inv_det, (m[0] * m[4] - m[1] * m[3]) * inv_det,
    );
}
