//! The campaign tool end to end: sweeps on both backends, report files, replay, kill -9 and
//! resume, shard and merge, the cluster recipes, and bad input.

use crate::cli::{attmc, files_in};
use attmc::campaign::{CAMPAIGN_FILE, read_state};
use attmc::scenario::{PRESETS, Scenario};
use attmc::sweep;
use std::path::{Path, PathBuf};

/// Sweep criteria, f64 GPU vs reference: the attitude moments agree to ~1e-11 (engine issue),
/// the chattering measure differences of consecutive f64 estimates to ~1e-9; 1e-6 is the
/// campaign tolerance for everything but attitude moments (`validate::OTHER_REL_F64`).
const SWEEP_CRITERIA_REL: f64 = 1e-6;
/// Shards merged with Chan's update vs one machine's block merges: rounding only.
const MERGE_MOMENTS_REL: f64 = 1e-12;

fn rel(a: f64, b: f64) -> f64 {
    if a == b || (a.is_nan() && b.is_nan()) { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) }
}

/// Case 1 logged every 10 s (fewer readbacks on the GPU), 120 s.
fn sweep_scenario(dir: &Path) -> (Scenario, PathBuf) {
    let text = PRESETS[0]
        .toml
        .replace("log_interval_s = 1.0", "log_interval_s = 10.0")
        .replace("duration_s = 3600.0", "duration_s = 120.0");
    let f = dir.join("sweep.toml");
    std::fs::write(&f, &text).unwrap();
    (Scenario::load(f.to_str().unwrap()).unwrap(), f)
}

/// SMO switching gain × boundary layer where both matter (larger gains make the exact-flow
/// observer deadbeat: it then follows the measurement whatever the gains).
const K: &str = "smo.switching_gain=0.003,0.03,0.3";
const PHI: &str = "smo.boundary_layer=0.001,0.003,0.01";

#[test]
fn a_3x3_smo_sweep_picks_the_same_best_points_on_gpu_and_reference() {
    let Some(gpu) =
        attmc_tests::gpu_or_skip("a_3x3_smo_sweep_picks_the_same_best_points_on_gpu_and_reference")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (s, _) = sweep_scenario(dir.path());
    let params: Vec<_> = [K, PHI].iter().map(|t| sweep::parse_param(&s, t).unwrap()).collect();
    let pts = sweep::points(&params, None, 3).unwrap();
    assert_eq!(pts.len(), 9);
    let runs = 4;
    let plan = || sweep::Plan::new(s.clone(), params.clone(), pts.clone(), runs, 3).unwrap();
    let scratch = tempfile::tempdir().unwrap();
    let cpu = plan().run(&attmc::backend::CpuEngine, scratch.path(), |_| {}).unwrap();
    let g = plan()
        .run(&attmc::backend::GpuEngine::<f64>::new(gpu, Default::default()), scratch.path(), |_| {})
        .unwrap();
    let smo = attmc_reference::bank::SMO;
    // The sweep is not degenerate: points differ in error and in chattering.
    let errs: Vec<f64> = cpu.results.iter().map(|r| r.criteria(smo)[0]).collect();
    let chat: Vec<f64> = cpu.results.iter().map(|r| r.criteria(smo)[3]).filter(|c| c.is_finite()).collect();
    assert!(errs.iter().any(|e| (e - errs[3]).abs() > 1.0), "errors vary: {errs:?}");
    assert!(chat.iter().any(|c| (c - chat[0]).abs() > 0.1), "chattering varies: {chat:?}");
    for c in 0..sweep::CRITERIA.len() {
        assert_eq!(
            sweep::best(&g.results, smo, c),
            sweep::best(&cpu.results, smo, c),
            "best by {}",
            sweep::CRITERIA[c]
        );
    }
    assert_eq!(sweep::pareto(&g.results, smo), sweep::pareto(&cpu.results, smo));
    // Run in blocks of 4 instances (points end mid-block, blocks end mid-point): the same
    // figures and the same runs.csv as in one block.
    let mut small = plan();
    small.block = Some(4);
    let blocks = small.run(&attmc::backend::CpuEngine, scratch.path(), |_| {}).unwrap();
    for (a, b) in blocks.results.iter().zip(&cpu.results) {
        assert_eq!(a.values, b.values);
        for e in 0..attmc_reference::bank::SLOTS {
            assert_eq!(a.criteria(e).map(f64::to_bits), b.criteria(e).map(f64::to_bits));
        }
    }
    assert_eq!(blocks.results.len(), cpu.results.len());
    assert_eq!(std::fs::read(&blocks.runs_file).unwrap(), std::fs::read(&cpu.runs_file).unwrap());
    for (a, b) in g.results.iter().zip(&cpu.results) {
        for (x, y) in a.criteria(smo).iter().zip(b.criteria(smo)) {
            assert!(rel(*x, y) <= SWEEP_CRITERIA_REL, "{x} vs {y}");
        }
    }
}

#[test]
fn sweep_writes_points_best_pareto_and_heatmaps() {
    let dir = tempfile::tempdir().unwrap();
    let (_, f) = sweep_scenario(dir.path());
    let out = dir.path().join("sw");
    let code = attmc(&[
        "sweep",
        "--scenario",
        f.to_str().unwrap(),
        "--param",
        K,
        "--param",
        PHI,
        "--runs",
        "2",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let mut rd = csv::Reader::from_path(out.join("points.csv")).unwrap();
    let h = rd.headers().unwrap().clone();
    assert_eq!(&h[1], "estimators.smo.switching_gain");
    assert_eq!(&h[2], "estimators.smo.boundary_layer");
    assert!(h.iter().any(|c| c == "smo_chatter_mean_arcsec") && h.iter().any(|c| c == "pareto_smo"));
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 9);
    assert!(rows.iter().any(|r| &r[h.len() - 1] == "1"), "a Pareto front");
    let runs = csv::Reader::from_path(out.join("runs.csv")).unwrap().records().count();
    assert_eq!(runs, 18);
    check_report(&out);
    assert!(out.join("plots/sweep_att_rms_mean_arcsec.png").exists());
    // A Latin hypercube: every point inside the ranges, one per stratum of each parameter.
    let lhs = dir.path().join("lhs");
    let code = attmc(&[
        "sweep",
        "--scenario",
        f.to_str().unwrap(),
        "--param",
        "smo.switching_gain=0.01:0.3",
        "--param",
        "smo.boundary_layer=0.001:0.01",
        "--lhs",
        "5",
        "--runs",
        "1",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        lhs.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let pts: Vec<Vec<f64>> = csv::Reader::from_path(lhs.join("points.csv"))
        .unwrap()
        .records()
        .map(|r| r.unwrap().iter().skip(1).take(2).map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(pts.len(), 5);
    let mut strata: Vec<usize> = pts.iter().map(|p| ((p[0] - 0.01) / (0.29 / 5.0)) as usize).collect();
    strata.sort_unstable();
    assert_eq!(strata, [0, 1, 2, 3, 4]);
}

/// Every file of a finished directory exists and parses; report.html references only files
/// that exist.
fn check_report(dir: &Path) {
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    for k in [
        "tool_version",
        "git_revision",
        "scenario_toml",
        "seed",
        "backend",
        "adapter",
        "precision",
        "start_time",
        "end_time",
        "headline",
        "files",
    ] {
        assert!(m.get(k).is_some(), "manifest field {k}");
    }
    let s = Scenario::from_toml_str(m["scenario_toml"].as_str().unwrap(), "manifest").unwrap();
    // One headline per estimator run, then the controller's.
    let names: Vec<&str> =
        m["headline"].as_array().unwrap().iter().map(|h| h["estimator"].as_str().unwrap()).collect();
    let mut want = s.estimator_set().names();
    want.push("control");
    assert_eq!(names, want);
    for f in m["files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        let p = dir.join(f);
        assert!(p.exists(), "listed file {f}");
        let bytes = std::fs::read(&p).unwrap();
        assert!(bytes.len() > 100, "{f} is not empty");
        if f.ends_with(".png") {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f} is a PNG");
        }
        if f.ends_with(".svg") {
            let t = String::from_utf8(bytes).unwrap();
            assert!(
                t.contains("<svg")
                    && t.contains("</svg>")
                    && t.matches("<path").count() + t.matches("<rect").count() > 3,
                "{f} draws something"
            );
        }
    }
    let stats = csv::Reader::from_path(dir.join("stats.csv")).unwrap().headers().unwrap().clone();
    assert!(stats.iter().any(|c| c == "p99") && stats.iter().any(|c| c == "count"));
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(
        html.starts_with("<!DOCTYPE html>")
            && html.contains("Key figures")
            && html.contains("<img src=\"plots/")
    );
    let mut refs = 0;
    for attr in ["href=\"", "src=\""] {
        for part in html.split(attr).skip(1) {
            let target = &part[..part.find('"').unwrap()];
            assert!(dir.join(target).exists(), "report.html references {target}, which does not exist");
            refs += 1;
        }
    }
    assert!(refs >= 2, "the report links its plots");
    assert!(files_in(dir).iter().all(|f| !f.starts_with('.')), "no temporary or checkpoint files left");
}

#[test]
fn run_directory_files_exist_and_parse_and_replay_matches() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = out.to_str().unwrap();
    assert_eq!(
        attmc(&[
            "run",
            "--runs",
            "3",
            "--duration",
            "30",
            "--backend",
            "cpu",
            "--quiet",
            "--trace-runs",
            "0",
            "--out",
            o
        ]),
        0
    );
    check_report(&out);
    let st = read_state(&out.join(CAMPAIGN_FILE)).unwrap();
    assert!(st.complete);
    let mut rd = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let col = rd.headers().unwrap().iter().position(|h| h == "kf_diverged").unwrap();
    assert!(rd.records().all(|r| matches!(&r.unwrap()[col], "0" | "1")), "diverged columns read 0 or 1");
    // Replay run 1: the trace has every step, and its summary equals the recorded one
    // (both on the reference here: bit-identical).
    assert_eq!(attmc(&["replay", "--run", "1", o]), 0);
    let trace = out.join("replay/run-1.csv");
    let mut rd = csv::Reader::from_path(&trace).unwrap();
    assert!(rd.headers().unwrap().iter().any(|h| h == "smo_att_err_arcsec"));
    assert_eq!(rd.records().count(), 300);
    let s = st.identity.scenario().unwrap();
    let (p, _) = s.instance(st.identity.seed, 1).unwrap();
    let again = attmc_reference::run::simulate(&p, st.identity.seed, 1, &attmc::campaign::settings(&s));
    let rec =
        attmc::output::read_runs(&out.join("runs.csv"), &s.dispersed_paths(), s.estimator_set()).unwrap();
    let paths = s.dispersed_paths();
    let replayed = attmc::campaign::RunRecord {
        run: 1,
        draws: rec[1].draws.clone(),
        summary: again.summary,
        mekf_mis_err_arcsec: again.mekf_mis_err_arcsec,
    };
    assert_eq!(
        rec[1]
            .to_row(&paths, attmc_reference::bank::EstimatorSet::ALL)
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        replayed
            .to_row(&paths, attmc_reference::bank::EstimatorSet::ALL)
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    // Run 0 is traced in timeseries.csv (--trace-runs 0); on the reference its
    // recorded attitude errors are the replay's exactly, and run 1 is not in the file.
    let set = attmc::campaign::settings(&s);
    let (p0, _) = s.instance(st.identity.seed, 0).unwrap();
    let mut errs = Vec::new();
    attmc_reference::run::simulate_traced(&p0, st.identity.seed, 0, &set, |v| {
        let t = attmc::output::trace::TraceStep::from_view(&p0, v);
        errs.push(std::array::from_fn(|e| t.att_err_arcsec(e)));
    });
    let ts = out.join("timeseries.csv");
    assert_eq!(attmc::output::trace::att_err_gap(&ts, 0, &errs).unwrap(), Some([0.0; 4]));
    assert_eq!(attmc::output::trace::att_err_gap(&ts, 1, &errs).unwrap(), None);
    errs[5][0] = errs[5][0].map(|x| x + 1.0);
    let gap = attmc::output::trace::att_err_gap(&ts, 0, &errs).unwrap().unwrap();
    assert!((gap[0] - 1.0).abs() < 1e-9 && gap[1..] == [0.0; 3], "a changed step shows: {gap:?}");
    assert_eq!(attmc(&["replay", "--run", "3", o]), 2, "run 3 is not in the campaign");
    assert_eq!(attmc(&["replay", "--run", "0", dir.path().to_str().unwrap()]), 2, "not a campaign directory");
}

/// Per-cell equality of two campaigns' exact statistics: counts, histograms, min and max
/// equal; mean and Σx² within `tol` relative, M2 within `tol` of Σx² (M2 of a value nearly
/// the same in every run, a filter's σ, is a difference of nearly equal numbers, whose
/// rounding is on the scale of Σx²).
fn assert_stats_match(a: &attmc::campaign::EnsembleStats, b: &attmc::campaign::EnsembleStats, tol: f64) {
    assert_eq!(a.excluded, b.excluded);
    assert_eq!(a.runs, b.runs);
    for (ra, rb) in a.stats.iter().zip(&b.stats) {
        for (x, y) in ra.iter().zip(rb) {
            assert_eq!(x.moments.count, y.moments.count);
            assert_eq!(x.hist, y.hist);
            assert_eq!((x.moments.min, x.moments.max), (y.moments.min, y.moments.max));
            for (p, q) in [(x.moments.mean, y.moments.mean), (x.moments.sum_sq, y.moments.sum_sq)] {
                assert!(rel(p, q) <= tol, "{p} vs {q}");
            }
            let (p, q) = (x.moments.m2, y.moments.m2);
            assert!((p - q).abs() <= tol * x.moments.sum_sq.max(y.moments.sum_sq), "M2 {p} vs {q}");
        }
    }
}

#[test]
fn shards_merge_into_the_single_machine_campaign() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let common = [
        "--runs",
        "7",
        "--duration",
        "20",
        "--seed",
        "5",
        "--backend",
        "cpu",
        "--quiet",
        "--block-runs",
        "2",
    ];
    let run = |out: &Path, extra: &[&str]| {
        let mut a = vec!["run"];
        a.extend_from_slice(&common);
        a.extend_from_slice(extra);
        a.extend(["--out", out.to_str().unwrap()]);
        attmc(&a)
    };
    assert_eq!(run(&d("whole"), &[]), 0);
    for i in 0..3 {
        assert_eq!(run(&d(&format!("s{i}")), &["--shard", &format!("{i}/3"), "--trace-runs", ""]), 0);
    }
    let (s0, s1, s2, m) = (d("s0"), d("s1"), d("s2"), d("merged"));
    // Any order; a missing or doubled shard is refused with exit 2.
    assert_eq!(
        attmc(&["merge", s0.to_str().unwrap(), s1.to_str().unwrap(), "--out", m.to_str().unwrap()]),
        2
    );
    assert_eq!(
        attmc(&[
            "merge",
            s0.to_str().unwrap(),
            s1.to_str().unwrap(),
            s1.to_str().unwrap(),
            "--out",
            m.to_str().unwrap()
        ]),
        2
    );
    assert_eq!(
        attmc(&["merge", d("whole").to_str().unwrap(), s1.to_str().unwrap(), "--out", m.to_str().unwrap()]),
        2
    );
    assert!(!m.exists());
    assert_eq!(
        attmc(&[
            "merge",
            s2.to_str().unwrap(),
            s0.to_str().unwrap(),
            s1.to_str().unwrap(),
            "--quiet",
            "--out",
            m.to_str().unwrap()
        ]),
        0
    );
    assert_eq!(
        std::fs::read(m.join("runs.csv")).unwrap(),
        std::fs::read(d("whole").join("runs.csv")).unwrap()
    );
    let whole = read_state(&d("whole").join(CAMPAIGN_FILE)).unwrap().stats.to_stats().unwrap();
    let merged = read_state(&m.join(CAMPAIGN_FILE)).unwrap().stats.to_stats().unwrap();
    assert_stats_match(&whole, &merged, MERGE_MOMENTS_REL);
    check_report(&m);
}

pub(crate) fn attmc_binary() -> PathBuf {
    // target/<profile>/deps/integration-<hash> → target/<profile>/attmc
    let exe = std::env::current_exe().unwrap();
    let bin = exe.parent().unwrap().parent().unwrap().join(format!("attmc{}", std::env::consts::EXE_SUFFIX));
    assert!(bin.exists(), "{} not built (cargo test --workspace builds it)", bin.display());
    bin
}

/// Run the binary with `args` into `out` to the end.
fn run_through(bin: &Path, args: &[&str], out: &Path) {
    assert!(std::process::Command::new(bin).args(args).arg("--out").arg(out).status().unwrap().success());
}

/// Wait until the checkpoint in `out` counts at least `blocks` blocks; the count it reached.
fn wait_for_blocks(out: &Path, blocks: u32) -> u32 {
    let state = out.join(attmc::campaign::PARTIAL_DIR).join("state.json");
    let t0 = std::time::Instant::now();
    loop {
        if let Ok(s) = read_state(&state)
            && s.blocks_done >= blocks
        {
            return s.blocks_done;
        }
        assert!(t0.elapsed().as_secs() < 120, "no checkpoint of {blocks} blocks appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// A campaign killed with SIGKILL after some checkpointed blocks, then resumed, writes the
/// same files (stats.csv, runs.csv, campaign statistics) as one that ran through.
#[test]
fn kill_9_and_resume_equals_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("through"), dir.path().join("killed"));
    let args = [
        "run",
        "--runs",
        "40",
        "--duration",
        "300",
        "--seed",
        "11",
        "--backend",
        "cpu",
        "--block-runs",
        "2",
        "--quiet",
        "--trace-runs",
        "",
    ];
    let bin = attmc_binary();
    run_through(&bin, &args, &a);
    let mut child = std::process::Command::new(&bin).args(args).arg("--out").arg(&b).spawn().unwrap();
    let done_at_kill = wait_for_blocks(&b, 3);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(done_at_kill < 20, "killed before the end ({done_at_kill} of 20 blocks)");
    assert!(!b.join("manifest.json").exists(), "nothing final after the kill");
    assert!(!b.join("stats.csv").exists(), "nothing final after the kill");
    // Another campaign cannot be resumed into it, nor a fresh one started over it.
    let bs = b.to_str().unwrap();
    assert_eq!(attmc(&["run", "--resume", bs, "--scenario", "thesis-case2"]), 2);
    assert_eq!(attmc(&["run", "--resume", bs, "--seed", "12"]), 2);
    assert_eq!(attmc(&["run", "--runs", "40", "--out", bs]), 2);
    // The same binary as the uninterrupted run (the one `cargo build --workspace` made).
    let st = std::process::Command::new(&bin)
        .args(["run", "--resume", bs, "--quiet", "--trace-runs", ""])
        .status()
        .unwrap();
    assert!(st.success());
    for f in ["stats.csv", "runs.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} identical");
    }
    let (sa, sb) = (read_state(&a.join(CAMPAIGN_FILE)).unwrap(), read_state(&b.join(CAMPAIGN_FILE)).unwrap());
    assert_eq!(sa.stats, sb.stats, "bit-identical statistics");
    assert!(!b.join(attmc::campaign::PARTIAL_DIR).exists(), "checkpoint removed");
    assert_eq!(attmc(&["run", "--resume", bs]), 2, "nothing left to resume");
}

/// The Slurm job-array and Kubernetes Indexed-Job recipes of docs/cluster.md: their shared
/// entry script run as each array task / completion index, then merged.
#[test]
fn cluster_recipes_run_shards_that_merge() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let script = root.join("docs/cluster/attmc-shard.sh");
    let dir = tempfile::tempdir().unwrap();
    let bin = attmc_binary();
    for (var, base) in [("SLURM_ARRAY_TASK_ID", "slurm"), ("JOB_COMPLETION_INDEX", "k8s")] {
        for i in 0..2 {
            let st = std::process::Command::new("bash")
                .arg(&script)
                .env(var, i.to_string())
                .env("ATTMC", &bin)
                .env("ATTMC_SHARDS", "2")
                .env("ATTMC_RUNS", "4")
                .env("ATTMC_ARGS", "--duration 10 --backend cpu --quiet")
                .env("ATTMC_OUT", dir.path().join(base))
                .status()
                .unwrap();
            assert!(st.success(), "{var}={i}");
        }
        let shards: Vec<String> = (0..2)
            .map(|i| dir.path().join(base).join(format!("shard-{i}")).to_str().unwrap().to_string())
            .collect();
        let out = dir.path().join(format!("{base}-merged"));
        assert_eq!(attmc(&["merge", &shards[0], &shards[1], "--quiet", "--out", out.to_str().unwrap()]), 0);
        assert_eq!(read_state(&out.join(CAMPAIGN_FILE)).unwrap().stats.to_stats().unwrap().runs, 4);
    }
    // The job files call the script with the documented variables.
    let sbatch = std::fs::read_to_string(root.join("docs/cluster/attmc-array.sbatch")).unwrap();
    assert!(sbatch.contains("#SBATCH --array=0-") && sbatch.contains("attmc-shard.sh"));
    let job = std::fs::read_to_string(root.join("docs/cluster/attmc-indexed-job.yaml")).unwrap();
    assert!(job.contains("completionMode: Indexed") && job.contains("attmc-shard.sh"));
}

#[test]
fn campaign_tool_bad_inputs_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep", "--runs", "1", "--duration", "5", "--backend", "cpu", "--out", o];
        a.extend_from_slice(extra);
        attmc(&a)
    };
    assert_eq!(sweep(&["--scenario", "no-such", "--param", K]), 2, "unknown preset");
    assert_eq!(sweep(&["--param", "smo.switching_gain"]), 2, "no =");
    assert_eq!(sweep(&["--param", "smo.switching_gain=1:x:3"]), 2, "not a number");
    assert_eq!(sweep(&["--param", "smo.switching_gain=1:2:0"]), 2, "zero values");
    assert_eq!(sweep(&["--param", "smo.switching_gain=3:1"]), 2, "LO > HI");
    assert_eq!(sweep(&["--param", "smo.no_such_gain=1:2:2"]), 2, "path not in the scenario");
    assert_eq!(sweep(&["--param", "name=1:2:2"]), 2, "not numeric");
    assert_eq!(sweep(&["--param", "dt_s=0.1,0.2"]), 2, "timing");
    assert_eq!(sweep(&["--param", "smo.switching_gain[9]=1,2"]), 2, "index out of range");
    assert_eq!(sweep(&["--param", "smo.substeps=1.5"]), 2, "integer field");
    assert_eq!(sweep(&["--param", "smo.boundary_layer=-1,1"]), 2, "invalid value");
    assert_eq!(sweep(&["--param", K, "--param", K]), 2, "swept twice");
    assert_eq!(sweep(&["--param", K, "--lhs", "0"]), 2);
    for shard in ["2/2", "1", "a/b", "0/0", "-1/2"] {
        assert_eq!(attmc(&["run", "--shard", shard, "--out", o]), 2, "--shard {shard}");
    }
    assert_eq!(attmc(&["run", "--block-runs", "0", "--out", o]), 2);
    assert_eq!(attmc(&["run", "--resume", o]), 2, "nothing to resume");
    assert_eq!(attmc(&["merge", o, "--out", dir.path().join("m").to_str().unwrap()]), 2, "not a campaign");
    assert!(!out.exists(), "nothing created for bad input");
    assert!(!dir.path().join("m").exists());
    // An output directory that cannot be written.
    let file = dir.path().join("plain");
    std::fs::write(&file, b"x").unwrap();
    let sub = file.join("sub");
    let code = attmc(&[
        "sweep",
        "--runs",
        "1",
        "--duration",
        "5",
        "--backend",
        "cpu",
        "--param",
        K,
        "--out",
        sub.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
}

/// A resumed campaign traces the runs its start asked for (the checkpoint records them), a
/// disagreeing `--trace-runs` on resume is refused, and a hand-edited checkpoint is refused by
/// its digest (exit 2), never a panic; `attmc::campaign` unit tests check each field's own
/// check behind the digest.
#[test]
fn resume_keeps_trace_runs_and_refuses_a_malformed_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("c");
    let ds = d.to_str().unwrap();
    let mut s = Scenario::load("thesis-case1").unwrap();
    s.duration_s = 20.0;
    let mut c = attmc::Campaign::new(s, 6);
    c.backend = attmc::Backend::Cpu;
    c.seed = 5;
    let mut job = attmc::Job::new(c, 6, attmc::Shard::WHOLE, 2, d.clone());
    job.trace_runs = Some(vec![3]);
    job.trace_every = 10;
    // Interrupted inside its second block: the first is checkpointed.
    let stop = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        job.run(&attmc::backend::CpuEngine, None, |done| assert!(done <= 2, "interrupted"))
    }));
    assert!(stop.is_err());
    let state = d.join(attmc::campaign::PARTIAL_DIR).join("state.json");
    assert_eq!(read_state(&state).unwrap().blocks_done, 1);
    let good = std::fs::read_to_string(&state).unwrap();
    for (from, to) in [
        ("\"block_runs\":2", "\"block_runs\":0"),
        ("\"runs\":6", "\"runs\":0"),
        ("\"blocks_done\":1", "\"blocks_done\":9"),
        ("\"backend\":\"cpu\"", "\"backend\":\"tpu\""),
        ("\"trace_runs\":[3]", "\"trace_runs\":[30]"),
    ] {
        assert!(good.contains(from), "{from} in {good}");
        std::fs::write(&state, good.replace(from, to)).unwrap();
        assert_eq!(attmc(&["run", "--resume", ds, "--quiet"]), 2, "{to}");
        let why = read_state(&state).unwrap_err().to_string();
        assert!(why.contains("digest does not match"), "{to}: {why}");
    }
    // Pretty-printed by a JSON tool, or cut short: refused as well.
    let pretty =
        serde_json::to_string_pretty(&serde_json::from_str::<serde_json::Value>(&good).unwrap()).unwrap();
    for text in [pretty.as_str(), &good[..good.len() / 2], ""] {
        std::fs::write(&state, text).unwrap();
        assert_eq!(attmc(&["run", "--resume", ds, "--quiet"]), 2);
    }
    std::fs::write(&state, &good).unwrap();
    assert_eq!(attmc(&["run", "--resume", ds, "--trace-runs", "1", "--quiet"]), 2);
    assert_eq!(attmc(&["run", "--resume", ds, "--trace-every", "2", "--quiet"]), 2, "not as started");
    assert_eq!(attmc(&["run", "--resume", ds, "--quiet"]), 0);
    let mut ts = csv::Reader::from_path(d.join("timeseries.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = ts.records().map(Result::unwrap).collect();
    let runs: std::collections::BTreeSet<&str> = rows.iter().map(|r| &r[0]).collect();
    assert_eq!(runs.into_iter().collect::<Vec<_>>(), ["3"], "the runs the campaign was started with");
    let steps: Vec<u32> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
    assert_eq!(steps, (1..=20).map(|k| 10 * k).collect::<Vec<_>>(), "every 10th step, as started");
}

/// Ctrl-C (SIGINT) and SIGTERM mid-campaign: the finished blocks are checkpointed, stderr says
/// how to resume, the exit code is 130, and the resumed campaign equals one that ran through.
#[test]
fn sigint_checkpoints_says_how_to_resume_and_resumes_to_the_same_result() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("through"), dir.path().join("stopped"));
    let args = [
        "run",
        "--runs",
        "40",
        "--duration",
        "300",
        "--seed",
        "12",
        "--backend",
        "cpu",
        "--block-runs",
        "2",
        "--quiet",
        "--trace-runs",
        "",
    ];
    let bin = attmc_binary();
    run_through(&bin, &args, &a);
    for (signal, out) in [("-INT", b.clone()), ("-TERM", dir.path().join("terminated"))] {
        let child = std::process::Command::new(&bin)
            .args(args)
            .arg("--out")
            .arg(&out)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        wait_for_blocks(&out, 2);
        let state = out.join(attmc::campaign::PARTIAL_DIR).join("state.json");
        let killed =
            std::process::Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
        assert!(killed.success());
        let done = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(130), "{signal}: {stderr}");
        assert!(stderr.contains(&format!("attmc run --resume {}", out.display())), "{stderr}");
        let st = read_state(&state).unwrap();
        assert!(
            st.blocks_done >= 2 && st.blocks_done < 20,
            "stopped mid-campaign ({} blocks)",
            st.blocks_done
        );
        assert!(!out.join("stats.csv").exists(), "nothing final after the stop");
    }
    let st =
        std::process::Command::new(&bin).args(["run", "--resume"]).arg(&b).arg("--quiet").status().unwrap();
    assert!(st.success());
    for f in ["stats.csv", "runs.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f} identical");
    }
}

/// A kill during the final write-out, at three moments (before any final file, after some, after
/// all of them but before the checkpoint is removed): `--resume` finishes the directory with the
/// results of an uninterrupted run. The moments are made by stopping a job after its last block
/// (the state a kill leaves once every block is checkpointed) and writing the final files a kill
/// at each moment would have left.
#[test]
fn a_kill_during_the_final_write_out_is_resumed() {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through");
    let args = [
        "run",
        "--runs",
        "6",
        "--duration",
        "20",
        "--seed",
        "8",
        "--backend",
        "cpu",
        "--block-runs",
        "2",
        "--quiet",
    ];
    let mut a = args.to_vec();
    a.extend(["--trace-runs", "1", "--out", through.to_str().unwrap()]);
    assert_eq!(attmc(&a), 0);
    let finals = ["timeseries.csv", "stats.csv", "runs.csv", "campaign.json", "report.html", "manifest.json"];
    for moment in 0..3 {
        let d = dir.path().join(format!("cut{moment}"));
        let mut s = Scenario::load("thesis-case1").unwrap();
        s.duration_s = 20.0;
        let mut c = attmc::Campaign::new(s, 6);
        c.backend = attmc::Backend::Cpu;
        c.seed = 8;
        let mut job = attmc::Job::new(c, 6, attmc::Shard::WHOLE, 2, d.clone());
        job.trace_runs = Some(vec![1]);
        // Every block computed and checkpointed; the write-out not begun.
        job.run(&attmc::backend::CpuEngine, None, |_| {}).unwrap();
        let partial = d.join(attmc::campaign::PARTIAL_DIR);
        assert!(partial.join("runs.csv").exists() && partial.join("state.json").exists());
        let written: &[&str] = match moment {
            0 => &[],
            1 => &finals[..3],
            _ => &finals,
        };
        for f in written {
            std::fs::copy(through.join(f), d.join(f)).unwrap();
        }
        if moment == 1 {
            // A file half written under its temporary name.
            std::fs::write(d.join(".campaign.json.tmp.1"), "{\"ident").unwrap();
        }
        assert_eq!(attmc(&["run", "--resume", d.to_str().unwrap(), "--quiet"]), 0, "moment {moment}");
        for f in ["timeseries.csv", "stats.csv", "runs.csv"] {
            assert_eq!(
                std::fs::read(through.join(f)).unwrap(),
                std::fs::read(d.join(f)).unwrap(),
                "{f} at {moment}"
            );
        }
        let (x, y) =
            (read_state(&through.join(CAMPAIGN_FILE)).unwrap(), read_state(&d.join(CAMPAIGN_FILE)).unwrap());
        assert_eq!(x.stats, y.stats, "statistics at {moment}");
        assert!(!partial.exists(), "checkpoint removed at {moment}");
    }
}

/// Issue 19's reproduction: kill -9 as soon as the final runs.csv appears (the plots, the
/// report and the manifest still to come), then `--resume` finishes with the uninterrupted
/// run's results. Retried when the kill came too late to cut the write-out.
#[test]
fn kill_9_after_the_final_runs_csv_is_resumed() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "run",
        "--backend",
        "cpu",
        "--runs",
        "64",
        "--block-runs",
        "8",
        "--duration",
        "600",
        "--seed",
        "5",
        "--trace-runs",
        "",
        "--quiet",
    ];
    let bin = attmc_binary();
    let through = dir.path().join("through");
    run_through(&bin, &args, &through);
    let mut cut = false;
    for attempt in 0..5 {
        let k = dir.path().join(format!("k{attempt}"));
        let mut child = std::process::Command::new(&bin).args(args).arg("--out").arg(&k).spawn().unwrap();
        let t0 = std::time::Instant::now();
        while !k.join("runs.csv").exists() {
            assert!(t0.elapsed().as_secs() < 300, "no runs.csv appeared");
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        if !k.join(attmc::campaign::PARTIAL_DIR).join("state.json").exists() {
            continue; // finished before the kill
        }
        cut = true;
        assert!(!k.join("manifest.json").exists(), "the manifest is written last");
        let st = std::process::Command::new(&bin)
            .args(["run", "--resume"])
            .arg(&k)
            .arg("--quiet")
            .status()
            .unwrap();
        assert!(st.success(), "the cut write-out resumes");
        for f in ["stats.csv", "runs.csv"] {
            assert_eq!(std::fs::read(through.join(f)).unwrap(), std::fs::read(k.join(f)).unwrap(), "{f}");
        }
        assert!(k.join("manifest.json").exists() && !k.join(attmc::campaign::PARTIAL_DIR).exists());
        break;
    }
    assert!(cut, "no kill landed inside the write-out in 5 tries");
}

/// Resident memory of process `pid`, bytes (Linux).
fn rss_bytes(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let kb = status.lines().find_map(|l| l.strip_prefix("VmRSS:")).unwrap();
    kb.trim().trim_end_matches("kB").trim().parse::<u64>().unwrap() * 1024
}

/// Most resident memory a campaign of 2^32 − 1 runs or a sweep of 2 × (2^32 − 1) runs may take
/// once it computes: measured 47 MB for the run (10^5 runs × 1 s end to end: 20 MB), so 10×.
const HUGE_CAMPAIGN_RSS_BYTES: u64 = 500 << 20;

/// `attmc run --runs 4294967295` and `attmc sweep --runs 4294967295` start computing at once
/// (only the first runs are drawn before work starts, the rest with their block) in memory
/// that does not grow with the runs; sweeps too large to rank and a bad `--lhs` or
/// `--trace-runs` are exit 2.
#[test]
fn huge_campaigns_and_sweeps_start_at_once_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap();
    let bin = attmc_binary();
    let max = u32::MAX.to_string();
    let run_out = dir.path().join("run");
    let sweep_out = dir.path().join("sweep");
    let common = ["--runs", &max, "--duration", "5", "--backend", "cpu", "--quiet"];
    let mut run = std::process::Command::new(&bin)
        .arg("run")
        .args(common)
        .args(["--trace-runs=", "--out"])
        .arg(&run_out)
        .spawn()
        .unwrap();
    let blocks = wait_for_blocks(&run_out, 2);
    let rss = rss_bytes(run.id());
    run.kill().unwrap();
    run.wait().unwrap();
    assert!(rss < HUGE_CAMPAIGN_RSS_BYTES, "run: {rss} bytes after {blocks} blocks");
    let mut sw = std::process::Command::new(&bin)
        .arg("sweep")
        .args(common)
        .args(["--param", "smo.switching_gain=1,2", "--out"])
        .arg(&sweep_out)
        .spawn()
        .unwrap();
    // Computing: its runs file has rows.
    let t0 = std::time::Instant::now();
    let rows = loop {
        let file = std::fs::read_dir(&sweep_out)
            .into_iter()
            .flatten()
            .flatten()
            .find(|e| e.file_name().to_string_lossy().starts_with(".sweep-runs.csv."));
        if let Some(f) = file
            && f.metadata().unwrap().len() > 100_000
        {
            break f.metadata().unwrap().len();
        }
        assert!(t0.elapsed().as_secs() < 120, "the sweep computed nothing in 120 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let rss = rss_bytes(sw.id());
    sw.kill().unwrap();
    sw.wait().unwrap();
    assert!(rss < HUGE_CAMPAIGN_RSS_BYTES, "sweep: {rss} bytes with {rows} bytes of runs written");
    // Refused before anything is allocated or written.
    let o = dir.path().join("refused");
    let os = o.to_str().unwrap();
    let sweep = |extra: &[&str]| {
        let mut a = vec!["sweep", "--runs", "1", "--duration", "5", "--backend", "cpu", "--out", os];
        a.extend_from_slice(extra);
        attmc(&a)
    };
    assert_eq!(
        sweep(&["--param", "smo.switching_gain=1:2:3000", "--param", "smo.boundary_layer=0.001:0.01:3000"]),
        2,
        "9e6 grid points"
    );
    assert_eq!(sweep(&["--param", "smo.switching_gain=1:2", "--lhs", "100000000"]), 2, "1e8 LHS points");
    assert_eq!(sweep(&["--param", "smo.switching_gain=1:2:5", "--lhs", "4"]), 2, "a grid axis in an LHS");
    assert_eq!(attmc(&["run", "--runs", "8", "--shard", "1/2", "--trace-runs", "0", "--out", os]), 2);
    assert!(!o.exists(), "nothing written");
}
