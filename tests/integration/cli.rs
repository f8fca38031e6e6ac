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
    assert_eq!(st_rows.len(), 20 * attmc_reference::run::N_METRICS);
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
    assert_eq!(&header[0], "run");
    assert!(header.iter().any(|h| h == "str2_q_si_3"));
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 3 * 21, "3 runs × (t = 0 … 20 s at 1 s)");
    // Runs are in order and each row's quaternion is unit norm.
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0].parse::<usize>().unwrap(), i / 21);
        let q: Vec<f64> = (2..6).map(|k| r[k].parse().unwrap()).collect();
        assert!((q.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12);
    }
    // A run's rows do not depend on how many runs ran with it.
    let out1 = dir.path().join("one");
    assert_eq!(
        attmc(&["run", "--runs", "1", "--duration", "20", "--seed", "9", "--out", out1.to_str().unwrap()]),
        0
    );
    let alone: Vec<csv::StringRecord> =
        csv::Reader::from_path(out1.join("timeseries.csv")).unwrap().records().map(Result::unwrap).collect();
    assert_eq!(alone, rows[..21].to_vec());
}

#[test]
fn run_defaults_are_the_embedded_default_scenario() {
    // `attmc run` with no arguments: the first preset, one run, seed 1, ./attmc-out.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("attmc-out");
    assert_eq!(attmc(&["run", "--duration", "5", "--quiet", "--out", out.to_str().unwrap()]), 0);
    for f in ["stats.csv", "runs.csv", "timeseries.csv"] {
        assert!(out.join(f).exists(), "{f}");
    }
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
    let code = attmc(&["run", "--backend", "gpu", "--runs", "2", "--duration", "20", "--out", o, "--quiet"]);
    assert_eq!(code, 0);
    assert_eq!(
        files_in(&out),
        ["campaign.json", "manifest.json", "plots", "report.html", "runs.csv", "stats.csv", "timeseries.csv"]
    );
    assert_eq!(attmc(&["validate", "--runs", "4", "--duration", "20"]), 0);
}
