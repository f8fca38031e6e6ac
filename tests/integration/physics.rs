//! Physics sanity of the reference truth model and sensors (SPEC §9 tier 5).

use attmc::scenario::Scenario;
use attmc_reference::nalgebra::{Matrix3, Vector3};
use attmc_reference::params::InstanceParams;
use attmc_reference::quaternion::Quat;
use attmc_reference::rng::StreamCtx;
use attmc_reference::truth::{self, RunStreams, TruthState};
use attmc_reference::{gyro, star_tracker};

fn params(preset: &str) -> InstanceParams {
    Scenario::load(preset).unwrap().instance(1, 0).unwrap().0
}

fn no_disturbances(p: &mut InstanceParams) {
    p.torques.gravity_gradient_scale = 0.0;
    p.torques.drag_force_n = 0.0;
    p.torques.srp_force_n = 0.0;
    p.torques.mag_field_t = 0.0;
}

fn set_inertia(p: &mut InstanceParams, d: [f64; 3]) {
    p.body.inertia = Matrix3::from_diagonal(&Vector3::from(d));
    p.body.inertia_inv = p.body.inertia.try_inverse().unwrap();
}

/// Run `steps` steps with no control torque; `f` sees every state.
fn coast(p: &InstanceParams, steps: u32, mut f: impl FnMut(&TruthState)) -> TruthState {
    let mut s = truth::initial_state(p);
    let rng = RunStreams::new(1, 0);
    for _ in 0..steps {
        truth::step(p, &mut s, &Vector3::zeros(), &rng);
        f(&s);
    }
    s
}

/// Largest relative drift of |ECI angular momentum − h(0)| and of the energy over a 1 h tumble.
fn torque_free_drift(dt: f64) -> (f64, f64) {
    let mut p = params("thesis-case2");
    no_disturbances(&mut p);
    p.dt_s = dt;
    let h_eci = |s: &TruthState| s.q_bi.rotate_inv(&(p.body.inertia * s.w_bi));
    let energy = |s: &TruthState| 0.5 * s.w_bi.dot(&(p.body.inertia * s.w_bi));
    let s0 = truth::initial_state(&p);
    let (h0, e0) = (h_eci(&s0), energy(&s0));
    let (mut dh, mut de) = (0.0f64, 0.0f64);
    coast(&p, (3600.0 / dt).round() as u32, |s| {
        dh = dh.max((h_eci(s) - h0).norm() / h0.norm());
        de = de.max((energy(s) - e0).abs() / e0);
    });
    (dh, de)
}

/// RK4's local error is about (|ω| dt)^5 / 120 per step for this flow; over N = 3600/dt steps
/// with |ω| = 0.35 rad/s and dt = 0.1 s that bounds the relative drift by 36000 · 4e-10 ≈ 1.5e-5.
const RK4_DRIFT_BOUND: f64 = 1.5e-5;

#[test]
fn torque_free_motion_conserves_momentum_and_energy() {
    let (dh, de) = torque_free_drift(0.1);
    eprintln!("torque-free 1 h at dt 0.1 s: momentum drift {dh:e}, energy drift {de:e}");
    assert!(dh < RK4_DRIFT_BOUND, "momentum drift {dh:e}");
    assert!(de < RK4_DRIFT_BOUND, "energy drift {de:e}");
    // At least fourth order: halving dt must cut the energy drift by 2^4 or more (measured:
    // 32 = 2^5, the energy error of this flow being one order better than RK4's global bound);
    // a first- or second-order slip (a wrong stage weight) gives 2 to 4.
    let (_, de2) = torque_free_drift(0.05);
    let ratio = de / de2;
    eprintln!("energy drift ratio dt 0.1 / 0.05: {ratio:.1}");
    assert!((12.0..40.0).contains(&ratio), "convergence ratio {ratio}");
}

/// The 1 % on the linearised pitch frequency and growth rate (θ0 ≤ 1e-3 makes the
/// nonlinearity ~1e-7; measured agreement 2e-7).
const LINEARISED_REL: f64 = 0.01;
/// Noise-free mean-rate samples integrate back to the truth to rounding over 600 samples
/// (measured 3e-15 rad).
const MEAN_RATE_NOISE_FREE_RAD: f64 = 1e-10;
/// Sample σ of 4e4 draws has 0.35 % standard error; 2 % is over 5σ.
const STR_SIGMA_REL: f64 = 0.02;

/// Pitch angle of q_BL about the LVLH Y axis (the motion stays in pure pitch).
fn pitch(p: &InstanceParams, s: &TruthState) -> f64 {
    truth::relative_to_lvlh(p, s).0.to_rotvec().y
}

fn pitch_setup(inertia: [f64; 3], theta0: f64) -> InstanceParams {
    let mut p = params("thesis-case1");
    no_disturbances(&mut p);
    p.torques.gravity_gradient_scale = 1.0;
    set_inertia(&mut p, inertia);
    p.initial.q_bl = Quat::from_rotvec(&Vector3::new(0.0, theta0, 0.0));
    p.initial.rate_bl_rad_s = Vector3::zeros();
    p
}

#[test]
fn lvlh_aligned_attitude_is_a_gravity_gradient_equilibrium() {
    let p = pitch_setup([3000.0, 21000.0, 20000.0], 0.0);
    let mut worst = 0.0f64;
    coast(&p, 36_000, |s| worst = worst.max(truth::relative_to_lvlh(&p, s).0.angle_to(&Quat::IDENTITY)));
    eprintln!("gravity-gradient equilibrium: largest attitude departure in 1 h {worst:e} rad");
    // Only rounding seeds the (unstable) pitch mode: 1e-16 grown by e^(1.76e-3·3600) ≈ 560.
    assert!(worst < 1e-10, "{worst}");
}

#[test]
fn small_pitch_librates_at_the_linearised_frequency() {
    // Jx > Jz: stable pitch libration at ω0 √(3 (Jx − Jz)/Jy).
    let j = [20000.0, 21000.0, 3000.0];
    let p = pitch_setup(j, 1e-3);
    let w0 = p.orbit.omega0_rad_s;
    let want = w0 * (3.0 * (j[0] - j[2]) / j[1]).sqrt();
    let mut crossings = Vec::new();
    let mut prev = pitch(&p, &truth::initial_state(&p));
    coast(&p, 110_000, |s| {
        let th = pitch(&p, s);
        if prev > 0.0 && th <= 0.0 || prev < 0.0 && th >= 0.0 {
            // Linear interpolation of the zero crossing.
            let t = truth::time_of(&p, s.step) - p.dt_s * th / (th - prev);
            crossings.push(t);
        }
        prev = th;
    });
    assert!(crossings.len() >= 5, "{} crossings", crossings.len());
    let half_periods = (crossings.len() - 1) as f64;
    let got = std::f64::consts::PI * half_periods / (crossings[crossings.len() - 1] - crossings[0]);
    eprintln!("libration: {got:e} rad/s vs linearised {want:e}");
    assert!((got / want - 1.0).abs() < LINEARISED_REL);
}

#[test]
fn thesis_inertia_pitch_grows_at_the_linearised_rate() {
    // Eq 4.1: Jx < Jz, the minimum axis along the velocity: θ = θ0 cosh(λ t),
    // λ = ω0 √(3 (Jz − Jx)/Jy).
    let j = [3000.0, 21000.0, 20000.0];
    let theta0 = 1e-7;
    let p = pitch_setup(j, theta0);
    let lambda = p.orbit.omega0_rad_s * (3.0 * (j[2] - j[0]) / j[1]).sqrt();
    let s = coast(&p, 30_000, |_| {});
    let t = truth::time_of(&p, s.step);
    let got = (pitch(&p, &s) / theta0).acosh() / t;
    eprintln!("pitch divergence: λ {got:e} vs linearised {lambda:e} (θ grew to {:e})", pitch(&p, &s));
    assert!((got / lambda - 1.0).abs() < LINEARISED_REL);
}

#[test]
fn closed_loop_converges_to_lvlh_in_cases_1_and_2() {
    for preset in ["thesis-case1", "thesis-case2"] {
        let p = params(preset);
        let mut s = truth::initial_state(&p);
        let rng = RunStreams::new(1, 0);
        let (mut worst_att, mut worst_rate) = (0.0f64, 0.0f64);
        let steps = 36_000;
        for k in 0..steps {
            let u = truth::control_torque(&p, &s, None);
            truth::step(&p, &mut s, &u, &rng);
            if k >= steps * 4 / 5 {
                let (q_bl, w_bl) = truth::relative_to_lvlh(&p, &s);
                worst_att = worst_att.max(q_bl.angle_to(&Quat::IDENTITY));
                worst_rate = worst_rate.max(w_bl.norm());
            }
        }
        eprintln!(
            "{preset}: last 20 %: attitude error ≤ {:.3e} deg, |ω_BL| ≤ {worst_rate:.3e} rad/s",
            worst_att.to_degrees()
        );
        // The disturbances leave a small steady offset; 0.01° is the SPEC §5 convergence threshold.
        assert!(worst_att.to_degrees() < 0.01, "{preset}");
        assert!(worst_rate < 1e-5, "{preset}");
    }
}

/// Integrate gyro samples over the first 60 s of the case-2 acquisition slew (≈ 20 deg/s) and
/// compare with the truth attitude change; returns (error with mean-rate samples, error with
/// the truth rate at each sample's end), rad.
fn slew_integration_errors(noise: bool) -> (f64, f64) {
    let mut p = params("thesis-case2");
    p.gyro.bias0_rad_s = Vector3::zeros();
    p.gyro.scale_factor = Vector3::zeros();
    if !noise {
        p.gyro.sigma_v = 0.0;
        p.gyro.sigma_u = 0.0;
    }
    let rng = RunStreams::new(1, 0);
    let mut s = truth::initial_state(&p);
    let q0 = s.q_bi;
    let (mut q_mean, mut q_end) = (q0, q0);
    let dt = p.dt_s * f64::from(p.gyro.period_steps);
    for _ in 0..600 {
        let u = truth::control_torque(&p, &s, None);
        let m = truth::step(&p, &mut s, &u, &rng);
        if let Some(w) = m.gyro {
            q_mean = Quat::from_rotvec(&(w * dt)).mul(&q_mean).normalized();
            q_end = Quat::from_rotvec(&(s.w_bi * dt)).mul(&q_end).normalized();
        }
    }
    (q_mean.angle_to(&s.q_bi), q_end.angle_to(&s.q_bi))
}

#[test]
fn gyro_samples_are_mean_rates_that_integrate_to_the_truth() {
    let (mean_err, end_err) = slew_integration_errors(false);
    eprintln!(
        "noise-free slew, 60 s: mean-rate samples {mean_err:e} rad, end-of-interval rates {end_err:e} rad"
    );
    assert!(mean_err < MEAN_RATE_NOISE_FREE_RAD, "{mean_err}");
    // With noise: the angle random walk over 60 s is σv √60 ≈ 2.4e-6 rad per axis.
    let (mean_err, end_err) = slew_integration_errors(true);
    let arw = 3.1622776601683795e-7 * 60f64.sqrt() * 3f64.sqrt();
    eprintln!("noisy slew, 60 s: mean-rate {mean_err:e}, end-of-interval {end_err:e}, ARW 1σ {arw:e}");
    assert!(mean_err < 4.0 * arw, "mean-rate error {mean_err} vs ARW {arw}");
    assert!(end_err > 10.0 * arw, "end-of-interval rates should be off by far more than the noise");
}

/// Overlapping Allan variance of a rate series sampled every `tau0`, at cluster size m.
fn allan_variance(rate: &[f64], tau0: f64, m: usize) -> f64 {
    let mut theta = Vec::with_capacity(rate.len() + 1);
    theta.push(0.0);
    for r in rate {
        theta.push(theta.last().unwrap() + r * tau0);
    }
    let n = theta.len();
    let tau = m as f64 * tau0;
    let mut sum = 0.0;
    for k in 0..n - 2 * m {
        let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
        sum += d * d;
    }
    sum / (2.0 * tau * tau * (n - 2 * m) as f64)
}

#[test]
fn gyro_allan_deviation_matches_sigma_v_and_sigma_u() {
    let p = params("thesis-case1").gyro;
    let tau0 = 0.1;
    let n = 2_000_000u32; // 2e5 s: ≥ 200 clusters at τ = 1000 s
    let rng = StreamCtx::new(2024, 3, attmc_reference::constants::STREAM_GYRO);
    let w_true = Vector3::new(0.01, -0.02, 0.03);
    let mut bias = p.bias0_rad_s;
    let mut err: [Vec<f64>; 3] = Default::default();
    for k in 1..=n {
        let (w_m, b) = gyro::sample(&p, tau0, &(w_true, Vector3::zeros()), &bias, &rng, k);
        bias = b;
        let e = w_m - (w_true + p.scale_factor.component_mul(&w_true));
        for a in 0..3 {
            err[a].push(e[a]);
        }
    }
    for (tau, tol) in [(1.0, 0.10), (10.0, 0.10), (100.0, 0.10), (1000.0, 0.20)] {
        let m = (tau / tau0) as usize;
        let avar = (0..3).map(|a| allan_variance(&err[a], tau0, m)).sum::<f64>() / 3.0;
        let want = (p.sigma_v * p.sigma_v / tau + p.sigma_u * p.sigma_u * tau / 3.0).sqrt();
        let got = avar.sqrt();
        eprintln!(
            "Allan deviation at τ = {tau} s: {got:e} vs {want:e} ({:+.1} %)",
            100.0 * (got / want - 1.0)
        );
        assert!((got / want - 1.0).abs() < tol, "τ = {tau}");
    }
}

#[test]
fn star_tracker_noise_matches_table_3_2() {
    let p = params("thesis-case1");
    let st = p.star_tracker;
    let mut head = st.heads[0];
    head.q_mis = Quat::IDENTITY;
    head.q_bias = Quat::IDENTITY;
    head.lf_amplitude_rad = Vector3::zeros();
    let q_bi = Quat([0.5, 0.5, 0.5, 0.5]);
    let truth_s = head.q_s0b.mul(&q_bi);
    let arcsec = attmc_reference::constants::ARCSEC_PER_RAD;
    // (rate deg/s, expected 3σ X, Y, Z): a table row and a point interpolated between rows.
    let cases = [(0.1, [7.5, 8.4, 7.2]), (2.5, [31.15, 31.8, 30.45])];
    let rng = StreamCtx::new(5, 0, attmc_reference::constants::STREAM_STR_HEAD0);
    let n = 40_000u32;
    for (rate_deg, want3) in cases {
        let mut s2 = Vector3::zeros();
        for k in 0..n {
            let q = star_tracker::measure(
                &st,
                &head,
                (&q_bi, &attmc_reference::quaternion::ZERO),
                f64::to_radians(rate_deg),
                0.0,
                &rng,
                k,
            );
            let d = q.mul(&truth_s.conj()).to_rotvec() * arcsec;
            s2 += d.component_mul(&d);
        }
        for a in 0..3 {
            let got = (s2[a] / f64::from(n)).sqrt();
            let want = want3[a] / 3.0;
            eprintln!("star tracker at {rate_deg} deg/s, axis {a}: σ {got:.3}\" vs {want:.3}\"");
            assert!((got / want - 1.0).abs() < STR_SIGMA_REL);
        }
    }
}

#[test]
fn head_1_boresight_in_body() {
    let p = params("thesis-case1");
    let b = p.star_tracker.heads[0].q_s0b.rotate_inv(&Vector3::x());
    let want = Vector3::new(-0.75, 0.433, -0.5);
    assert!((b - want).norm() < 1e-3, "{b}");
}

#[test]
fn star_tracker_gate_and_sample_rates() {
    let mut p = params("thesis-case2");
    p.star_tracker.max_rate_rad_s = Some(1.5f64.to_radians());
    p.gyro.period_steps = 2;
    let rng = RunStreams::new(1, 0);
    let mut s = truth::initial_state(&p);
    let (mut gyro, mut gated, mut seen) = (0, 0, 0);
    for _ in 0..100 {
        let m = truth::step(&p, &mut s, &Vector3::zeros(), &rng);
        gyro += usize::from(m.gyro.is_some());
        if s.w_bi.norm() > 1.5f64.to_radians() {
            gated += usize::from(m.heads[0].is_none());
        }
        seen += usize::from(m.heads[0].is_some());
    }
    assert_eq!(gyro, 50, "a 5 Hz gyro at 10 Hz steps samples every other step");
    assert_eq!(gated, 100, "case 2 tumbles at 20 deg/s: every sample gated");
    assert_eq!(seen, 0);
}
