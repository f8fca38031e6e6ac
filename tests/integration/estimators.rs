//! The reference estimators: convergence, consistency, failure flagging, invariance (SPEC §4–§5).

use attmc::campaign::{self, EnsembleStats};
use attmc::scenario::{Scenario, preset};
use attmc_reference::bank::{EKF, KF, MEKF, NAMES, SMO};
use attmc_reference::ekf;
use attmc_reference::mekf::{self, Mekf};
use attmc_reference::nalgebra::{SVector, Vector3};
use attmc_reference::params::InstanceParams;
use attmc_reference::quaternion::Quat;
use attmc_reference::run::{self, metric_index};

fn scenario(preset_name: &str, duration: f64, edits: &[(&str, &str)]) -> Scenario {
    let mut text = preset(preset_name).unwrap().toml.to_string();
    for (a, b) in edits {
        assert!(text.contains(a), "test bug: {a}");
        text = text.replace(a, b);
    }
    let mut s = Scenario::from_toml_str(&text, "test").unwrap();
    s.duration_s = duration;
    s
}

/// Sensor errors set to (near) zero: the noise tables to 0.01" (R must stay invertible), no
/// bias, no misalignment, no low-frequency error, no gyro noise, bias or scale factor.
fn noise_free(preset_name: &str, duration: f64) -> Scenario {
    noise_free_edited(preset_name, duration, &[])
}

/// [`noise_free`] after the text edits of [`scenario`].
fn noise_free_edited(preset_name: &str, duration: f64, edits: &[(&str, &str)]) -> Scenario {
    let mut s = scenario(preset_name, duration, edits);
    s.gyro.arw_rad_per_sqrt_s = 0.0;
    s.gyro.rrw_rad_per_s_3_2 = 0.0;
    s.gyro.initial_bias_deg_h = [0.0.into(); 3];
    s.gyro.scale_factor_ppm = [0.0.into(); 3];
    for t in [
        &mut s.star_tracker.noise_x_arcsec_3sigma,
        &mut s.star_tracker.noise_y_arcsec_3sigma,
        &mut s.star_tracker.noise_z_arcsec_3sigma,
    ] {
        *t = [0.03; 4];
    }
    for h in &mut s.star_tracker.heads {
        h.bias_arcsec = [0.0.into(); 3];
        h.misalignment_arcsec = [0.0.into(); 3];
        h.low_frequency_arcsec_3sigma = [0.0.into(); 3];
    }
    s.validate("noise-free").unwrap();
    s
}

/// A noise-free run's steady-state error is set by the filters' own residual noise (0.01" 1σ
/// heads) and numerics: 1" is two orders above it and far below the 24" a misalignment makes.
const NOISE_FREE_ARCSEC: f64 = 1.0;

#[test]
fn each_estimator_converges_on_a_noise_free_run() {
    for name in ["thesis-case1", "thesis-case2"] {
        let s = noise_free(name, 1200.0);
        let p = s.instance(1, 0).unwrap().0;
        let out = run::simulate(&p, 1, 0, &campaign::settings(&s));
        for e in [KF, EKF, MEKF, SMO] {
            let sm = &out.summary[e];
            eprintln!(
                "{name} noise-free {}: rms {:.4}\" conv {} s",
                NAMES[e], sm.att_rms_arcsec, sm.convergence_s
            );
            assert!(!sm.diverged && sm.att_rms_arcsec < NOISE_FREE_ARCSEC, "{name} {}", NAMES[e]);
            assert!(sm.convergence_s.is_finite());
        }
    }
}

/// The SMO propagates q_BL with the rate relative to LVLH (SPEC §4). With small gains the
/// injection hides no model error: propagated with the inertial rate, the estimate of a
/// nadir hold lags the orbital rotation by e with ω0/2 = (H + K/φ) e, 680″ at K = 1e-3,
/// H = 1e-2, φ = 0.003; with the relative rate a noise-free, torque-free run converges to the
/// truth.
#[test]
fn smo_with_small_gains_converges_on_a_nadir_hold() {
    let s = noise_free_edited(
        "thesis-case1",
        600.0,
        &[
            ("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = [1.0, 0.0, 0.0, 0.0]"),
            ("rate_body_lvlh_rad_s = [0.02, 0.02, 0.02]", "rate_body_lvlh_rad_s = [0.0, 0.0, 0.0]"),
            ("enabled = true", "enabled = false"),
            (
                "luenberger_gain = [0.005, 0.005, 0.005, 0.001, 0.001, 0.001, 0.001]",
                "luenberger_gain = [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01]",
            ),
            (
                "switching_gain = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]",
                "switching_gain = [0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001]",
            ),
        ],
    );
    let p = s.instance(1, 0).unwrap().0;
    let sm = &run::simulate(&p, 1, 0, &campaign::settings(&s)).summary[SMO];
    eprintln!("SMO, K = 1e-3, H = 1e-2, nadir hold: rms {:.4}\" over the last 20 %", sm.att_rms_arcsec);
    assert!(!sm.diverged && sm.att_rms_arcsec < NOISE_FREE_ARCSEC, "{}", sm.att_rms_arcsec);
}

/// Central differences (h = 1e-6) of a quadratic model: truncation O(h²) ≈ 1e-12, rounding
/// ~1e-16/h = 1e-10; 1e-8 leaves a factor 100.
const JACOBIAN_FD: f64 = 1e-8;
/// Forward perturbation of 1e-7 rad on states of magnitude ≤ 3e-4: linearisation error
/// O(|state|) = 1e-3 relative to a unit column.
const MEKF_H_FD: f64 = 2e-3;

#[test]
fn ekf_jacobian_matches_finite_differences() {
    let p = scenario("thesis-case2", 10.0, &[]).instance(1, 0).unwrap().0;
    let q = Quat([0.3, -0.5, 0.7, 0.2]).normalized();
    let x = ekf::V7::from_column_slice(&[q.0[0], q.0[1], q.0[2], q.0[3], 0.1, -0.2, 0.05]);
    let f = ekf::jacobian(&p, &x);
    let u = Vector3::zeros();
    let h = 1e-6;
    for j in 0..7 {
        let mut xp = x;
        let mut xm = x;
        xp[j] += h;
        xm[j] -= h;
        let col = (ekf::model(&p, &xp, &u) - ekf::model(&p, &xm, &u)) / (2.0 * h);
        assert!((col - f.column(j)).norm() < JACOBIAN_FD, "column {j}");
    }
}

#[test]
fn mekf_measurement_matrix_matches_finite_differences() {
    let p = scenario("thesis-case3", 10.0, &[]).instance(4, 2).unwrap().0;
    let mut m = Mekf { initialised: true, q: Quat([0.1, 0.7, -0.3, 0.6]).normalized(), ..Default::default() };
    m.mis = [Vector3::new(1e-4, -2e-4, 5e-5), Vector3::new(-3e-4, 1e-4, 2e-4)];
    m.lf = [
        (Vector3::new(5e-6, -3e-6, 1e-6), Vector3::zeros()),
        (Vector3::new(-2e-6, 4e-6, 1e-6), Vector3::zeros()),
    ];
    for h in 0..2 {
        let q_si = mekf::predicted_head(&p, &m, h);
        let (_, hm, _) = mekf::head_update_terms(&p, &m, h, &q_si, 0.001);
        // Perturb each error state and compare the residual's change with H's column.
        for j in (0..3).chain(9 + 3 * h..12 + 3 * h).chain(mekf::LF0 + 6 * h..mekf::LF0 + 6 * h + 3) {
            let eps = 1e-7;
            let mut dx = SVector::<f64, { mekf::N }>::zeros();
            dx[j] = eps;
            let mut mp = m;
            let dth = Vector3::new(dx[0], dx[1], dx[2]);
            mp.q = Quat::from_rotvec(&dth).mul(&m.q);
            mp.mis[h] += Vector3::new(dx[9 + 3 * h], dx[10 + 3 * h], dx[11 + 3 * h]);
            let a = mekf::LF0 + 6 * h;
            mp.lf[h].0 += Vector3::new(dx[a], dx[a + 1], dx[a + 2]);
            // The measurement the perturbed truth would give, seen from the unperturbed estimate.
            let truth_meas = mekf::predicted_head(&p, &mp, h);
            let (z, _, _) = mekf::head_update_terms(&p, &m, h, &truth_meas, 0.001);
            let col = z / eps;
            assert!((col - hm.column(j)).norm() < MEKF_H_FD, "head {h} state {j}: {col} vs {}", hm.column(j));
        }
        let _ = q_si;
    }
}

/// 95 % two-sided χ² band of the mean of `runs` NEES values of `dof` degrees of freedom,
/// by the Wilson–Hilferty approximation (accurate to < 1 % here).
fn chi2_band(dof: f64, runs: f64) -> (f64, f64) {
    let k = dof * runs;
    let q = |z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3) / runs;
    (q(-1.959964), q(1.959964))
}

#[test]
fn mekf_is_consistent_with_a_fixed_seed() {
    let s = scenario("thesis-case2", 900.0, &[]);
    let runs = 24u32;
    let (stats, _) = attmc_tests::run_cpu(&s, 2024, 0..runs, |_| {}).unwrap();
    let col = metric_index(MEKF, 2);
    let (lo, hi) = chi2_band(mekf::N as f64, f64::from(runs));
    let mut inside = 0;
    let mut total = 0;
    for (t, row) in stats.times_s.iter().zip(&stats.stats) {
        if *t < 60.0 {
            continue;
        }
        let m = row[col].moments.mean;
        total += 1;
        if (lo..=hi).contains(&m) {
            inside += 1;
        }
    }
    let frac = f64::from(inside) / f64::from(total);
    eprintln!(
        "MEKF ensemble NEES ({runs} runs): {:.0} % of logged times in [{lo:.1}, {hi:.1}]",
        100.0 * frac
    );
    // 95 % bands, serially correlated in time: 80 % inside is the consistency criterion.
    assert!(frac > 0.8, "{frac}");
}

#[test]
fn a_diverged_estimator_is_flagged_and_excluded() {
    let s = scenario("thesis-case1", 300.0, &[]);
    let set = campaign::settings(&s);
    let good = run::simulate(&s.instance(1, 0).unwrap().0, 1, 0, &set);
    let mut p: InstanceParams = s.instance(1, 1).unwrap().0;
    p.estimators.kf.p0 = f64::NAN; // a poisoned KF
    let bad = run::simulate(&p, 1, 1, &set);
    assert!(bad.summary[KF].diverged, "non-finite KF must be flagged");
    assert!(!bad.summary[EKF].diverged && !bad.summary[MEKF].diverged && !bad.summary[SMO].diverged);
    let mut st = EnsembleStats { times_s: vec![], stats: vec![], excluded: [0; 5], runs: 0 };
    st.times_s = (1..=300).map(f64::from).collect();
    st.stats = vec![vec![Default::default(); run::N_METRICS]; 300];
    st.add(&good);
    st.add(&bad);
    assert_eq!(st.excluded, [1, 0, 0, 0, 0]);
    let last = st.stats.last().unwrap();
    assert_eq!(last[metric_index(KF, 0)].moments.count, 1, "the diverged KF is not averaged in");
    assert_eq!(last[metric_index(EKF, 0)].moments.count, 2);
    // Divergence by size: an attitude error above 10° in the window is flagged too.
    let mut p2 = s.instance(1, 2).unwrap().0;
    p2.estimators.ekf.r_quat = 1e6; // an EKF that ignores its star trackers cannot find the attitude
    let lost = run::simulate(&p2, 1, 2, &set);
    assert!(lost.summary[EKF].diverged, "EKF error {}\"", lost.summary[EKF].att_max_arcsec);
}

#[test]
fn smo_stays_finite_and_converges_from_a_tenth_to_ten_times_the_gains() {
    for factor in ["0.1", "1.0", "10.0"] {
        let f: f64 = factor.parse().unwrap();
        let mut s = scenario("thesis-case1", 600.0, &[]);
        s.estimators.smo.luenberger_gain = s.estimators.smo.luenberger_gain.map(|g| g * f);
        s.estimators.smo.switching_gain = s.estimators.smo.switching_gain.map(|g| g * f);
        let out = run::simulate(&s.instance(1, 0).unwrap().0, 1, 0, &campaign::settings(&s));
        let sm = &out.summary[SMO];
        eprintln!("SMO ×{factor}: rms {:.2}\", converged at {} s", sm.att_rms_arcsec, sm.convergence_s);
        assert!(!sm.diverged && sm.att_max_arcsec.is_finite());
        assert!(sm.convergence_s.is_finite(), "×{factor} did not converge");
    }
}

#[test]
fn a_run_alone_equals_the_same_run_inside_a_campaign() {
    let s = scenario("thesis-case1", 120.0, &[]);
    let (_, all) = attmc_tests::run_cpu(&s, 77, 0..6, |_| {}).unwrap();
    let (_, one) = attmc_tests::run_cpu(&s, 77, 3..4, |_| {}).unwrap();
    // Bit-for-bit (Debug prints every f64 exactly; NaN ≠ NaN defeats PartialEq).
    assert_eq!(format!("{:?}", one[0]), format!("{:?}", all[3]));
}

/// Chan's merge and sequential accumulation differ only by rounding.
const MERGE_REL: f64 = 1e-12;

#[test]
fn merged_statistics_of_two_halves_equal_the_whole() {
    let s = scenario("thesis-case2", 60.0, &[]);
    let (whole, _) = attmc_tests::run_cpu(&s, 5, 0..8, |_| {}).unwrap();
    let (mut a, _) = attmc_tests::run_cpu(&s, 5, 0..3, |_| {}).unwrap();
    let (b, _) = attmc_tests::run_cpu(&s, 5, 3..8, |_| {}).unwrap();
    a.merge(&b);
    assert_eq!(a.runs, whole.runs);
    assert_eq!(a.excluded, whole.excluded);
    for (ra, rw) in a.stats.iter().zip(&whole.stats) {
        for (x, y) in ra.iter().zip(rw) {
            assert_eq!(x.moments.count, y.moments.count);
            assert_eq!(x.hist, y.hist);
            assert_eq!((x.moments.min, x.moments.max), (y.moments.min, y.moments.max));
            let rel = |u: f64, v: f64| if u == v { 0.0 } else { ((u - v) / v.abs().max(1e-300)).abs() };
            assert!(rel(x.moments.mean, y.moments.mean) < MERGE_REL);
            // M2 on the scale of Σx²: M2 of a value nearly the same in every run (a filter's σ)
            // is a difference of nearly equal numbers.
            let scale = x.moments.sum_sq.max(y.moments.sum_sq).max(1e-300);
            assert!((x.moments.m2 - y.moments.m2).abs() / scale < MERGE_REL * 10.0);
        }
    }
}

/// The MEKF's signed attitude error per body axis lies inside its own ±3σ at ≥ 99 % of the
/// logged times after convergence over a 100-run thesis case 2 campaign (a consistent filter:
/// 99.73 % for a Gaussian error), and so do the misalignment errors per head and sensor axis;
/// the attitude figure must also not be met trivially (σ is not orders above the error).
#[test]
fn mekf_per_axis_errors_lie_inside_their_own_three_sigma() {
    let mut s = scenario("thesis-case2", 300.0, &[]);
    s.estimators.run = vec![attmc::scenario::EstimatorName::Mekf];
    let set = campaign::settings(&s);
    let (mut inside, mut total, mut ratio_sum) = (0u64, 0u64, 0.0f64);
    let (mut mis_inside, mut mis_total) = (0u64, 0u64);
    for r in 0..100 {
        let (p, _) = s.instance(7, r).unwrap();
        let out = run::simulate(&p, 7, r, &set);
        let converged = out.summary[MEKF].convergence_s;
        assert!(converged.is_finite(), "run {r} never converged");
        for (t, m) in out.times_s.iter().zip(&out.metrics) {
            if *t <= converged {
                continue;
            }
            for a in 0..3 {
                let (e, sg) = (m[run::axis_column(MEKF, false, a)], m[run::axis_column(MEKF, true, a)]);
                assert!(e.is_finite() && sg > 0.0, "run {r} t {t}: error {e}, σ {sg}");
                inside += u64::from(e.abs() <= 3.0 * sg);
                total += 1;
                ratio_sum += (e / sg).powi(2);
                for h in 0..2 {
                    let g = run::CAL_MIS0 + h;
                    let (e, sg) = (m[run::cal_column(g, false, a)], m[run::cal_column(g, true, a)]);
                    mis_inside += u64::from(e.abs() <= 3.0 * sg);
                    mis_total += 1;
                }
            }
        }
    }
    let frac = inside as f64 / total as f64;
    let mis_frac = mis_inside as f64 / mis_total as f64;
    let mean_sq = ratio_sum / total as f64;
    eprintln!(
        "MEKF per axis inside ±3σ: attitude {:.4} of {total}, misalignment {:.4} of {mis_total}; mean (e/σ)² {mean_sq:.3}",
        frac, mis_frac
    );
    assert!(frac >= 0.99, "attitude inside ±3σ at {frac:.4} of {total} logged axis-times");
    assert!(mis_frac >= 0.99, "misalignment inside ±3σ at {mis_frac:.4} of {mis_total}");
    // Not trivially: a σ ten times the error would also pass the count.
    assert!(mean_sq > 0.1, "mean (e/σ)² = {mean_sq}: σ far above the error");
}
