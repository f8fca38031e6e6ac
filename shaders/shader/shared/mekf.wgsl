// Multiplicative EKF with star-tracker calibration, 27 error states (SPEC §4; Markley &
// Crassidis 2014). Twin of cpu-reference/src/mekf.rs: δθ (0..3), δβ (3..6), δk (6..9),
// misalignment of heads 1, 2 (9..15), low-frequency oscillators (a, b) of heads 1, 2 (15..27).
// Every access to P (the compensated pair p, p_lo) is in mekf_cov.wgsl, generated with literal
// indices (shaders/codegen/); P is exactly symmetric and stored as its packed upper triangle
// (constants::mekf_p_index).
#import estimator
#import star_tracker
#import mekf_state
#import mekf_cov


fn mekf_mis(m: ptr<function, MekfGpu>, h: u32) -> vec3<real> {
    return vec3<real>((*m).mis[3u * h], (*m).mis[3u * h + 1u], (*m).mis[3u * h + 2u]);
}

fn mekf_lf_a(m: ptr<function, MekfGpu>, h: u32) -> vec3<real> {
    return vec3<real>((*m).lf_a[3u * h], (*m).lf_a[3u * h + 1u], (*m).lf_a[3u * h + 2u]);
}

/// q̂ ← δq(φ) ⊗ q̂, compensated (the attitude is the pair q, q_lo).
fn mekf_rotate(m: ptr<function, MekfGpu>, phi: vec3<real>, unit: real) {
    let r = quat_rotate_compensated(v4((*m).q), v4((*m).q_lo), phi, unit);
    (*m).q = a4(r[0]);
    (*m).q_lo = a4(r[1]);
}

/// Initialise from the first head with a measurement.
fn mekf_initialise(m: ptr<function, MekfGpu>, p: TruthParamsGpu, e: EstimatorParamsGpu, inp: StepInputs) {
    var h = 99u;
    for (var k = 0u; k < u32(p.n_heads); k = k + 1u) {
        if (h == 99u && inp.has_head[k]) {
            h = k;
        }
    }
    if (h == 99u) {
        return;
    }
    (*m).q = a4(quat_normalize(body_attitude(p, h, inp.heads[h])));
    (*m).q_lo = a4(QUAT_ZERO);
    mekf_cov_init(m, e);
    (*m).initialised = 1.0;
}

/// A head's residual z, the attitude block M of H (row-major) and the noise σ per axis.
struct MekfResidual {
    z: vec3<real>,
    mm: array<real, 9>,
    sigma: vec3<real>,
}

/// One head's residual: z, H (attitude block M, identity on its misalignment and
/// low-frequency states) and R's σ from the noise table.
fn mekf_head_residual(m: ptr<function, MekfGpu>, p: TruthParamsGpu, h: u32, q_si: vec4<real>, rate: real, pred: array<vec4<real>, 2>) -> MekfResidual {
    var corr = vec4<real>(1.0, 0.0, 0.0, 0.0);
    let cal = h < MEKF_CAL_HEADS;
    if (cal) {
        corr = quat_mul(quat_from_rotvec(mekf_lf_a(m, h)), quat_from_rotvec(mekf_mis(m, h)));
    }
    let mount = v4(p.heads[h].q_s0b);
    let cm = quat_mul(corr, mount);
    var r: MekfResidual;
    // mekf.rs `head_update_terms`: z = rotvec(r₀ ⊗ corr⁻¹), r₀ = q_SI ⊗ (mount ⊗ q̂)⁻¹ from the
    // difference: two small rotations, no rounding of the slowly varying corr ⊗ mount in z.
    // pred = mount ⊗ q̂ as a Dot2 pair (mekf_step): its plain f32 rounding would stay put.
    let r0 = quat_relative(q_si, QUAT_ZERO, pred[0], pred[1] + quat_mul(mount, v4((*m).q_lo)));
    r.z = quat_to_rotvec(quat_mul(r0, quat_conj(corr)));
    // M = A(corr ⊗ mount), row-major.
    for (var c = 0u; c < 3u; c = c + 1u) {
        var e = vec3<real>(0.0, 0.0, 0.0);
        e[c] = 1.0;
        let col = quat_rotate(cm, e);
        r.mm[c] = col.x;
        r.mm[3u + c] = col.y;
        r.mm[6u + c] = col.z;
    }
    r.sigma = str_noise_sigma(p, p.heads[h], rate);
    return r;
}

/// Apply a head's correction K z (from mekf_cov_joseph, the Joseph form
/// P − KHP − (KHP)ᵀ + K S Kᵀ as a compensated increment) to the state and reset it.
fn mekf_correct(m: ptr<function, MekfGpu>, dx: array<real, 27>, unit: real) {
    let dth = vec3<real>(dx[0], dx[1], dx[2]);
    mekf_rotate(m, dth, unit);
    // mekf.rs `apply`: each state a compensated pair (add_compensated3).
    for (var i = 0u; i < 3u; i = i + 1u) {
        let tb = two_sum_real((*m).bias[i], (*m).bias_lo[i] + dx[3u + i], unit);
        (*m).bias[i] = tb.x;
        (*m).bias_lo[i] = tb.y;
        let ts = two_sum_real((*m).scale[i], (*m).scale_lo[i] + dx[6u + i], unit);
        (*m).scale[i] = ts.x;
        (*m).scale_lo[i] = ts.y;
    }
    for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
        for (var i = 0u; i < 3u; i = i + 1u) {
            let k = 3u * hh + i;
            let tm = two_sum_real((*m).mis[k], (*m).mis_lo[k] + dx[9u + k], unit);
            (*m).mis[k] = tm.x;
            (*m).mis_lo[k] = tm.y;
            let ta = two_sum_real((*m).lf_a[k], (*m).lf_a_lo[k] + dx[MEKF_LF0 + 6u * hh + i], unit);
            (*m).lf_a[k] = ta.x;
            (*m).lf_a_lo[k] = ta.y;
            let tl = two_sum_real((*m).lf_b[k], (*m).lf_b_lo[k] + dx[MEKF_LF0 + 6u * hh + 3u + i], unit);
            (*m).lf_b[k] = tl.x;
            (*m).lf_b_lo[k] = tl.y;
        }
    }
}

/// One MEKF step k → k+1.
fn mekf_step(m: ptr<function, MekfGpu>, p: TruthParamsGpu, e: EstimatorParamsGpu, inp: StepInputs) {
    if ((*m).initialised == 0.0) {
        mekf_initialise(m, p, e, inp);
        return;
    }
    let dt = p.dt * p.gyro_period_steps;
    if (inp.has_gyro) {
        let w = (inp.gyro - v3((*m).bias)) / (vec3<real>(1.0, 1.0, 1.0) + v3((*m).scale));
        (*m).w = a3(w);
        mekf_rotate(m, w * dt, p.unit);
        // mekf::rotate_oscillators: increments with c − 1 = −2 sin²(θ/2), compensated.
        let sc = sincos_real(0.5 * p.lf_omega * dt);
        let s = 2.0 * sc.x * sc.y;
        let cm1 = -2.0 * sc.x * sc.x;
        for (var i = 0u; i < 6u; i = i + 1u) {
            let a = (*m).lf_a[i];
            let b = (*m).lf_b[i];
            let ta = two_sum_real(a, (*m).lf_a_lo[i] + (a * cm1 + b * s), p.unit);
            let tb = two_sum_real(b, (*m).lf_b_lo[i] + (b * cm1 - a * s), p.unit);
            (*m).lf_a[i] = ta.x;
            (*m).lf_a_lo[i] = ta.y;
            (*m).lf_b[i] = tb.x;
            (*m).lf_b_lo[i] = tb.y;
        }
        // D = Φ − I's attitude block and Φ P Φᵀ + Q (generated: mekf_cov.wgsl).
        let dblk = mekf_phi_block(w, dt);
        let w0 = p.lf_omega;
        let sv2 = p.sigma_v * p.sigma_v;
        let su2 = p.sigma_u * p.sigma_u;
        let qm = e.mekf_q_mis * dt;
        mekf_cov_propagate(m, dblk, -0.5 * w0 * w0 * dt * dt, w0 * dt,
            sv2 * dt + su2 * dt * dt * dt / 3.0, -0.5 * su2 * dt * dt, su2 * dt, qm, p.unit);
    }
    let rate = norm3(v3((*m).w));
    // The heads in order, each head index a literal in its own branch (see truth_advance):
    // its residual and gain terms (P Hᵀ and S, generated per head: which of P's columns its H
    // picks), then the one Joseph update and correction K z, called from this loop's single
    // site so that the driver sees its 378-entry increment once, not once per head.
    let nh = min(u32(p.n_heads), 3u);
    for (var hd = 0u; hd < nh; hd = hd + 1u) {
        // No sample from this head this step: nothing to predict or update.
        if (!inp.has_head[hd]) {
            continue;
        }
        var g: MekfGain;
        var z = vec3<real>(0.0, 0.0, 0.0);
        var have = false;
        // The head's mount ⊗ q̂ as a Dot2 pair, one site for every head (the branches below
        // hold only what needs the head's literal index).
        var mount = v4(p.heads[0].q_s0b);
        if (hd == 1u) {
            mount = v4(p.heads[1].q_s0b);
        }
        if (hd == 2u) {
            mount = v4(p.heads[2].q_s0b);
        }
        let pred = quat_mul_dot2(mount, v4((*m).q), p.unit);
        if (hd == 0u && inp.has_head[0]) {
            let r = mekf_head_residual(m, p, 0u, inp.heads[0], rate, pred);
            g = mekf_cov_gain_h0(m, r.mm, r.sigma);
            z = r.z;
            have = true;
        }
        if (hd == 1u && inp.has_head[1]) {
            let r = mekf_head_residual(m, p, 1u, inp.heads[1], rate, pred);
            g = mekf_cov_gain_h1(m, r.mm, r.sigma);
            z = r.z;
            have = true;
        }
        if (hd == 2u && inp.has_head[2]) {
            let r = mekf_head_residual(m, p, 2u, inp.heads[2], rate, pred);
            g = mekf_cov_gain_h2(m, r.mm, r.sigma);
            z = r.z;
            have = true;
        }
        if (have) {
            mekf_correct(m, mekf_cov_joseph(m, g, z, p.unit), p.unit);
        }
    }
}
