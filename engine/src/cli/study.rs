//! `attmc validate`, `attmc replay` and `attmc sweep`.

use super::args::{ReplayArgs, SweepArgs, ValidateArgs};
use super::{CliError, Progress, input_err, io_err, load_scenario, prepare_out_dir};
use crate::backend::{Backend, Workload};
use crate::campaign::Campaign;
use crate::output::{self, AtomicFile};

pub(super) fn validate(a: ValidateArgs) -> Result<(), CliError> {
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let scenario = load_scenario(&a.scenario, Some(a.duration), &a.set, a.estimators.as_deref())?;
    for r in 0..a.runs {
        scenario.instance(a.seed, r)?;
    }
    let precision = a.precision.precision();
    let resolved = super::resolve(Backend::Gpu, &Workload::of(&scenario, u64::from(a.runs), precision))?;
    let mut c = Campaign::new(scenario, a.runs);
    c.seed = a.seed;
    c.precision = precision;
    let gpu = crate::backend::engine(Backend::Gpu, precision, c.gpu_options, resolved.gpu.as_ref())?;
    eprintln!(
        "attmc validate: {} — {} run(s) of {} s, seed {}: {} vs the f64 reference",
        c.scenario.name,
        a.runs,
        c.scenario.duration_s,
        a.seed,
        gpu.describe()
    );
    let v = crate::validate::validate(&c, gpu.as_ref())?;
    let (g, r, rows) = (&v.gpu, &v.reference, &v.rows);
    println!(
        "{:<7} {:<19} {:>12} {:>12} {:>10} {:>7}  result",
        "est", "metric", "mean rel", "std rel", "tolerance", "counts"
    );
    for row in rows {
        println!(
            "{:<7} {:<19} {:>12.3e} {:>12.3e} {:>10.1e} {:>7}  {}",
            row.estimator,
            row.metric,
            row.mean_rel,
            row.std_rel,
            row.tolerance,
            if row.counts_equal { "equal" } else { "DIFFER" },
            if row.ok() { "ok" } else { "FAIL" }
        );
    }
    let slots: Vec<usize> = c.scenario.estimator_set().slots().collect();
    let names: Vec<&str> = slots.iter().map(|&e| attmc_reference::bank::SLOT_NAMES[e]).collect();
    let pick = |x: &[u64]| slots.iter().map(|&e| x[e]).collect::<Vec<_>>();
    println!(
        "diverged runs per estimator ({}): GPU {:?}, reference {:?}",
        names.join(", "),
        pick(&g.stats.excluded),
        pick(&r.stats.excluded)
    );
    if v.ok() {
        println!("attmc validate: PASS");
        Ok(())
    } else {
        Err(CliError::Other(anyhow::anyhow!(
            "attmc validate: FAIL (GPU and reference disagree beyond tolerance)"
        )))
    }
}

pub(super) fn replay(a: ReplayArgs) -> Result<(), CliError> {
    let path = a.dir.join(crate::campaign::CAMPAIGN_FILE);
    if !path.exists() {
        return Err(CliError::Input(format!(
            "replay: {} is not a finished attmc campaign directory (no {})",
            a.dir.display(),
            crate::campaign::CAMPAIGN_FILE
        )));
    }
    let st = crate::campaign::read_state(&path).map_err(input_err)?;
    let campaign_scenario = st.identity.scenario()?;
    let scenario = match &a.estimators {
        Some(list) => {
            let s = campaign_scenario.with_estimators(list)?;
            let (ran, asked) = (campaign_scenario.estimator_set(), s.estimator_set());
            if let Some(e) = asked.indices().find(|&e| !ran.has(e)) {
                return Err(CliError::Input(format!(
                    "replay: --estimators {list}: the campaign did not run {} (it ran {})",
                    attmc_reference::bank::NAMES[e],
                    ran.names().join(",")
                )));
            }
            s
        }
        None => campaign_scenario.clone(),
    };
    let range = st.identity.shard_range(st.shard);
    if !range.contains(&a.run) {
        return Err(CliError::Input(format!(
            "replay: --run {} is not in this directory's runs {}..{}",
            a.run, range.start, range.end
        )));
    }
    let records = output::read_runs(
        &a.dir.join("runs.csv"),
        &scenario.dispersed_paths(),
        campaign_scenario.estimator_set(),
    )
    .map_err(CliError::Input)?;
    let recorded = records
        .iter()
        .find(|r| r.run == a.run)
        .ok_or_else(|| CliError::Input(format!("replay: run {} is not in runs.csv", a.run)))?;
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("replay").join(format!("run-{}.csv", a.run)));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        prepare_out_dir(parent)?;
    }
    let (p, _) = scenario.instance(st.identity.seed, a.run)?;
    let set = crate::campaign::settings(&scenario);
    let mut f = AtomicFile::create(&out).map_err(io_err(&out))?;
    let n_heads = scenario.star_tracker.heads.len();
    let f64_trace = attmc_shaders::Precision::F64;
    let mut att_errs: Vec<[Option<f64>; 4]> = Vec::with_capacity(set.steps as usize);
    let replayed = {
        let mut w = csv::Writer::from_writer(f.writer());
        w.write_record(crate::output::trace::header(n_heads, set.estimators)).map_err(anyhow::Error::from)?;
        let mut err = None;
        let o = attmc_reference::run::simulate_traced(&p, st.identity.seed, a.run, &set, |v| {
            let step = crate::output::trace::TraceStep::from_view(&p, v);
            att_errs.push(std::array::from_fn(|e| step.att_err_arcsec(e)));
            if err.is_none() {
                err = w
                    .write_record(crate::output::trace::row(a.run, &step, n_heads, f64_trace, set.estimators))
                    .err();
            }
        });
        if let Some(e) = err {
            return Err(CliError::Other(e.into()));
        }
        w.flush().map_err(anyhow::Error::from)?;
        o
    };
    f.commit().map_err(io_err(&out))?;
    println!(
        "attmc replay: run {} of {} (seed {}), recorded on {} ({}), replayed on the f64 reference",
        a.run, scenario.name, st.identity.seed, st.device, st.identity.precision
    );
    println!("{:<7} {:<22} {:>16} {:>16} {:>12}", "est", "summary", "recorded", "replayed", "rel diff");
    for e in set.estimators.slots() {
        let name = attmc_reference::bank::SLOT_NAMES[e];
        let (g, r) = (&recorded.summary[e], &replayed.summary[e]);
        for (what, x, y) in [
            ("att_rms_arcsec", g.att_rms_arcsec, r.att_rms_arcsec),
            ("att_max_arcsec", g.att_max_arcsec, r.att_max_arcsec),
            ("convergence_s", g.convergence_s, r.convergence_s),
            ("chatter_arcsec", g.chatter_arcsec, r.chatter_arcsec),
            ("diverged", f64::from(u8::from(g.diverged)), f64::from(u8::from(r.diverged))),
        ] {
            let rel =
                if x == y || (x.is_nan() && y.is_nan()) { 0.0 } else { (x - y).abs() / x.abs().max(y.abs()) };
            println!("{name:<7} {what:<22} {x:>16.6e} {y:>16.6e} {rel:>12.2e}");
        }
    }
    println!("trace: {} ({} steps)", out.display(), set.steps);
    // The campaign's own trace of this run, when it made one: how far its attitude errors are
    // from the replay's, step by step.
    let recorded = a.dir.join("timeseries.csv");
    if recorded.exists() {
        match crate::output::trace::att_err_gap(&recorded, a.run, &att_errs) {
            Ok(Some(gap)) => {
                let per: Vec<String> = set
                    .estimators
                    .indices()
                    .map(|e| format!("{} {:.2e}", attmc_reference::bank::NAMES[e], gap[e]))
                    .collect();
                println!(
                    "recorded trace (timeseries.csv, {} on {}) vs replayed: largest |Δ att err| per step, arcsec: {}",
                    st.identity.precision,
                    st.device,
                    per.join(", ")
                );
            }
            Ok(None) => {}
            Err(e) => eprintln!("attmc replay: cannot compare with the recorded trace: {e}"),
        }
    }
    Ok(())
}

pub(super) fn sweep(a: SweepArgs) -> Result<(), CliError> {
    use crate::sweep::{self as sw, CRITERIA};
    let formats = crate::output::parquet::Formats::parse(&a.format).map_err(CliError::Input)?;
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let mut scenario = load_scenario(&a.scenario, a.duration, &a.set, a.estimators.as_deref())?;
    let params: Vec<sw::SweptParam> = a
        .params
        .iter()
        .map(|t| sw::parse_param(&scenario, t))
        .collect::<Result<_, _>>()
        .map_err(CliError::Input)?;
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.path == p.path) {
            return Err(CliError::Input(format!("--param `{}`: swept twice", p.name)));
        }
    }
    let mut estimators = a.estimators.clone();
    if estimators.is_none()
        && let Some(list) = sw::smo_study_estimators(&scenario, &params)
    {
        scenario = scenario.with_estimators(&list)?;
        estimators = Some(list);
    }
    let e = a.estimator.index();
    if !scenario.estimator_set().has(e) {
        return Err(CliError::Input(format!(
            "--estimator {}: not among the estimators run ({}); add it to --estimators",
            attmc_reference::bank::NAMES[e],
            scenario.estimator_set().names().join(",")
        )));
    }
    let pts = sw::points(&params, a.lhs, a.seed).map_err(CliError::Input)?;
    // Every point's scenario and its first run's draws must be valid before any work starts.
    let plan = sw::Plan::new(scenario, params, pts, a.runs, a.seed)?;
    let _lock = super::claim_out_dir(&a.out, a.force, |_| false)?;
    let instance_runs = u64::from(plan.runs) * plan.points.len() as u64;
    let resolved =
        super::resolve(a.backend, &Workload::of(&plan.base, instance_runs, a.precision.precision()))?;
    let engine = crate::backend::engine(
        resolved.backend,
        a.precision.precision(),
        Default::default(),
        resolved.gpu.as_ref(),
    )?;
    if !a.quiet {
        let how = engine.describe();
        eprintln!(
            "attmc sweep: {} — {} point(s) × {} run(s) of {} s, seed {}, {how}",
            plan.base.name,
            plan.points.len(),
            a.runs,
            plan.base.duration_s,
            a.seed
        );
    }
    let total = plan.points.len() as u64 * u64::from(a.runs);
    let mut progress = Progress::new(total, 0, plan.base.timing().steps, a.quiet);
    let mut out = plan.run(engine.as_ref(), &a.out, |d| progress.set(u64::from(d)))?;
    out.overrides = crate::campaign::overrides(&a.set, estimators.as_deref());
    progress.finish();
    let rank = out.write(&a.out, e, formats).map_err(CliError::Other)?;
    if !a.quiet {
        eprintln!("  best {} point by criterion:", attmc_reference::bank::NAMES[e]);
        for (c, crit) in CRITERIA.iter().enumerate() {
            match rank.best[c] {
                Some(b) => eprintln!(
                    "    {crit:<22} point {b:>3}: {} ({:.4})",
                    out.describe(b),
                    out.results[b].criteria(e)[c]
                ),
                None => eprintln!("    {crit:<22} {}", sw::no_best_reason(c)),
            }
        }
        eprintln!("  Pareto front: points {:?}", rank.pareto);
        eprintln!("attmc: wrote {} in {}", rank.manifest.files.join(", "), a.out.display());
    }
    Ok(())
}
