// Multiplicative EKF with star-tracker calibration, 27 error states (SPEC §4; Markley &
// Crassidis 2014). Twin of cpu-reference/src/mekf.rs: δθ (0..3), δβ (3..6), δk (6..9),
// misalignment of heads 1, 2 (9..15), low-frequency oscillators (a, b) of heads 1, 2 (15..27).
#import estimator
#import star_tracker

const MEKF_N: u32 = 27u;
const MEKF_LF0: u32 = 15u;
const MEKF_CAL_HEADS: u32 = 2u;

/// Host twin: attmc::gpu_pipeline::MekfGpu.
struct MekfGpu {
    initialised: real,
    q: array<real, 4>,
    bias: array<real, 3>,
    scale: array<real, 3>,
    mis: array<real, 6>,
    lf_a: array<real, 6>,
    lf_b: array<real, 6>,
    w: array<real, 3>,
    p: array<real, 729>,
}

fn mekf_mis(m: ptr<function, MekfGpu>, h: u32) -> vec3<real> {
    return vec3<real>((*m).mis[3u * h], (*m).mis[3u * h + 1u], (*m).mis[3u * h + 2u]);
}

fn mekf_lf_a(m: ptr<function, MekfGpu>, h: u32) -> vec3<real> {
    return vec3<real>((*m).lf_a[3u * h], (*m).lf_a[3u * h + 1u], (*m).lf_a[3u * h + 2u]);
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
    for (var i = 0u; i < 729u; i = i + 1u) {
        (*m).p[i] = 0.0;
    }
    for (var i = 0u; i < 3u; i = i + 1u) {
        (*m).p[i * 28u] = e.mekf_p0_attitude * e.mekf_p0_attitude;
        (*m).p[(3u + i) * 28u] = e.mekf_p0_bias * e.mekf_p0_bias;
        (*m).p[(6u + i) * 28u] = e.mekf_p0_scale * e.mekf_p0_scale;
        for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
            let s = e.mekf_p0_mis[hh];
            (*m).p[(9u + 3u * hh + i) * 28u] = s * s;
            let v = e.mekf_lf_variance[3u * hh + i];
            (*m).p[(MEKF_LF0 + 6u * hh + i) * 28u] = v;
            (*m).p[(MEKF_LF0 + 6u * hh + 3u + i) * 28u] = v;
        }
    }
    (*m).initialised = 1.0;
}

/// Φ P Φᵀ with Φ = I except the 3×9 attitude block and the oscillators' [[α, β], [−β, α]].
fn mekf_propagate_covariance(m: ptr<function, MekfGpu>, blk: array<real, 27>, alpha: real, beta: real) {
    // Rows (A = Φ P): the attitude rows read rows 0..9 of the old P.
    var rows: array<real, 81>;
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var j = 0u; j < MEKF_N; j = j + 1u) {
            var acc: real = 0.0;
            for (var c = 0u; c < 9u; c = c + 1u) {
                acc = acc + blk[r * 9u + c] * (*m).p[c * MEKF_N + j];
            }
            rows[r * MEKF_N + j] = acc;
        }
    }
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var j = 0u; j < MEKF_N; j = j + 1u) {
            (*m).p[r * MEKF_N + j] = rows[r * MEKF_N + j];
        }
    }
    for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
        for (var i = 0u; i < 3u; i = i + 1u) {
            let ra = MEKF_LF0 + 6u * hh + i;
            let rb = ra + 3u;
            for (var j = 0u; j < MEKF_N; j = j + 1u) {
                let pa = (*m).p[ra * MEKF_N + j];
                let pb = (*m).p[rb * MEKF_N + j];
                (*m).p[ra * MEKF_N + j] = alpha * pa + beta * pb;
                (*m).p[rb * MEKF_N + j] = alpha * pb - beta * pa;
            }
        }
    }
    // Columns (B = A Φᵀ).
    var cols: array<real, 81>;
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var i = 0u; i < MEKF_N; i = i + 1u) {
            var acc: real = 0.0;
            for (var c = 0u; c < 9u; c = c + 1u) {
                acc = acc + (*m).p[i * MEKF_N + c] * blk[r * 9u + c];
            }
            cols[r * MEKF_N + i] = acc;
        }
    }
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var i = 0u; i < MEKF_N; i = i + 1u) {
            (*m).p[i * MEKF_N + r] = cols[r * MEKF_N + i];
        }
    }
    for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
        for (var k = 0u; k < 3u; k = k + 1u) {
            let ca = MEKF_LF0 + 6u * hh + k;
            let cb = ca + 3u;
            for (var i = 0u; i < MEKF_N; i = i + 1u) {
                let xa = (*m).p[i * MEKF_N + ca];
                let xb = (*m).p[i * MEKF_N + cb];
                (*m).p[i * MEKF_N + ca] = alpha * xa + beta * xb;
                (*m).p[i * MEKF_N + cb] = alpha * xb - beta * xa;
            }
        }
    }
}

/// One head's update: residual z, H (attitude block M, identity on its misalignment and
/// low-frequency states), R from the noise table; Joseph form as P − KHP − (KHP)ᵀ + K S Kᵀ.
fn mekf_head_update(m: ptr<function, MekfGpu>, p: TruthParamsGpu, h: u32, q_si: vec4<real>, rate: real) {
    var corr = vec4<real>(1.0, 0.0, 0.0, 0.0);
    let cal = h < MEKF_CAL_HEADS;
    if (cal) {
        corr = quat_mul(quat_from_rotvec(mekf_lf_a(m, h)), quat_from_rotvec(mekf_mis(m, h)));
    }
    let cm = quat_mul(corr, v4(p.heads[h].q_s0b));
    let predicted = quat_mul(cm, v4((*m).q));
    let z = quat_to_rotvec(quat_mul(q_si, quat_conj(predicted)));
    // M = A(corr ⊗ mount), row-major.
    var mm: array<real, 9>;
    for (var c = 0u; c < 3u; c = c + 1u) {
        var e = vec3<real>(0.0, 0.0, 0.0);
        e[c] = 1.0;
        let col = quat_rotate(cm, e);
        mm[c] = col.x;
        mm[3u + c] = col.y;
        mm[6u + c] = col.z;
    }
    let mis0 = 9u + 3u * h;
    let lf0 = MEKF_LF0 + 6u * h;
    // PHᵀ (N × 3).
    var pht: array<real, 81>;
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        for (var r = 0u; r < 3u; r = r + 1u) {
            var acc: real = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) {
                acc = acc + (*m).p[i * MEKF_N + c] * mm[r * 3u + c];
            }
            if (cal) {
                acc = acc + (*m).p[i * MEKF_N + mis0 + r];
                acc = acc + (*m).p[i * MEKF_N + lf0 + r];
            }
            pht[i * 3u + r] = acc;
        }
    }
    // S = H (P Hᵀ) + R.
    let sigma = str_noise_sigma(p, h, rate);
    var s: array<real, 9>;
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var q = 0u; q < 3u; q = q + 1u) {
            var acc: real = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) {
                acc = acc + mm[r * 3u + c] * pht[c * 3u + q];
            }
            if (cal) {
                acc = acc + pht[(mis0 + r) * 3u + q];
                acc = acc + pht[(lf0 + r) * 3u + q];
            }
            s[r * 3u + q] = acc;
        }
        s[r * 4u] = s[r * 4u] + sigma[r] * sigma[r];
    }
    let sinv = inverse3(s);
    var k: array<real, 81>;
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        for (var c = 0u; c < 3u; c = c + 1u) {
            var acc: real = 0.0;
            for (var d = 0u; d < 3u; d = d + 1u) {
                acc = acc + pht[i * 3u + d] * sinv[d * 3u + c];
            }
            k[i * 3u + c] = acc;
        }
    }
    var dx: array<real, 27>;
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        dx[i] = k[i * 3u] * z.x + k[i * 3u + 1u] * z.y + k[i * 3u + 2u] * z.z;
    }
    // KS (N × 3) for K S Kᵀ.
    var ks: array<real, 81>;
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        for (var c = 0u; c < 3u; c = c + 1u) {
            ks[i * 3u + c] = k[i * 3u] * s[c] + k[i * 3u + 1u] * s[3u + c] + k[i * 3u + 2u] * s[6u + c];
        }
    }
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        for (var j = 0u; j < MEKF_N; j = j + 1u) {
            var khp_ij: real = 0.0;
            var khp_ji: real = 0.0;
            var ksk: real = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) {
                khp_ij = khp_ij + k[i * 3u + c] * pht[j * 3u + c];
                khp_ji = khp_ji + k[j * 3u + c] * pht[i * 3u + c];
                ksk = ksk + ks[i * 3u + c] * k[j * 3u + c];
            }
            (*m).p[i * MEKF_N + j] = (*m).p[i * MEKF_N + j] - khp_ij - khp_ji + ksk;
        }
    }
    for (var i = 0u; i < MEKF_N; i = i + 1u) {
        for (var j = i + 1u; j < MEKF_N; j = j + 1u) {
            let v = 0.5 * ((*m).p[i * MEKF_N + j] + (*m).p[j * MEKF_N + i]);
            (*m).p[i * MEKF_N + j] = v;
            (*m).p[j * MEKF_N + i] = v;
        }
    }
    // Apply the correction and reset it.
    let dth = vec3<real>(dx[0], dx[1], dx[2]);
    (*m).q = a4(quat_normalize(quat_mul(quat_from_rotvec(dth), v4((*m).q))));
    for (var i = 0u; i < 3u; i = i + 1u) {
        (*m).bias[i] = (*m).bias[i] + dx[3u + i];
        (*m).scale[i] = (*m).scale[i] + dx[6u + i];
    }
    for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
        for (var i = 0u; i < 3u; i = i + 1u) {
            (*m).mis[3u * hh + i] = (*m).mis[3u * hh + i] + dx[9u + 3u * hh + i];
            (*m).lf_a[3u * hh + i] = (*m).lf_a[3u * hh + i] + dx[MEKF_LF0 + 6u * hh + i];
            (*m).lf_b[3u * hh + i] = (*m).lf_b[3u * hh + i] + dx[MEKF_LF0 + 6u * hh + 3u + i];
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
        (*m).q = a4(quat_normalize(quat_mul(quat_from_rotvec(w * dt), v4((*m).q))));
        let sc = sincos_real(p.lf_omega * dt);
        for (var i = 0u; i < 6u; i = i + 1u) {
            let a = (*m).lf_a[i];
            let b = (*m).lf_b[i];
            (*m).lf_a[i] = a * sc.y + b * sc.x;
            (*m).lf_b[i] = b * sc.y - a * sc.x;
        }
        // Φ's attitude block: I + F_rows dt + ½ (−[ω×]) F_rows dt², F_rows = [−[ω×], −I, −diag(ω)].
        let sw = array<real, 9>(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0);
        var fr: array<real, 27>;
        for (var r = 0u; r < 3u; r = r + 1u) {
            for (var c = 0u; c < 3u; c = c + 1u) {
                fr[r * 9u + c] = -sw[r * 3u + c];
                fr[r * 9u + 3u + c] = select(real(0.0), real(-1.0), r == c);
                fr[r * 9u + 6u + c] = select(real(0.0), -w[r], r == c);
            }
        }
        var blk: array<real, 27>;
        for (var r = 0u; r < 3u; r = r + 1u) {
            for (var c = 0u; c < 9u; c = c + 1u) {
                var acc: real = 0.0;
                for (var k = 0u; k < 3u; k = k + 1u) {
                    acc = acc + (-sw[r * 3u + k]) * fr[k * 9u + c];
                }
                blk[r * 9u + c] = acc * (0.5 * dt * dt) + fr[r * 9u + c] * dt + select(real(0.0), real(1.0), r == c);
            }
        }
        let w0 = p.lf_omega;
        mekf_propagate_covariance(m, blk, 1.0 - 0.5 * w0 * w0 * dt * dt, w0 * dt);
        let sv2 = p.sigma_v * p.sigma_v;
        let su2 = p.sigma_u * p.sigma_u;
        let qm = e.mekf_q_mis * dt;
        for (var i = 0u; i < 3u; i = i + 1u) {
            (*m).p[i * 28u] = (*m).p[i * 28u] + (sv2 * dt + su2 * dt * dt * dt / 3.0);
            (*m).p[i * MEKF_N + 3u + i] = (*m).p[i * MEKF_N + 3u + i] + (-0.5 * su2 * dt * dt);
            (*m).p[(3u + i) * MEKF_N + i] = (*m).p[(3u + i) * MEKF_N + i] + (-0.5 * su2 * dt * dt);
            (*m).p[(3u + i) * 28u] = (*m).p[(3u + i) * 28u] + su2 * dt;
            for (var hh = 0u; hh < MEKF_CAL_HEADS; hh = hh + 1u) {
                (*m).p[(9u + 3u * hh + i) * 28u] = (*m).p[(9u + 3u * hh + i) * 28u] + qm;
            }
        }
    }
    let rate = norm3(v3((*m).w));
    for (var h = 0u; h < min(u32(p.n_heads), 3u); h = h + 1u) {
        if (inp.has_head[h]) {
            mekf_head_update(m, p, h, inp.heads[h], rate);
        }
    }
}
