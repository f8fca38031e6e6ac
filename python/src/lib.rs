//! `attmc._attmc`: the attmc library as seen from Python. Each function loads or checks a
//! scenario, or runs a campaign or a sweep into a directory exactly as `attmc run` / `attmc
//! sweep` write it, and hands back its tables as columns (numbers as f64, text as str) for the
//! Python package (python/attmc/__init__.py) to make into pandas DataFrames. Campaigns run on a
//! worker thread with the GIL released; the calling thread watches for Ctrl-C and asks the
//! campaign to stop ([`attmc::campaign::request_stop`]).

use attmc::campaign::{Campaign, Job, Shard, clear_stop, default_block_runs, overrides, request_stop};
use attmc::output::{CampaignDir, tables, trace, write_campaign_dir};
use attmc::{Backend, Precision, Scenario};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Why a call failed: bad input (ValueError, naming the field) or anything else (RuntimeError);
/// a stop asked for with Ctrl-C is raised as the KeyboardInterrupt itself ([`in_worker`]).
enum Fail {
    Input(String),
    Other(String),
}

impl From<Fail> for PyErr {
    fn from(f: Fail) -> PyErr {
        match f {
            Fail::Input(m) => PyValueError::new_err(m),
            Fail::Other(m) => PyRuntimeError::new_err(m),
        }
    }
}

fn input(e: impl ToString) -> Fail {
    Fail::Input(e.to_string())
}

fn other(e: impl ToString) -> Fail {
    Fail::Other(e.to_string())
}

/// A scenario from a name or path (`json` false) or from the JSON of a dict (`json` true),
/// with the checks of `attmc scenario check`.
fn load(scenario: &str, json: bool) -> Result<Scenario, Fail> {
    if !json {
        return Scenario::load(scenario).map_err(input);
    }
    let v: serde_json::Value = serde_json::from_str(scenario).map_err(input)?;
    let t = toml::Value::try_from(v)
        .map_err(|e| input(format!("the scenario cannot be written as TOML: {e}")))?;
    let text =
        toml::to_string(&t).map_err(|e| input(format!("the scenario cannot be written as TOML: {e}")))?;
    Scenario::from_toml_str(&text, "(from a dict)").map_err(input)
}

/// The scenario with `duration_s`, then `set` in order, then `estimators` applied (the order
/// of `attmc run --duration --set --estimators`).
fn prepare(
    scenario: &str,
    json: bool,
    duration_s: Option<f64>,
    set: &[String],
    estimators: Option<&str>,
) -> Result<Scenario, Fail> {
    let mut s = load(scenario, json)?;
    if let Some(d) = duration_s {
        s.duration_s = d;
        s.validate("the scenario with duration_s").map_err(input)?;
    }
    for x in set {
        s = s.with_setting(x).map_err(input)?;
    }
    if let Some(list) = estimators {
        s = s.with_estimators(list).map_err(input)?;
    }
    Ok(s)
}

fn backend_of(name: &str) -> Result<Backend, Fail> {
    match name {
        "auto" => Ok(Backend::Auto),
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        _ => Err(input(format!("backend `{name}`: expected \"auto\", \"cpu\" or \"gpu\""))),
    }
}

fn precision_of(name: &str) -> Result<Precision, Fail> {
    match name {
        "f32" => Ok(Precision::F32),
        "f64" => Ok(Precision::F64),
        _ => Err(input(format!("precision `{name}`: expected \"f32\" or \"f64\""))),
    }
}

/// Resolve `backend` for `work` (`auto` decides as `attmc run` does) and hand `f` the engine
/// and the backend it resolved to.
fn with_engine<T>(
    backend: Backend,
    precision: Precision,
    work: &attmc::backend::Workload,
    f: impl FnOnce(&dyn attmc::Engine, Backend) -> Result<T, Fail>,
) -> Result<T, Fail> {
    let resolved = backend.resolve(work).map_err(other)?;
    let engine =
        attmc::backend::engine(resolved.backend, precision, Default::default(), resolved.gpu.as_ref())
            .map_err(other)?;
    f(engine.as_ref(), resolved.backend)
}

/// Run `work` on a worker thread with the GIL released. Every 0.1 s the calling thread takes
/// the GIL back to check for Ctrl-C (a KeyboardInterrupt asks the campaign to stop and is
/// raised once it has) and, with `progress`, to write `done`/`total` runs to sys.stderr.
fn in_worker<T: Send>(
    py: Python<'_>,
    progress: bool,
    total: u64,
    work: impl FnOnce(&AtomicU64) -> Result<T, Fail> + Send,
) -> PyResult<T> {
    clear_stop();
    let done = AtomicU64::new(0);
    let stderr = py.import("sys")?.getattr("stderr")?;
    std::thread::scope(|sc| {
        let worker = sc.spawn(|| work(&done));
        let mut interrupt: Option<PyErr> = None;
        let mut shown = u64::MAX;
        loop {
            let finished = py.allow_threads(|| {
                let t0 = std::time::Instant::now();
                while !worker.is_finished() && t0.elapsed() < std::time::Duration::from_millis(100) {
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                worker.is_finished()
            });
            if interrupt.is_none()
                && let Err(e) = py.check_signals()
            {
                request_stop();
                interrupt = Some(e);
            }
            let d = done.load(Ordering::Relaxed);
            if progress && (d != shown || finished) {
                shown = d;
                let end = if finished { "\n" } else { "" };
                let _ = stderr.call_method1("write", (format!("\rattmc: {d}/{total} runs{end}"),));
            }
            if finished {
                break;
            }
        }
        let out = worker.join().map_err(|_| PyRuntimeError::new_err("the campaign's thread panicked"))?;
        clear_stop();
        match (interrupt, out) {
            (Some(e), _) => Err(e),
            (None, r) => r.map_err(PyErr::from),
        }
    })
}

/// The rows of a table as columns: a field that parses as a number is an f64 (an empty field
/// NaN) when every field of its column does, else the column stays text.
fn columns<'py>(py: Python<'py>, header: &[String], rows: &[Vec<String>]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, name) in header.iter().enumerate() {
        let field = |r: &Vec<String>| r.get(k).cloned().unwrap_or_default();
        let nums: Option<Vec<f64>> = rows
            .iter()
            .map(|r| {
                let f = field(r);
                if f.is_empty() { Some(f64::NAN) } else { f.parse::<f64>().ok() }
            })
            .collect();
        match nums {
            Some(v) => d.set_item(name, v)?,
            None => d.set_item(name, rows.iter().map(field).collect::<Vec<String>>())?,
        }
    }
    Ok(d)
}

/// `attmc scenario show`: the scenario `name_or_path` (an embedded preset or a TOML file) as
/// TOML text.
#[pyfunction]
fn scenario_toml(name_or_path: &str) -> PyResult<String> {
    Ok(load(name_or_path, false)?.to_toml())
}

/// `attmc scenario check` on a scenario given as the JSON of a dict: its TOML text, or
/// ValueError with every problem, each naming its field.
#[pyfunction]
fn check_json(json: &str) -> PyResult<String> {
    Ok(load(json, true)?.to_toml())
}

/// What a finished campaign hands back besides its directory.
struct RunOut {
    stats_header: Vec<String>,
    stats_rows: Vec<Vec<String>>,
    runs_header: Vec<String>,
    runs_rows: Vec<Vec<f64>>,
    backend: String,
    precision: String,
    scenario_toml: String,
}

/// `attmc run` into `out_dir` (an empty directory): the campaign's directory as the CLI writes
/// it; returns stats.csv's and runs.csv's columns and what `trace` needs.
#[pyfunction]
#[pyo3(signature = (scenario, json, runs, duration_s, seed, estimators, backend, precision, set, out_dir, progress))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    scenario: &str,
    json: bool,
    runs: u32,
    duration_s: Option<f64>,
    seed: u64,
    estimators: Option<String>,
    backend: &str,
    precision: &str,
    set: Vec<String>,
    out_dir: PathBuf,
    progress: bool,
) -> PyResult<Bound<'py, PyDict>> {
    if runs == 0 {
        return Err(PyValueError::new_err("runs: must be at least 1"));
    }
    let s = prepare(scenario, json, duration_s, &set, estimators.as_deref())?;
    let backend = backend_of(backend)?;
    let precision = precision_of(precision)?;
    let work = attmc::backend::Workload::of(&s, u64::from(runs), precision);
    let out = in_worker(py, progress, u64::from(runs), |done| {
        with_engine(backend, precision, &work, |engine, resolved| {
            let mut campaign = Campaign::new(s.clone(), runs);
            campaign.seed = seed;
            campaign.precision = precision;
            campaign.backend = resolved;
            let block = default_block_runs(resolved, s.timing().steps);
            let mut job = Job::new(campaign, runs, Shard::WHOLE, block, out_dir.clone());
            job.overrides = overrides(&set, estimators.as_deref());
            job.trace_runs = Some(Vec::new());
            let fin =
                job.run(engine, None, |d| done.store(u64::from(d), Ordering::Relaxed)).map_err(other)?;
            write_campaign_dir(&CampaignDir {
                kind: "run",
                dir: &out_dir,
                scenario: &s,
                state: &fin.state,
                stats: &fin.stats,
                runs_files: std::slice::from_ref(&fin.runs_file),
                n_runs: fin.n_runs,
                headline: &fin.headline,
                traced: &[],
                trace_every: 1,
                trace: &|r| Ok(engine.trace(&s, seed, r)?),
                formats: Default::default(),
            })
            .map_err(other)?;
            let set_e = s.estimator_set();
            let draw_paths = s.dispersed_paths();
            let records = tables::read_runs(&out_dir.join("runs.csv"), &draw_paths, set_e).map_err(other)?;
            Ok(RunOut {
                stats_header: tables::stats_header(fin.stats.runs).iter().map(|h| h.to_string()).collect(),
                stats_rows: tables::stats_rows(&fin.stats, set_e),
                runs_header: tables::runs_header(&draw_paths, set_e),
                runs_rows: records.iter().map(|r| r.to_row(&draw_paths, set_e)).collect(),
                backend: if resolved == Backend::Gpu { "gpu" } else { "cpu" }.to_string(),
                precision: precision.to_string(),
                scenario_toml: s.to_toml(),
            })
        })
    })?;
    let d = PyDict::new(py);
    d.set_item("stats", columns(py, &out.stats_header, &out.stats_rows)?)?;
    let runs_cols = PyDict::new(py);
    for (k, h) in out.runs_header.iter().enumerate() {
        runs_cols.set_item(h, out.runs_rows.iter().map(|r| r[k]).collect::<Vec<f64>>())?;
    }
    d.set_item("runs", runs_cols)?;
    d.set_item("backend", out.backend)?;
    d.set_item("precision", out.precision)?;
    d.set_item("scenario_toml", out.scenario_toml)?;
    Ok(d)
}

/// The full per-step trace of run `run` of a campaign of `scenario_toml` (as `run` returned
/// it) with `seed`, on the backend and precision it ran on: timeseries.csv's columns.
#[pyfunction]
fn run_trace<'py>(
    py: Python<'py>,
    scenario_toml: &str,
    seed: u64,
    run: u32,
    backend: &str,
    precision: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let s = Scenario::from_toml_str(scenario_toml, "the campaign's scenario").map_err(input)?;
    let backend = backend_of(backend)?;
    let precision = precision_of(precision)?;
    let work = attmc::backend::Workload::of(&s, 1, precision);
    let (header, rows) = in_worker(py, false, 1, |_| {
        with_engine(backend, precision, &work, |engine, _| {
            let t = engine.trace(&s, seed, run).map_err(other)?;
            let n_heads = s.star_tracker.heads.len();
            let set = s.estimator_set();
            let rows: Vec<Vec<String>> =
                t.steps.iter().map(|st| trace::row(t.run, st, n_heads, t.precision, set)).collect();
            Ok((trace::header(n_heads, set), rows))
        })
    })?;
    columns(py, &header, &rows)
}

/// `attmc sweep` into `out_dir` (an empty directory); `params` in `--param` syntax
/// (`path=v1,v2,…`, `path=lo:hi:n`, `log:lo:hi:n`). Returns points.csv's columns, the best
/// point per criterion (None: no point qualifies) and the Pareto front, for `estimator`.
#[pyfunction]
#[pyo3(signature = (scenario, json, params, runs, duration_s, seed, estimators, estimator, backend, precision, set, out_dir, progress))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    scenario: &str,
    json: bool,
    params: Vec<String>,
    runs: u32,
    duration_s: Option<f64>,
    seed: u64,
    estimators: Option<String>,
    estimator: &str,
    backend: &str,
    precision: &str,
    set: Vec<String>,
    out_dir: PathBuf,
    progress: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use attmc::sweep::{self as sw, CRITERIA};
    use attmc_reference::bank::NAMES;
    if runs == 0 {
        return Err(PyValueError::new_err("runs: must be at least 1"));
    }
    let mut s = prepare(scenario, json, duration_s, &set, estimators.as_deref())?;
    let swept: Vec<sw::SweptParam> =
        params.iter().map(|t| sw::parse_param(&s, t)).collect::<Result<_, _>>().map_err(input)?;
    for (i, p) in swept.iter().enumerate() {
        if swept[..i].iter().any(|q| q.path == p.path) {
            return Err(PyValueError::new_err(format!("params `{}`: swept twice", p.name)));
        }
    }
    let mut estimators = estimators;
    if estimators.is_none()
        && let Some(list) = sw::smo_study_estimators(&s, &swept)
    {
        s = s.with_estimators(&list).map_err(input)?;
        estimators = Some(list);
    }
    let e = NAMES
        .iter()
        .position(|n| *n == estimator)
        .ok_or_else(|| input(format!("estimator `{estimator}`: expected one of {}", NAMES.join(", "))))?;
    if !s.estimator_set().has(e) {
        return Err(PyValueError::new_err(format!(
            "estimator `{estimator}`: not among the estimators run ({}); add it to estimators",
            s.estimator_set().names().join(",")
        )));
    }
    let backend = backend_of(backend)?;
    let precision = precision_of(precision)?;
    let pts = sw::points(&swept, None, seed).map_err(input)?;
    let plan = sw::Plan::new(s, swept, pts, runs, seed).map_err(input)?;
    let total = plan.points.len() as u64 * u64::from(runs);
    let work = attmc::backend::Workload::of(&plan.base, total, precision);
    let (header, rows, best, pareto) = in_worker(py, progress, total, |done| {
        with_engine(backend, precision, &work, |engine, _| {
            let set_e = plan.base.estimator_set();
            let mut out =
                plan.run(engine, &out_dir, |d| done.store(u64::from(d), Ordering::Relaxed)).map_err(other)?;
            out.overrides = overrides(&set, estimators.as_deref());
            let rank = out.write(&out_dir, e, Default::default()).map_err(other)?;
            // points.csv's columns.
            let mut header = vec!["point".to_string()];
            header.extend(out.names());
            for n in set_e.names() {
                header.extend(CRITERIA.iter().map(|c| format!("{n}_{c}")));
            }
            header.push(format!("pareto_{estimator}"));
            let rows: Vec<Vec<f64>> = out
                .results
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let mut row = vec![i as f64];
                    row.extend(&r.values);
                    for k in set_e.indices() {
                        row.extend(r.criteria(k));
                    }
                    row.push(f64::from(u8::from(rank.pareto.contains(&i))));
                    row
                })
                .collect();
            Ok((header, rows, rank.best, rank.pareto))
        })
    })?;
    let points = PyDict::new(py);
    for (k, h) in header.iter().enumerate() {
        points.set_item(h, rows.iter().map(|r| r[k]).collect::<Vec<f64>>())?;
    }
    let d = PyDict::new(py);
    d.set_item("points", points)?;
    let best_d = PyDict::new(py);
    for (c, b) in CRITERIA.iter().zip(best) {
        best_d.set_item(*c, b)?;
    }
    d.set_item("best", best_d)?;
    d.set_item("pareto", pareto)?;
    Ok(d)
}

/// The extension module.
#[pymodule]
fn _attmc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(check_json, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_trace, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add("GIT_REVISION", attmc::output::GIT_REVISION)?;
    // `attmc validate`'s f32 tolerance on attitude-error statistics (GPU against the reference).
    m.add("ATT_REL_F32", attmc::validate::ATT_REL_F32)?;
    Ok(())
}
