// Sliding-mode observer (thesis §3.4.2; SPEC §4), exact flow of the boundary-layer injection.
// Twin of cpu-reference/src/smo.rs.
#import estimator

/// Host twin: attmc::gpu::SmoGpu.
struct SmoGpu {
    w: array<real, 3>,
    q: array<real, 4>,
}

/// e(t) of ė = −h e − k sat(e/φ), e(0) = e0.
fn smo_relax(e0: real, h: real, k: real, phi: real, t: real) -> real {
    var s: real = 1.0;
    if (e0 < 0.0) {
        s = -1.0;
    }
    var a = abs(e0);
    var t_left = t;
    if (a > phi) {
        if (h > 0.0) {
            let c = k / h;
            let t_hit = ln_real((a + c) / (phi + c)) / h;
            if (t_hit >= t_left) {
                return s * ((a + c) * exp_neg(h * t_left) - c);
            }
            t_left = t_left - t_hit;
        } else if (k > 0.0) {
            let t_hit = (a - phi) / k;
            if (t_hit >= t_left) {
                return s * (a - k * t_left);
            }
            t_left = t_left - t_hit;
        } else {
            return e0;
        }
        a = phi;
    }
    return s * a * exp_neg((h + k / phi) * t_left);
}

/// Eq 3.54 plus B u: the EKF's model (estimator.wgsl lvlh_model).
fn smo_model(p: TruthParamsGpu, w: vec3<real>, q: vec4<real>, u: vec3<real>) -> LvlhDeriv {
    return lvlh_model(p, q, w, u);
}

/// One SMO step k → k+1.
fn smo_step(o: ptr<function, SmoGpu>, p: TruthParamsGpu, e: EstimatorParamsGpu, inp: StepInputs) {
    let n = max(u32(e.smo_substeps), 1u);
    let h = p.dt / real(n);
    let u = inp.control;
    var w = v3((*o).w);
    var q = v4((*o).q);
    for (var i = 0u; i < n; i = i + 1u) {
        let d1 = smo_model(p, w, q, u);
        let d2 = smo_model(p, w + d1.w * (0.5 * h), q + d1.q * (0.5 * h), u);
        let d3 = smo_model(p, w + d2.w * (0.5 * h), q + d2.q * (0.5 * h), u);
        let d4 = smo_model(p, w + d3.w * h, q + d3.q * h, u);
        w = w + (d1.w + 2.0 * d2.w + 2.0 * d3.w + d4.w) * (h / 6.0);
        let qs = d1.q + 2.0 * d2.q + 2.0 * d3.q + d4.q;
        q = quat_normalize(q + qs * (h / 6.0));
    }
    let dt = p.dt;
    let phi = e.smo_boundary_layer;
    if (inp.has_gyro) {
        for (var i = 0u; i < 3u; i = i + 1u) {
            let er = smo_relax(inp.gyro[i] - w[i], e.smo_luenberger[i], e.smo_switching[i], phi, dt);
            w[i] = inp.gyro[i] - er;
        }
    }
    let q_m = mean_body_lvlh(p, inp, q);
    if (dot(q_m, q_m) > 0.0) {
        let qt = quat_relative(q_m, QUAT_ZERO, q, QUAT_ZERO);
        var z = qt.yzw;
        for (var i = 0u; i < 3u; i = i + 1u) {
            z[i] = smo_relax(z[i], e.smo_luenberger[4u + i], e.smo_switching[4u + i], phi, dt);
        }
        let n2 = min(dot(z, z), 1.0);
        let qt_new = vec4<real>(sqrt(1.0 - n2), z);
        q = quat_normalize(quat_mul(quat_conj(qt_new), q_m));
    }
    (*o).w = a3(w);
    (*o).q = a4(q);
}
