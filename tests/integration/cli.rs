//! End-to-end: the `attmc` command line, in process (same code path as the binary).

use attmc::cli::main_with_args;
use attmc::scenario::{PRESETS, Scenario};
use std::path::Path;

pub(crate) fn attmc(args: &[&str]) -> i32 {
    let mut v = vec!["attmc"];
    v.extend_from_slice(args);
    main_with_args(v)
}

pub(crate) fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|it| it.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn run_writes_stats_runs_and_timeseries() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let code = attmc(&[
        "run",
        "--runs",
        "3",
        "--duration",
        "20",
        "--seed",
        "9",
        "--trace-runs",
        "0,1,2",
        "--out",
        o,
    ]);
    assert_eq!(code, 0);
    assert_eq!(
        files_in(&out),
        ["campaign.json", "manifest.json", "plots", "report.html", "runs.csv", "stats.csv", "timeseries.csv"],
        "no temporary files left"
    );
    let mut st = csv::Reader::from_path(out.join("stats.csv")).unwrap();
    assert_eq!(st.headers().unwrap().iter().collect::<Vec<_>>(), attmc::output::STATS_HEADER);
    let st_rows: Vec<csv::StringRecord> = st.records().map(Result::unwrap).collect();
    // Every metric column but the four the SMO never has (its NEES and σ per axis).
    assert_eq!(st_rows.len(), 20 * (attmc_reference::run::N_METRICS - 4));
    assert!(!st_rows.iter().any(|r| &r[1] == "smo" && (&r[2] == "nees" || r[2].starts_with("att_sigma"))));
    assert!(st_rows.iter().all(|r| r[3].parse::<u64>().unwrap() <= 3));
    let mut rr = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let rh = rr.headers().unwrap().clone();
    assert!(
        rh.iter().any(|h| h == "star_tracker.heads[1].misalignment_arcsec[2]"),
        "drawn values are columns"
    );
    assert!(rh.iter().any(|h| h == "mekf_mis2_z_err_arcsec"));
    assert_eq!(rr.records().count(), 3);
    let mut rd = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
    let header = rd.headers().unwrap().clone();
    assert_eq!(
        header.iter().collect::<Vec<_>>(),
        attmc::output::trace::header(2, attmc_reference::bank::EstimatorSet::ALL)
    );
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 3 * 200, "3 runs × every step of 20 s at 0.1 s");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (q0, att) = (col("q_bi_0"), col("kf_att_err_arcsec"));
    // Runs and steps are in order, each row's quaternion is unit norm (to f32, the default
    // precision) and the KF has an estimate whose error is finite.
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0].parse::<usize>().unwrap(), i / 200);
        assert_eq!(r[1].parse::<usize>().unwrap(), i % 200 + 1);
        let q: Vec<f64> = (q0..q0 + 4).map(|k| r[k].parse().unwrap()).collect();
        assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-6);
        let e: f64 = r[att].parse().unwrap();
        assert!(e.is_finite());
        // The per-axis error is the same rotation: its norm is the error angle.
        let axes: Vec<f64> = (att + 1..att + 4).map(|k| r[k].parse().unwrap()).collect();
        let n = axes.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!((n - e).abs() <= 1e-6 * e.max(1.0), "row {i}: |({axes:?})| = {n} vs {e}");
        // The KF's own σ about each axis is there and positive.
        assert!((att + 4..att + 7).all(|k| r[k].parse::<f64>().unwrap() > 0.0), "row {i}: σ");
        assert_eq!(&header[att + 4], "kf_att_sigma_x_arcsec");
    }
    // A run's rows do not depend on how many runs ran with it.
    let out1 = dir.path().join("one");
    assert_eq!(
        attmc(&[
            "run",
            "--runs",
            "1",
            "--duration",
            "20",
            "--seed",
            "9",
            "--trace-runs",
            "0",
            "--out",
            out1.to_str().unwrap()
        ]),
        0
    );
    let alone: Vec<csv::StringRecord> =
        csv::Reader::from_path(out1.join("timeseries.csv")).unwrap().records().map(Result::unwrap).collect();
    assert_eq!(alone, rows[..200].to_vec());
    // The trace's MEKF calibration columns are stats.csv's at the logged times (a one-run
    // campaign's stats are its values; both f64 on the CPU): errors and σ per axis.
    let mut checked = 0;
    for r in csv::Reader::from_path(out1.join("stats.csv")).unwrap().records().map(Result::unwrap) {
        let metric = &r[2];
        let cal = attmc_reference::run::CAL_METRICS.iter().flatten().any(|m| *m == metric);
        if &r[1] != "mekf" || !cal || r[5].is_empty() {
            continue;
        }
        let step = (r[0].parse::<f64>().unwrap() * 10.0).round() as usize;
        let traced = &alone[step - 1][col(&format!("mekf_{metric}"))];
        assert_eq!(traced.parse::<f64>().unwrap(), r[5].parse::<f64>().unwrap(), "t {} {metric}", &r[0]);
        checked += 1;
    }
    // 24 columns (bias, scale, two heads; error and σ) at each of the 20 logged times but the
    // first (the MEKF's first estimate comes with the first star-tracker sample at 1 s).
    assert!(checked >= 19 * 24, "{checked} calibration values compared");
    // --trace-every 10: the rows of every 10th step (one a second), the same values.
    let tenth = dir.path().join("tenth");
    let t = tenth.to_str().unwrap();
    let args =
        ["run", "--runs", "1", "--duration", "20", "--seed", "9", "--trace-runs", "0", "--trace-every", "10"];
    assert_eq!(attmc(&[&args[..], &["--out", t]].concat()), 0);
    let every: Vec<csv::StringRecord> =
        csv::Reader::from_path(tenth.join("timeseries.csv")).unwrap().records().map(Result::unwrap).collect();
    let want: Vec<csv::StringRecord> = rows[..200].iter().skip(9).step_by(10).cloned().collect();
    assert_eq!(every.len(), 20);
    assert_eq!(every, want);
    assert_eq!(
        attmc(
            &[&args[..9], &["--trace-every", "0", "--out", dir.path().join("z").to_str().unwrap()]].concat()
        ),
        2
    );
}

/// Quiet means quiet: without XDG_RUNTIME_DIR, Mesa's Vulkan driver printed "error:
/// XDG_RUNTIME_DIR is invalid or not set in the environment." twice on runs that succeed; the
/// binary gives itself a private runtime directory, so a `--quiet` GPU run prints nothing.
#[test]
fn a_quiet_gpu_run_prints_nothing_without_a_runtime_directory() {
    if attmc_tests::gpu_or_skip("a_quiet_gpu_run_prints_nothing_without_a_runtime_directory").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(crate::campaign_tool::attmc_binary())
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "run",
            "--backend",
            "gpu",
            "--runs",
            "2",
            "--duration",
            "2",
            "--estimators",
            "smo",
            "--quiet",
            "--out",
        ])
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr), "", "stderr of a quiet run");
}

#[test]
fn run_defaults_are_the_embedded_default_scenario() {
    // `attmc run` with no arguments: the first preset, one run, seed 1, ./attmc-out.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("attmc-out");
    assert_eq!(attmc(&["run", "--duration", "5", "--quiet", "--out", out.to_str().unwrap()]), 0);
    for f in ["stats.csv", "runs.csv"] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert!(!out.join("timeseries.csv").exists(), "no trace unless asked for (--trace-runs)");
    assert_eq!(PRESETS[0].name, "thesis-case1");
}

#[test]
fn bad_inputs_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    assert_eq!(attmc(&["run", "--scenario", "no-such", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--runs", "0", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--duration", "-3", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--seed", "minus-one", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--bogus"]), 2);
    assert_eq!(attmc(&["run", "--backend", "tpu", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--precision", "f16", "--out", o]), 2);
    assert_eq!(attmc(&["validate", "--runs", "0"]), 2);
    assert_eq!(attmc(&["validate", "--scenario", "no-such"]), 2);
    assert_eq!(attmc(&["validate", "--duration", "-1"]), 2);
    assert_eq!(attmc(&["run", "--runs", "3", "--trace-runs", "3", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--trace-runs", "first", "--out", o]), 2);
    assert!(!out.exists(), "nothing created for bad input");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, PRESETS[0].toml.replace("dt_s = 0.1", "dt_s = 0.0")).unwrap();
    assert_eq!(attmc(&["run", "--scenario", bad.to_str().unwrap(), "--out", o]), 2);
    assert_eq!(attmc(&["scenario", "check", bad.to_str().unwrap()]), 2);
    assert!(!out.exists());
    // An output path under a regular file cannot be created.
    let file = dir.path().join("plain");
    std::fs::write(&file, b"x").unwrap();
    assert_eq!(attmc(&["run", "--duration", "1", "--out", file.join("sub").to_str().unwrap()]), 2);
}

#[test]
fn scenario_show_prints_files_that_load_back_unchanged() {
    for p in PRESETS {
        let s = Scenario::from_toml_str(p.toml, p.name).unwrap();
        // `scenario show` prints the embedded file verbatim (comments kept) …
        assert_eq!(attmc(&["scenario", "show", p.name]), 0);
        // … and a file written from the parsed scenario loads back equal.
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("s.toml");
        std::fs::write(&f, s.to_toml()).unwrap();
        assert_eq!(Scenario::load(f.to_str().unwrap()).unwrap(), s);
        assert_eq!(attmc(&["scenario", "check", f.to_str().unwrap()]), 0);
    }
    assert_eq!(attmc(&["scenario", "show", "nope"]), 2);
    assert_eq!(attmc(&["scenario", "list"]), 0);
}

/// f32 trace against the f64 reference, attitude error per step (arcsec): measured on
/// lavapipe (case 1, 20 s) 0.099″ KF, 0.14″ EKF, 0.043″ MEKF, 0.045″ SMO; bound about 3× the
/// largest.
const GPU_TRACE_ATT_ERR_ARCSEC: f64 = 0.4;

/// `attmc run --backend gpu` writes the same files as the CPU backend, and `attmc validate`
/// passes (exit 0) on the default scenario.
#[test]
fn gpu_run_and_validate() {
    if attmc_tests::gpu_or_skip("gpu_run_and_validate").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let code = attmc(&[
        "run",
        "--backend",
        "gpu",
        "--runs",
        "2",
        "--duration",
        "20",
        "--trace-runs",
        "0",
        "--out",
        o,
        "--quiet",
    ]);
    assert_eq!(code, 0);
    assert_eq!(
        files_in(&out),
        ["campaign.json", "manifest.json", "plots", "report.html", "runs.csv", "stats.csv", "timeseries.csv"]
    );
    // timeseries.csv is the GPU's own f32 trace of run 0: every step, and its attitude errors
    // within GPU_TRACE_ATT_ERR_ARCSEC of the f64 reference's at every step, per estimator.
    let ts = out.join("timeseries.csv");
    let mut rd = csv::Reader::from_path(&ts).unwrap();
    assert_eq!(
        rd.headers().unwrap().iter().collect::<Vec<_>>(),
        attmc::output::trace::header(2, attmc_reference::bank::EstimatorSet::ALL)
    );
    assert_eq!(rd.records().count(), 200);
    let s = Scenario::load("thesis-case1").unwrap();
    let mut s20 = s.clone();
    s20.duration_s = 20.0;
    let (p0, _) = s20.instance(1, 0).unwrap();
    let mut errs = Vec::new();
    attmc_reference::run::simulate_traced(&p0, 1, 0, &attmc::campaign::settings(&s20), |v| {
        let t = attmc::output::trace::TraceStep::from_view(&p0, v);
        errs.push(std::array::from_fn(|e| t.att_err_arcsec(e)));
    });
    let gap = attmc::output::trace::att_err_gap(&ts, 0, &errs).unwrap().unwrap();
    eprintln!("GPU f32 trace vs reference, largest |Δ att err| per estimator (arcsec): {gap:?}");
    assert!(gap.iter().all(|g| *g < GPU_TRACE_ATT_ERR_ARCSEC), "{gap:?}");
    assert_eq!(attmc(&["replay", "--run", "0", o]), 0);
    assert_eq!(attmc(&["validate", "--runs", "4", "--duration", "20"]), 0);
}

/// `run --set` is the same campaign as a run of the edited file, bit for bit, and records the
/// override; a bad path or value exits 2 naming it and writes nothing.
#[test]
fn set_overrides_equal_an_edited_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = Scenario::load("thesis-case1").unwrap().to_toml();
    assert_eq!(text.matches("rate_hz = 10.0").count(), 2, "gyro and star tracker at 10 Hz");
    // The gyro's rate is the first `rate_hz` of the normalised file (its table comes first).
    let edited = d.join("edited.toml");
    std::fs::write(&edited, text.replacen("rate_hz = 10.0", "rate_hz = 5.0", 1)).unwrap();
    let common = ["run", "--backend", "cpu", "--runs", "3", "--duration", "30", "--seed", "4", "--quiet"];
    let (a, b) = (d.join("set"), d.join("file"));
    let mut args = common.to_vec();
    args.extend(["--set", "gyro.rate_hz=5", "--trace-runs", "1", "--out", a.to_str().unwrap()]);
    assert_eq!(attmc(&args), 0);
    let mut args = common.to_vec();
    args.extend(["--scenario", edited.to_str().unwrap(), "--trace-runs", "1", "--out", b.to_str().unwrap()]);
    assert_eq!(attmc(&args), 0);
    for f in ["stats.csv", "runs.csv", "timeseries.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["overrides"], serde_json::json!(["gyro.rate_hz=5"]));
    assert!(m["scenario_toml"].as_str().unwrap().contains("rate_hz = 5.0"));
    for bad in ["gyro.no_such=1", "gyro.rate_hz=-5", "gyro.rate_hz", "torques.drag.enabled=perhaps"] {
        let out = d.join("bad");
        let mut args = common.to_vec();
        args.extend(["--set", bad, "--out", out.to_str().unwrap()]);
        assert_eq!(attmc(&args), 2, "--set {bad}");
        assert!(!out.exists(), "--set {bad} wrote {:?}", files_in(&out));
    }
    // --duration and --set are checked together: half a second logged every 0.1 s.
    let short = d.join("short");
    let args = ["run", "--backend", "cpu", "--runs", "2", "--duration", "0.5", "--set", "log_interval_s=0.1"];
    let mut args = args.to_vec();
    args.extend(["--quiet", "--out", short.to_str().unwrap()]);
    assert_eq!(attmc(&args), 0);
    let stats = std::fs::read_to_string(short.join("stats.csv")).unwrap();
    let times: Vec<f64> = stats.lines().skip(1).filter_map(|l| l.split(',').next()?.parse().ok()).collect();
    assert!(
        times.iter().any(|&t| (t - 0.1).abs() < 1e-9) && times.iter().any(|&t| (t - 0.5).abs() < 1e-9),
        "{times:?}"
    );
}

/// An output directory is never overwritten by surprise: a different campaign's result needs
/// --force (which removes that result's files, stale traces and replays included), the same
/// campaign may rerun into its own directory, the user's own files and `/` are never written
/// into, and a directory another live attmc is writing is refused.
#[test]
fn output_directories_are_not_overwritten_by_surprise() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("d");
    let ds = d.to_str().unwrap();
    let run = |seed: &str, trace: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            "--backend",
            "cpu",
            "--runs",
            "2",
            "--duration",
            "5",
            "--quiet",
            "--seed",
            seed,
            "--trace-runs",
            trace,
        ];
        args.extend_from_slice(extra);
        attmc(&args)
    };
    assert_eq!(run("1", "1", &["--out", ds]), 0);
    assert_eq!(attmc(&["replay", "--run", "1", ds]), 0);
    assert!(d.join("replay").is_dir());
    let first = std::fs::read(d.join("stats.csv")).unwrap();
    // Another campaign: refused, nothing touched.
    assert_eq!(run("2", "", &["--out", ds]), 2);
    assert_eq!(std::fs::read(d.join("stats.csv")).unwrap(), first);
    // The same campaign again: allowed, same results.
    assert_eq!(run("1", "1", &["--out", ds]), 0);
    assert_eq!(std::fs::read(d.join("stats.csv")).unwrap(), first);
    // --force: the earlier result goes, its trace and replay with it.
    assert_eq!(run("2", "", &["--out", ds, "--force"]), 0);
    assert_ne!(std::fs::read(d.join("stats.csv")).unwrap(), first);
    assert!(!d.join("timeseries.csv").exists(), "stale trace removed");
    assert!(!d.join("replay").exists(), "stale replay removed");
    // The user's own files: never, even with --force.
    let mine = t.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("stats.csv"), "my data").unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let mut args = vec!["--out", mine.to_str().unwrap()];
        args.extend_from_slice(extra);
        assert_eq!(run("1", "", &args), 2);
        assert_eq!(std::fs::read_to_string(mine.join("stats.csv")).unwrap(), "my data");
        assert_eq!(files_in(&mine), ["stats.csv"]);
    }
    // Merging into a shard's directory would replace the shard.
    assert_eq!(attmc(&["merge", ds, "--out", ds]), 2);
    assert_eq!(run("1", "", &["--out", "/"]), 2);
    // A live writer's lock (pid 1 is always alive) keeps others out; a dead one's does not.
    let e = t.path().join("e");
    std::fs::create_dir(&e).unwrap();
    std::fs::write(e.join(attmc::output::claim::LOCK_FILE), "1").unwrap();
    assert_eq!(run("1", "", &["--out", e.to_str().unwrap()]), 2);
    std::fs::write(e.join(attmc::output::claim::LOCK_FILE), "4294967295").unwrap();
    assert_eq!(run("1", "", &["--out", e.to_str().unwrap()]), 0);
    assert!(!e.join(attmc::output::claim::LOCK_FILE).exists(), "the lock is released");
}

/// `--format csv,parquet` writes each table also as Parquet, which reads back (with the
/// `parquet` crate) to the CSV's columns and values; report.html shows every plot it links,
/// every link is a file of the directory, and it names no external URL.
#[test]
fn parquet_tables_equal_the_csv_and_the_report_links_only_its_own_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let args = ["run", "--backend", "cpu", "--runs", "3", "--duration", "20", "--trace-runs", "1"];
    let code = attmc(
        &[&args[..], &["--trace-every", "10", "--format", "csv,parquet", "--out", o, "--quiet"]].concat(),
    );
    assert_eq!(code, 0);
    for t in ["stats", "runs", "timeseries"] {
        let (names, rows) = attmc::output::parquet::read_rows(&out.join(format!("{t}.parquet"))).unwrap();
        let mut r = csv::Reader::from_path(out.join(format!("{t}.csv"))).unwrap();
        assert_eq!(names, r.headers().unwrap().iter().collect::<Vec<_>>(), "{t}: the same columns");
        let want: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), want.len(), "{t}: the same rows");
        for (i, (g, w)) in rows.iter().zip(&want).enumerate() {
            for (k, (x, y)) in g.iter().zip(w.iter()).enumerate() {
                let same = x == y
                    || matches!((x.parse::<f64>(), y.parse::<f64>()), (Ok(a), Ok(b)) if a == b || (a.is_nan() && b.is_nan()));
                assert!(same, "{t} row {i} column {}: parquet {x} vs csv {y}", names[k]);
            }
        }
    }
    let bad = attmc(&[&args[..], &["--format", "xlsx", "--out", o, "--force", "--quiet"]].concat());
    assert_eq!(bad, 2, "an unknown format is refused");
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(!report.contains("http://") && !report.contains("https://"), "no external URL");
    let mut links = Vec::new();
    for attr in ["src=\"", "href=\""] {
        for (i, _) in report.match_indices(attr) {
            let rest = &report[i + attr.len()..];
            links.push(rest[..rest.find('"').unwrap()].to_string());
        }
    }
    for l in &links {
        assert!(out.join(l).is_file(), "report links {l}, which is not a file of the directory");
    }
    let shown: Vec<&String> = links.iter().filter(|l| l.ends_with(".svg")).collect();
    for p in std::fs::read_dir(out.join("plots")).unwrap() {
        let name = format!("plots/{}", p.unwrap().file_name().to_string_lossy());
        assert!(links.contains(&name), "report does not link {name}");
        if name.ends_with(".svg") {
            assert!(report.contains(&format!("<img src=\"{name}\"")), "report does not show {name}");
        }
    }
    assert!(shown.len() >= 5, "attitude, per-axis, NEES, rate and misalignment figures: {shown:?}");
    assert!(report.contains("drawn from <a href=\"stats.csv\">stats.csv</a>"));
    assert!(
        report.contains("<h2>Dispersions</h2>") && report.contains("initial_bias_deg_h"),
        "dispersion table"
    );
}
