//! Parameter sweeps: a grid or a Latin hypercube over scenario parameters given by path. Every
//! point × its runs goes into one campaign (per-instance parameters; point p's run m uses run
//! m's random streams, so the points are compared on common random numbers), and each point
//! gets the figures a gain study ranks by: steady-state error mean and p95 over runs,
//! convergence time, chattering and divergence rate; the best point by each and the Pareto
//! front over all five.

mod write;

use crate::backend::Engine;
use crate::campaign::{EnsembleStats, Headline, Instance};
use crate::scenario::{ParamPath, Scenario, ScenarioError};
use std::path::Path;

/// How one swept parameter takes its values.
#[derive(Clone, Debug, PartialEq)]
pub enum Axis {
    /// These values (a grid axis).
    Values(Vec<f64>),
    /// A range [lo, hi] (a Latin-hypercube dimension; a grid needs a count of values).
    Range(f64, f64),
    /// `LO:HI:N`: N values from lo to hi (a grid axis).
    Steps(f64, f64, usize),
}

impl Axis {
    /// A grid axis's values (`None` for a range).
    pub fn values(&self) -> Option<Vec<f64>> {
        match self {
            Axis::Values(v) => Some(v.clone()),
            Axis::Steps(lo, _, 1) => Some(vec![*lo]),
            Axis::Steps(lo, hi, n) => {
                Some((0..*n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect())
            }
            Axis::Range(..) => None,
        }
    }

    /// Values on a grid axis (0 for a range).
    pub fn n_values(&self) -> usize {
        match self {
            Axis::Values(v) => v.len(),
            Axis::Steps(.., n) => *n,
            Axis::Range(..) => 0,
        }
    }
}

/// One swept parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct SweptParam {
    /// The path as the user wrote it.
    pub name: String,
    /// The resolved field.
    pub path: ParamPath,
    /// Its values.
    pub axis: Axis,
}

fn number(text: &str, what: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("{what}: `{}` is not a number", text.trim()))?;
    if v.is_finite() { Ok(v) } else { Err(format!("{what}: `{}` is not finite", text.trim())) }
}

/// Parse `PATH=LO:HI:N`, `PATH=LO:HI` or `PATH=V1,V2,...` against a scenario.
pub fn parse_param(scenario: &Scenario, text: &str) -> Result<SweptParam, String> {
    let what = format!("--param `{text}`");
    let (name, spec) = text
        .split_once('=')
        .ok_or_else(|| format!("{what}: expected PATH=LO:HI:N, PATH=LO:HI or PATH=V1,V2,..."))?;
    let path = scenario.resolve_param(name).map_err(|e| format!("{what}: {e}"))?;
    let axis = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        match parts.as_slice() {
            [lo, hi] => Axis::Range(number(lo, &what)?, number(hi, &what)?),
            [lo, hi, n] => {
                let (lo, hi) = (number(lo, &what)?, number(hi, &what)?);
                let n: usize =
                    n.trim().parse().map_err(|_| format!("{what}: `{n}` is not a count of values"))?;
                if n == 0 {
                    return Err(format!("{what}: the count of values must be at least 1"));
                }
                Axis::Steps(lo, hi, n)
            }
            _ => return Err(format!("{what}: expected LO:HI:N or LO:HI")),
        }
    } else {
        let v: Vec<f64> = spec.split(',').map(|x| number(x, &what)).collect::<Result<_, _>>()?;
        if v.is_empty() {
            return Err(format!("{what}: no values"));
        }
        Axis::Values(v)
    };
    if let Axis::Range(lo, hi) = axis
        && lo > hi
    {
        return Err(format!("{what}: LO {lo} exceeds HI {hi}"));
    }
    Ok(SweptParam { name: name.trim().to_string(), path, axis })
}

/// Most points of one sweep: the Pareto front compares every pair of points (10^8 pairs at
/// this size, a few seconds) and the report plots every point. A sweep's runs stream, so its
/// runs per point are not limited.
pub const MAX_SWEEP_POINTS: u64 = 10_000;

/// The estimators a sweep of `params` over `scenario` runs when none are given: a study of
/// the SMO's gains alone, on a scenario running all four, runs the SMO alone (and the estimator
/// in the loop, if another); `None`: the scenario's own.
pub fn smo_study_estimators(scenario: &Scenario, params: &[SweptParam]) -> Option<String> {
    let smo_only = params.iter().all(|p| p.path.field.starts_with("estimators.smo."));
    if scenario.estimator_set() != attmc_reference::bank::EstimatorSet::ALL || !smo_only {
        return None;
    }
    let mut list = vec!["smo"];
    if let Some(f) = scenario.control.feedback.estimator() {
        list.push(attmc_reference::bank::NAMES[f.index()]);
    }
    Some(list.join(","))
}

/// Points of the grid or the hypercube, counted without building them (saturating).
pub fn point_count(params: &[SweptParam], lhs: Option<u32>) -> u64 {
    match lhs {
        Some(n) => u64::from(n),
        None => params.iter().fold(1u64, |c, p| c.saturating_mul(p.axis.n_values().max(1) as u64)),
    }
}

/// The points: the grid (first parameter slowest) or, with `lhs = Some(n)`, a Latin hypercube
/// of n points over the ranges (one point per stratum of every parameter), drawn from the
/// campaign seed's Philox stream `STREAM_SWEEP_LHS` through rand (shuffle, uniform).
pub fn points(params: &[SweptParam], lhs: Option<u32>, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    let count = point_count(params, lhs);
    if count > MAX_SWEEP_POINTS {
        return Err(format!(
            "the sweep has {count} points, more than the {MAX_SWEEP_POINTS} a sweep ranks and plots; \
             sweep fewer values, or split the sweep"
        ));
    }
    match lhs {
        None => {
            let mut pts: Vec<Vec<f64>> = vec![vec![]];
            for p in params {
                let Some(vals) = p.axis.values() else {
                    let Axis::Range(lo, hi) = p.axis else { unreachable!("a range has no values") };
                    return Err(format!(
                        "--param `{}`: LO:HI without N is a Latin-hypercube range; give N for a grid ({lo}:{hi}:N) or use --lhs",
                        p.name
                    ));
                };
                pts = pts
                    .into_iter()
                    .flat_map(|pt| vals.iter().map(move |v| [pt.clone(), vec![*v]].concat()))
                    .collect();
            }
            Ok(pts)
        }
        Some(0) => Err("--lhs: at least 1 point".into()),
        Some(n) => {
            let n = n as usize;
            use rand::RngExt;
            use rand::seq::SliceRandom;
            let mut rng = attmc_reference::rng::PhiloxRng::new(
                seed,
                0,
                attmc_reference::constants::STREAM_SWEEP_LHS,
                0,
            );
            let mut cols = Vec::new();
            for p in params {
                let (lo, hi) = match &p.axis {
                    Axis::Range(lo, hi) => (*lo, *hi),
                    Axis::Values(v) if v.len() == 1 => (v[0], v[0]),
                    _ => {
                        return Err(format!(
                            "--param `{}`: with --lhs a parameter takes a range LO:HI (or one fixed value); \
                             LO:HI:N and V1,V2,... are grid axes, which a Latin hypercube does not use",
                            p.name
                        ));
                    }
                };
                let mut strata: Vec<usize> = (0..n).collect();
                strata.shuffle(&mut rng);
                cols.push(
                    strata
                        .into_iter()
                        .map(|k| lo + (hi - lo) * (k as f64 + rng.random::<f64>()) / n as f64)
                        .collect::<Vec<_>>(),
                );
            }
            Ok((0..n).map(|i| cols.iter().map(|c| c[i]).collect()).collect())
        }
    }
}

/// A sweep ready to run: every point's scenario built and validated and its first run drawn
/// before any work starts. Point p's run m (group p) has run index m. It runs in blocks of
/// instances; each block's runs.csv rows are written at once and each point's stats.csv rows
/// when its runs are done, so the memory a sweep needs grows with neither its runs nor its
/// points (but for each point's headline figures, a few hundred bytes).
pub struct Plan {
    /// The scenario the points edit.
    pub base: Scenario,
    /// The swept parameters.
    pub params: Vec<SweptParam>,
    /// Parameter values per point.
    pub points: Vec<Vec<f64>>,
    /// Runs per point.
    pub runs: u32,
    /// Campaign seed.
    pub seed: u64,
    /// Instances per block of work; `None`: a run's checkpoint block on the engine's backend
    /// (`campaign::default_block_runs`: about 10 s of work on the CPU, a GPU batch).
    pub block: Option<u64>,
}

fn io_err(p: &Path) -> impl Fn(std::io::Error) -> crate::campaign::CampaignError + '_ {
    move |e| crate::campaign::CampaignError::Io(format!("{}: {e}", p.display()))
}

fn csv_err(p: &Path) -> impl Fn(csv::Error) -> crate::campaign::CampaignError + '_ {
    move |e| crate::campaign::CampaignError::Io(format!("{}: {e}", p.display()))
}

impl Plan {
    /// Build and check every point's scenario and its first run's draws (errors name the field
    /// and the point); the other runs are drawn, and so checked, with their block.
    pub fn new(
        base: Scenario,
        params: Vec<SweptParam>,
        points: Vec<Vec<f64>>,
        runs: u32,
        seed: u64,
    ) -> Result<Plan, ScenarioError> {
        let plan = Plan { base, params, points, runs, seed, block: None };
        for p in 0..plan.points.len() {
            plan.point_scenario(p)?.instance(seed, 0)?;
        }
        Ok(plan)
    }

    /// Point p's scenario.
    fn point_scenario(&self, p: usize) -> Result<Scenario, ScenarioError> {
        let mut s = self.base.clone();
        for (param, v) in self.params.iter().zip(&self.points[p]) {
            s = s.with_param(&param.path, *v)?;
        }
        Ok(s)
    }

    /// Run every point × its runs on `engine`, in blocks of `block` instances, their
    /// runs.csv rows and (once a point's runs are done) its stats.csv rows written to files in
    /// `scratch`, which [`SweepOutput::write`] moves into place; on an error (an interruption
    /// included) they are removed.
    pub fn run(
        self,
        engine: &dyn Engine,
        scratch: &Path,
        progress: impl FnMut(u32),
    ) -> Result<SweepOutput, crate::campaign::CampaignError> {
        // Names of this process and this sweep (a process may run several).
        static SWEEPS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let tag =
            format!("{}.{}", std::process::id(), SWEEPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
        let stats_file = scratch.join(format!(".sweep-stats.csv.{tag}"));
        let runs_file = scratch.join(format!(".sweep-runs.csv.{tag}"));
        let out = self.run_into(engine, &stats_file, &runs_file, progress);
        if out.is_err() {
            let _ = std::fs::remove_file(&stats_file);
            let _ = std::fs::remove_file(&runs_file);
        }
        out
    }

    fn run_into(
        self,
        engine: &dyn Engine,
        stats_file: &Path,
        runs_file: &Path,
        mut progress: impl FnMut(u32),
    ) -> Result<SweepOutput, crate::campaign::CampaignError> {
        use crate::campaign::HeadlineAcc;
        use crate::output;
        let started = jiff::Timestamp::now().to_string();
        let t0 = std::time::Instant::now();
        let set = self.base.estimator_set();
        let names: Vec<String> = self.params.iter().map(|p| p.path.to_string()).collect();
        let draw_paths = self.base.dispersed_paths();
        let (stats_file, runs_file) = (stats_file.to_path_buf(), runs_file.to_path_buf());
        let mut stats_w = csv::Writer::from_path(&stats_file).map_err(csv_err(&stats_file))?;
        stats_w
            .write_record(
                std::iter::once("point")
                    .chain(output::tables::stats_header(u64::from(self.runs)).iter().copied()),
            )
            .map_err(csv_err(&stats_file))?;
        let mut runs_w = csv::Writer::from_path(&runs_file).map_err(csv_err(&runs_file))?;
        let mut h = vec!["point".to_string()];
        h.extend(names.iter().cloned());
        h.extend(output::runs_header(&draw_paths, set));
        runs_w.write_record(&h).map_err(csv_err(&runs_file))?;
        let total = self.points.len() as u64 * u64::from(self.runs);
        let times = crate::campaign::log_times(&self.base, &crate::campaign::settings(&self.base));
        // The points in progress: statistics and headline so far (at most a block's worth).
        let mut open: std::collections::BTreeMap<usize, (EnsembleStats, HeadlineAcc)> = Default::default();
        let mut results = Vec::with_capacity(self.points.len());
        let mut cached: Option<(usize, Scenario)> = None;
        let block = self.block.unwrap_or_else(|| {
            u64::from(crate::campaign::default_block_runs(engine.backend(), self.base.timing().steps))
        });
        let block = block.max(1);
        let mut k0 = 0u64;
        while k0 < total {
            let k1 = (k0 + block).min(total);
            let p0 = (k0 / u64::from(self.runs)) as usize;
            let mut instances = Vec::with_capacity((k1 - k0) as usize);
            for k in k0..k1 {
                let (p, m) = ((k / u64::from(self.runs)) as usize, (k % u64::from(self.runs)) as u32);
                if cached.as_ref().is_none_or(|(c, _)| *c != p) {
                    cached = Some((p, self.point_scenario(p)?));
                }
                let (params, draws) = cached.as_ref().expect("just set").1.instance(self.seed, m)?;
                instances.push(Instance { run: m, group: p - p0, params, draws });
            }
            let groups = instances.last().map_or(0, |i| i.group + 1);
            let (stats, records) = engine.run(&self.base, self.seed, instances, groups, &mut |d| {
                progress((k0 + u64::from(d)).min(u64::from(u32::MAX)) as u32)
            })?;
            for (g, st) in stats.into_iter().enumerate() {
                let e = open
                    .entry(p0 + g)
                    .or_insert_with(|| (EnsembleStats::new(times.clone()), HeadlineAcc::new(set)));
                e.0.merge(&st);
            }
            for (i, r) in records.iter().enumerate() {
                let p = ((k0 + i as u64) / u64::from(self.runs)) as usize;
                open.get_mut(&p).expect("opened above").1.add(r);
                let mut row = vec![p.to_string()];
                row.extend(self.points[p].iter().map(|v| format!("{v:e}")));
                row.extend(output::runs_row(r, &draw_paths, set));
                runs_w.write_record(&row).map_err(csv_err(&runs_file))?;
            }
            // Points whose every run is done.
            let done_below = (k1 / u64::from(self.runs)) as usize;
            while let Some(entry) = open.first_entry() {
                if *entry.key() >= done_below {
                    break;
                }
                let (p, (st, acc)) = entry.remove_entry();
                for row in output::tables::stats_rows(&st, set) {
                    stats_w
                        .write_record(std::iter::once(p.to_string()).chain(row))
                        .map_err(csv_err(&stats_file))?;
                }
                results.push(PointResult { values: self.points[p].clone(), headline: acc.finish() });
            }
            k0 = k1;
        }
        for (w, path) in [(stats_w, &stats_file), (runs_w, &runs_file)] {
            let f = w.into_inner().map_err(|e| io_err(path)(e.into_error()))?;
            f.sync_all().map_err(io_err(path))?;
        }
        Ok(SweepOutput {
            plan: self,
            results,
            n_runs: total,
            stats_file,
            runs_file,
            backend: engine.backend().to_string(),
            device: engine.device(),
            precision: engine.precision().to_string(),
            started,
            compute_s: t0.elapsed().as_secs_f64(),
            overrides: Vec::new(),
        })
    }
}

/// The ranking criteria, all minimised.
pub const CRITERIA: [&str; 5] = [
    "att_rms_mean_arcsec",
    "att_rms_p95_arcsec",
    "convergence_median_s",
    "chatter_mean_arcsec",
    "divergence_rate",
];

/// One point's figures per estimator.
#[derive(Clone, Debug)]
pub struct PointResult {
    /// Parameter values.
    pub values: Vec<f64>,
    /// Headline figures per estimator over the point's runs.
    pub headline: Vec<Headline>,
}

impl PointResult {
    /// The criteria of estimator `e` (NaN as +∞: a point that never converged or whose runs
    /// all diverged ranks last).
    pub fn criteria(&self, e: usize) -> [f64; 5] {
        let name = attmc_reference::bank::SLOT_NAMES[e];
        let Some(h) = self.headline.iter().find(|h| h.estimator == name) else {
            return [f64::INFINITY; 5];
        };
        let inf = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
        [
            inf(h.att_rms_mean_arcsec),
            inf(h.att_rms_p95_arcsec),
            inf(h.convergence_median_s),
            inf(h.chatter_mean_arcsec),
            h.diverged as f64 / h.runs.max(1) as f64,
        ]
    }
}

/// Whether a point with these criteria takes part in the ranking: some run did not diverge
/// (divergence rate below 1) and some figure is finite (an estimator not run has none).
fn ranked(c: &[f64; 5]) -> bool {
    c[4] < 1.0 && c[..4].iter().any(|v| v.is_finite())
}

/// What an infinite value of criterion `c` means, for plots and tables.
pub fn inf_meaning(c: usize) -> &'static str {
    if CRITERIA[c] == "convergence_median_s" { "under half the runs converged" } else { "every run diverged" }
}

/// Why criterion `c` has no best point ([`best`] is `None`).
pub fn no_best_reason(c: usize) -> &'static str {
    if CRITERIA[c] == "convergence_median_s" {
        "none (no point converged in half its runs)"
    } else {
        "none (every run of every point diverged)"
    }
}

/// Index of the best point by criterion `c` for estimator `e` (first of equals): the least
/// finite value among the points with a run that did not diverge, so an infinite value or a
/// point whose runs all diverged is never best; `None` when no point has such a value.
pub fn best(res: &[PointResult], e: usize, c: usize) -> Option<usize> {
    let mut b: Option<(usize, f64)> = None;
    for (i, r) in res.iter().enumerate() {
        let v = r.criteria(e);
        if v[c].is_finite() && ranked(&v) && b.is_none_or(|(_, bv)| v[c] < bv) {
            b = Some((i, v[c]));
        }
    }
    b.map(|(i, _)| i)
}

/// The points no other point dominates (≤ in every criterion, < in one), for estimator `e`,
/// among the points with a run that did not diverge and a finite figure (among all points when
/// none has), so a point that only diverged is on the front only when every point did.
pub fn pareto(res: &[PointResult], e: usize) -> Vec<usize> {
    let c: Vec<[f64; 5]> = res.iter().map(|r| r.criteria(e)).collect();
    let pool: Vec<usize> = if c.iter().any(ranked) {
        (0..res.len()).filter(|&i| ranked(&c[i])).collect()
    } else {
        (0..res.len()).collect()
    };
    pool.iter()
        .copied()
        .filter(|&i| {
            !pool.iter().any(|&j| {
                j != i
                    && c[j].iter().zip(&c[i]).all(|(a, b)| a <= b)
                    && c[j].iter().zip(&c[i]).any(|(a, b)| a < b)
            })
        })
        .collect()
}

/// Everything a sweep produced.
pub struct SweepOutput {
    /// What was swept.
    pub plan: Plan,
    /// Per-point figures.
    pub results: Vec<PointResult>,
    /// Runs over all points.
    pub n_runs: u64,
    /// stats.csv (with its point column) as written while the points finished.
    pub stats_file: std::path::PathBuf,
    /// runs.csv (with its point and parameter columns), likewise.
    pub runs_file: std::path::PathBuf,
    /// `gpu` or `cpu`.
    pub backend: String,
    /// Where it ran.
    pub device: String,
    /// Precision.
    pub precision: String,
    /// When it started (RFC 3339).
    pub started: String,
    /// Seconds of computation.
    pub compute_s: f64,
    /// The `--set` overrides the base scenario was made with (recorded in manifest.json).
    pub overrides: Vec<String>,
}

impl Drop for SweepOutput {
    /// The scratch files of a sweep that was never written.
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.stats_file);
        let _ = std::fs::remove_file(&self.runs_file);
    }
}

/// The best points and the Pareto front of a written sweep, for the caller to print.
pub struct Ranking {
    /// The manifest written.
    pub manifest: crate::output::Manifest,
    /// Best point by each of [`CRITERIA`] (`None`: no point has a finite value, see [`best`]).
    pub best: Vec<Option<usize>>,
    /// The Pareto front.
    pub pareto: Vec<usize>,
}

#[cfg(test)]
mod tests {
    use super::{CRITERIA, PointResult, best, pareto};
    use crate::campaign::Headline;
    use attmc_reference::bank::SMO;

    /// A point of 4 SMO runs, `diverged` of them diverged, with these figures (NaN: none).
    fn point(diverged: usize, att: f64, conv: f64, chatter: f64) -> PointResult {
        PointResult {
            values: vec![0.0],
            headline: vec![Headline {
                estimator: "smo",
                runs: 4,
                diverged,
                att_rms_mean_arcsec: att,
                att_rms_p95_arcsec: att * 1.5,
                convergence_median_s: conv,
                not_converged: 0,
                chatter_mean_arcsec: chatter,
                thesis_mis_rms_arcsec: f64::NAN,
                mekf_mis_rms_arcsec: f64::NAN,
            }],
        }
    }

    #[test]
    fn sweep_best_skips_infinite_and_diverged_points() {
        let conv = CRITERIA.iter().position(|c| *c == "convergence_median_s").unwrap();
        let res = vec![
            // Every run diverged, yet a finite chattering figure and the lowest error.
            point(4, 1.0, f64::NAN, 0.1),
            point(0, 30.0, f64::NAN, 5.0),
            point(1, 20.0, 40.0, 3.0),
            point(0, 25.0, 50.0, 2.0),
        ];
        let b: Vec<Option<usize>> = (0..CRITERIA.len()).map(|c| best(&res, SMO, c)).collect();
        assert_eq!(b, [Some(2), Some(2), Some(2), Some(3), Some(1)]);
        // Never converged anywhere but at a point whose runs all diverged: no best.
        let res = vec![point(4, 1.0, 10.0, 0.1), point(0, 30.0, f64::NAN, 5.0)];
        assert_eq!(best(&res, SMO, conv), None);
        assert_eq!(best(&res, SMO, 0), Some(1));
        // Every point diverged in every run: no best by any criterion.
        let res = vec![point(4, f64::NAN, f64::NAN, f64::NAN), point(4, f64::NAN, f64::NAN, f64::NAN)];
        assert!((0..CRITERIA.len()).all(|c| best(&res, SMO, c).is_none()));
        // An estimator not run has no figures.
        assert!((0..CRITERIA.len()).all(|c| best(&res, 0, c).is_none()));
    }

    #[test]
    fn sweep_pareto_leaves_out_diverged_points_unless_all_are() {
        let res = vec![
            point(4, f64::NAN, f64::NAN, 0.1),
            point(0, 30.0, f64::NAN, 5.0),
            point(0, 20.0, 40.0, 3.0),
            point(1, 25.0, 50.0, 2.0),
        ];
        assert_eq!(pareto(&res, SMO), [2, 3]);
        let res = vec![point(4, f64::NAN, f64::NAN, f64::NAN), point(4, f64::NAN, f64::NAN, f64::NAN)];
        assert_eq!(pareto(&res, SMO), [0, 1]);
    }
}
