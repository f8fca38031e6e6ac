//! The studies engineers run: a chosen set of estimators (only those computed and written, the
//! others untouched), the controller fed an estimator (on the reference and the GPU), and the
//! command line that asks for them.

use crate::cli::{attmc, files_in};
use attmc::campaign::{EnsembleStats, RunRecord};
use attmc::scenario::Scenario;
use attmc::validate::compare;
use attmc_reference::bank::{CONTROL, EKF, KF, MEKF, NAMES, SMO};
use attmc_reference::run;
use attmc_shaders::Precision;
use attmc_tests::{gpu_or_skip, run_cpu, run_gpu};

const SEED: u64 = 77;

fn scenario(preset: &str, duration_s: f64, estimators: &str, feedback: &str) -> Scenario {
    let mut s = Scenario::load(preset).unwrap();
    s.duration_s = duration_s;
    s.with_setting(&format!("control.feedback={feedback}")).unwrap().with_estimators(estimators).unwrap()
}

/// The bits of every statistic of metric column k.
fn column_bits(st: &EnsembleStats, k: usize) -> Vec<[u64; 5]> {
    st.stats
        .iter()
        .map(|row| {
            let m = &row[k].moments;
            [m.count, m.mean.to_bits(), m.std().to_bits(), m.min.to_bits(), m.max.to_bits()]
        })
        .collect()
}

fn summary_bits(r: &RunRecord, e: usize) -> Vec<u64> {
    let s = &r.summary[e];
    let mut v = vec![
        s.att_rms_arcsec.to_bits(),
        s.att_max_arcsec.to_bits(),
        s.convergence_s.to_bits(),
        u64::from(s.diverged),
        s.chatter_arcsec.to_bits(),
    ];
    v.extend(s.thesis_mis_err_arcsec.iter().flatten().map(|x| x.to_bits()));
    v
}

/// With the truth fed to the controller the estimators never touch each other's streams: a
/// campaign of one estimator gives that estimator's records and statistics bit for bit as the
/// all-four campaign does (and the controller's), and leaves the others out entirely.
#[test]
fn one_estimator_alone_equals_its_part_of_the_full_campaign() {
    let full = scenario("thesis-case1", 60.0, "kf,ekf,mekf,smo", "truth");
    let (fs, fr) = run_cpu(&full, SEED, 0..6, |_| {}).unwrap();
    for e in [KF, EKF, MEKF, SMO] {
        let one = scenario("thesis-case1", 60.0, NAMES[e], "truth");
        let (os, or) = run_cpu(&one, SEED, 0..6, |_| {}).unwrap();
        for (a, b) in fr.iter().zip(&or) {
            assert_eq!(summary_bits(a, e), summary_bits(b, e), "{} run {}", NAMES[e], a.run);
            assert_eq!(summary_bits(a, CONTROL), summary_bits(b, CONTROL), "control beside {}", NAMES[e]);
            if e == MEKF {
                assert_eq!(format!("{:?}", a.mekf_mis_err_arcsec), format!("{:?}", b.mekf_mis_err_arcsec));
            } else {
                assert!(b.mekf_mis_err_arcsec.iter().flatten().all(|x| x.is_nan()));
            }
        }
        for k in 0..run::N_METRICS {
            let slot = run::metric_estimator(k);
            if slot == e || slot == CONTROL {
                assert_eq!(column_bits(&fs, k), column_bits(&os, k), "{} column {k}", NAMES[e]);
            } else {
                assert!(os.stats.iter().all(|r| r[k].moments.count == 0), "{} ran column {k}", NAMES[e]);
            }
        }
        assert_eq!(os.excluded[e], fs.excluded[e]);
    }
}

/// The files hold only the chosen estimators (and the controller's pointing error).
#[test]
fn the_outputs_hold_only_the_chosen_estimators() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    let args = [
        "run",
        "--backend",
        "cpu",
        "--runs",
        "2",
        "--duration",
        "20",
        "--estimators",
        "smo,ekf",
        "--trace-runs",
        "0",
    ];
    assert_eq!(attmc(&[&args[..], &["--out", o]].concat()), 0);
    let stats = std::fs::read_to_string(out.join("stats.csv")).unwrap();
    let mut est: Vec<&str> = stats.lines().skip(1).map(|l| l.split(',').nth(1).unwrap()).collect();
    est.sort();
    est.dedup();
    assert_eq!(est, ["control", "ekf", "smo"]);
    assert!(stats.lines().any(|l| l.contains(",control,pointing_err_arcsec,2,")));
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header = runs.lines().next().unwrap();
    assert!(header.contains("ekf_att_rms_arcsec") && header.contains("smo_att_rms_arcsec"));
    assert!(header.contains("control_pointing_rms_arcsec"));
    assert!(!header.contains("kf_att") || header.contains("ekf_att"));
    assert!(!header.split(',').any(|c| c.starts_with("kf_") || c.starts_with("mekf")), "{header}");
    let trace = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let th = trace.lines().next().unwrap();
    assert!(th.contains("smo_att_err_arcsec") && !th.contains("mekf_att_err_arcsec"), "{th}");
    assert!(!files_in(&out.join("plots")).iter().any(|f| f.starts_with("misalignment")));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let names: Vec<&str> =
        m["headline"].as_array().unwrap().iter().map(|h| h["estimator"].as_str().unwrap()).collect();
    assert_eq!(names, ["ekf", "smo", "control"]);
    assert_eq!(m["overrides"][0], "estimators.run=smo,ekf");
    // A run of it replayed on the reference, all its estimators or some; not one it never ran.
    assert_eq!(attmc(&["replay", "--run", "1", o]), 0);
    let one = dir.path().join("r.csv");
    assert_eq!(attmc(&["replay", "--run", "1", "--estimators", "ekf", "--out", one.to_str().unwrap(), o]), 0);
    let rh = std::fs::read_to_string(&one).unwrap();
    assert!(rh.lines().next().unwrap().contains("ekf_att_err_arcsec") && !rh.contains("smo_att"));
    let none = dir.path().join("n.csv");
    assert_eq!(
        attmc(&["replay", "--run", "1", "--estimators", "mekf", "--out", none.to_str().unwrap(), o]),
        2
    );
    assert!(!none.exists());
}

/// A sweep of SMO gains alone runs the SMO alone (and says so in its manifest); `--estimators`
/// overrides that, and a ranking estimator not run is refused.
#[test]
fn a_sweep_of_smo_gains_runs_the_smo_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let o = out.to_str().unwrap();
    let base = [
        "sweep",
        "--backend",
        "cpu",
        "--runs",
        "2",
        "--duration",
        "10",
        "--param",
        "smo.switching_gain=1,10",
    ];
    assert_eq!(attmc(&[&base[..], &["--out", o]].concat()), 0);
    let points = std::fs::read_to_string(out.join("points.csv")).unwrap();
    let header = points.lines().next().unwrap();
    assert!(header.contains("smo_") && !header.contains("mekf_") && !header.contains("ekf_"), "{header}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert!(m.to_string().contains("estimators.run=smo"), "{m}");
    let out2 = dir.path().join("sw2");
    let args = [&base[..], &["--estimators", "smo,ekf", "--out", out2.to_str().unwrap()]].concat();
    assert_eq!(attmc(&args), 0);
    let header2 = std::fs::read_to_string(out2.join("points.csv")).unwrap();
    assert!(header2.lines().next().unwrap().contains("ekf_"));
    let out3 = dir.path().join("sw3");
    let args = [&base[..], &["--estimator", "mekf", "--out", out3.to_str().unwrap()]].concat();
    assert_eq!(attmc(&args), 2);
    assert!(!out3.exists());
}

/// Bad lists and a loop closed on an estimator not run: exit 2, nothing written, and the
/// error names the field.
#[test]
fn a_bad_estimator_list_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    for (set, list, field) in [
        (None, Some("smo,ukf"), "--estimators"),
        (None, Some(""), "estimators.run"),
        (None, Some("smo,smo"), "estimators.run"),
        (Some("control.feedback=mekf"), Some("smo"), "control.feedback"),
        (Some("control.feedback=ukf"), None, "control.feedback"),
        (Some("estimators.run=[]"), None, "estimators.run"),
    ] {
        let out = dir.path().join("bad");
        let mut a = vec!["run", "--backend", "cpu", "--duration", "2", "--out", out.to_str().unwrap()];
        a.extend(set.iter().flat_map(|s| ["--set", *s]));
        a.extend(list.iter().flat_map(|l| ["--estimators", *l]));
        assert_eq!(attmc(&a), 2, "{a:?}");
        assert!(!out.exists(), "{a:?} wrote {:?}", files_in(&out));
        let mut s = Scenario::load("thesis-case1").unwrap();
        let err = (|| {
            if let Some(x) = set {
                s = s.with_setting(x)?;
            }
            if let Some(l) = list {
                s = s.with_estimators(l)?;
            }
            Ok::<_, attmc::ScenarioError>(())
        })()
        .unwrap_err()
        .to_string();
        assert!(err.contains(field), "{a:?}: {err}");
    }
}

/// The steady pointing error (RMS over the last fifth) of each run, arcsec, and how many runs
/// lost the loop.
fn pointing(records: &[RunRecord]) -> (f64, usize) {
    let ok: Vec<f64> = records
        .iter()
        .filter(|r| !r.summary[CONTROL].diverged)
        .map(|r| r.summary[CONTROL].att_rms_arcsec)
        .collect();
    let mean = if ok.is_empty() { f64::NAN } else { ok.iter().sum::<f64>() / ok.len() as f64 };
    (mean, records.len() - ok.len())
}

/// Thesis case 2, 32 runs × 600 s on the reference. Measured: the truth fed, 10.30″ steady
/// pointing error; the MEKF in the loop 10.55″ (the EKF 33.7″ and the SMO 34.0″ in 8 runs); the
/// KF in the loop diverges in every run (its 3800″ error against a 10° threshold, the controller chasing
/// it). The MEKF-in-the-loop pointing must stay within a factor 2 of the truth-fed one and far
/// below the KF's.
#[test]
fn the_loop_closed_on_an_estimator_degrades_pointing_as_the_estimator_does() {
    let runs = 0..32;
    let (_, truth) =
        run_cpu(&scenario("thesis-case2", 600.0, "smo", "truth"), SEED, runs.clone(), |_| {}).unwrap();
    let (_, mekf) =
        run_cpu(&scenario("thesis-case2", 600.0, "mekf", "mekf"), SEED, runs.clone(), |_| {}).unwrap();
    let (_, kf) = run_cpu(&scenario("thesis-case2", 600.0, "kf", "kf"), SEED, runs, |_| {}).unwrap();
    let ((t, t_lost), (m, m_lost), (k, k_lost)) = (pointing(&truth), pointing(&mekf), pointing(&kf));
    eprintln!(
        "pointing rms: truth {t:.2}\" ({t_lost} lost), mekf {m:.2}\" ({m_lost}), kf {k:.2}\" ({k_lost})"
    );
    assert_eq!((t_lost, m_lost), (0, 0));
    assert!(m < 2.0 * t && m > 0.5 * t, "MEKF in the loop {m}\" against the truth-fed {t}\"");
    assert!(k_lost == 32 || k > 10.0 * m, "KF in the loop {k}\" ({k_lost} lost) against the MEKF's {m}\"");
    // A lost loop is flagged, excluded, and takes its estimator's flag with it.
    assert!(kf.iter().all(|r| r.summary[CONTROL].diverged == r.summary[KF].diverged));
}

/// Twins: the KF, the EKF and the SMO alone and a pair, fed the truth, on the GPU (f64 and f32)
/// against the reference with the `attmc validate` tolerances; and the loop closed on the MEKF
/// (all four run), case 2, 32 runs × 600 s, on the GPU in f64 (the f32 MEKF is compared in
/// gpu_campaign.rs), which reuses the full kernel the other GPU tests compile (the feedback is a
/// uniform). The MEKF alone is left out here: it is one more kernel whose cold first dispatch on
/// llvmpipe takes minutes (195 s f32, docs/gpu.md), and the CPU test above shows the MEKF's
/// records do not depend on the estimators beside it.
#[test]
fn chosen_estimators_and_the_closed_loop_on_the_gpu_match_the_reference() {
    let Some(gpu) = gpu_or_skip("chosen_estimators_and_the_closed_loop_on_the_gpu_match_the_reference")
    else {
        return;
    };
    let o = attmc::GpuOptions::default();
    let mut failures = Vec::new();
    let mut check = |what: &str, s: &Scenario, runs: u32, precisions: &[Precision]| {
        let (cs, cr) = run_cpu(s, SEED, 0..runs, |_| {}).unwrap();
        for &p in precisions {
            let (gs, gr) = match p {
                Precision::F64 => run_gpu::<f64>(gpu, s, SEED, 0..runs, &o, |_| {}).unwrap(),
                Precision::F32 => run_gpu::<f32>(gpu, s, SEED, 0..runs, &o, |_| {}).unwrap(),
            };
            if gs.excluded != cs.excluded {
                failures.push(format!("{what} {p}: diverged {:?} vs {:?}", gs.excluded, cs.excluded));
            }
            let rows = compare(&gs, &cs, p, attmc::campaign::settings(s).feedback);
            let set = s.estimator_set();
            for k in 0..run::N_METRICS {
                let written = set.has_slot(run::metric_estimator(k));
                let counted = gs.stats.iter().any(|r| r[k].moments.count > 0);
                if counted && !written {
                    failures.push(format!("{what} {p}: column {k} computed for an estimator not run"));
                }
            }
            for a in rows {
                eprintln!(
                    "{what} {p} {:>7} {:<20} mean rel {:.2e} std rel {:.2e} (tol {:.0e})",
                    a.estimator, a.metric, a.mean_rel, a.std_rel, a.tolerance
                );
                if !a.ok() {
                    failures.push(format!("{what} {p} {} {}: {a:?}", a.estimator, a.metric));
                }
            }
            if p == Precision::F64 {
                let (g, c) = (pointing(&gr), pointing(&cr));
                eprintln!(
                    "{what} f64 pointing: GPU {:.4}\" ({} lost), reference {:.4}\" ({} lost)",
                    g.0, g.1, c.0, c.1
                );
            }
        }
    };
    let both = [Precision::F64, Precision::F32];
    for e in ["kf", "ekf", "smo", "ekf,smo"] {
        check(e, &scenario("thesis-case1", 300.0, e, "truth"), 32, &both);
    }
    let mekf_loop = scenario("thesis-case2", 600.0, "kf,ekf,mekf,smo", "mekf");
    check("mekf in the loop", &mekf_loop, 32, &[Precision::F64]);
    assert!(failures.is_empty(), "{failures:#?}");
}
