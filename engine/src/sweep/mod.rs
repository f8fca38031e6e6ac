//! Parameter sweeps: a grid or a Latin hypercube over scenario parameters given by path. Every
//! point × its runs goes into one campaign (per-instance parameters; point p's run m uses run
//! m's random streams, so the points are compared on common random numbers), and each point
//! gets the figures a gain study ranks by: steady-state error mean and p95 over runs,
//! convergence time, chattering and divergence rate; the best point by each and the Pareto
//! front over all five.

mod write;

use crate::backend::Engine;
use crate::campaign::{EnsembleStats, Headline, Instance, RunRecord, headline};
use crate::scenario::{ParamPath, Scenario, ScenarioError};
use attmc_reference::bank::EstimatorSet;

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

/// Most points of one sweep: each holds its statistics at every logged time (about 1 MB for
/// an hour logged each second) and its runs' records in memory until the sweep is written.
pub const MAX_SWEEP_POINTS: u64 = 100_000;
/// Most runs (points × runs per point) of one sweep, whose instances and records are held in
/// memory together until it is written: a run's record alone is about 2.75 kB, so 4·10^6 runs
/// take some 11 GB; a larger study is a campaign per point (`attmc run --set`, sharded).
pub const MAX_SWEEP_RUNS: u64 = 4_000_000;

/// Points of the grid or the hypercube, counted without building them (saturating).
pub fn point_count(params: &[SweptParam], lhs: Option<u32>) -> Result<u64, String> {
    Ok(match lhs {
        Some(n) => u64::from(n),
        None => params.iter().fold(1u64, |c, p| c.saturating_mul(p.axis.n_values().max(1) as u64)),
    })
}

/// The points: the grid (first parameter slowest) or, with `lhs = Some(n)`, a Latin hypercube
/// of n points over the ranges (one point per stratum of every parameter), drawn from the
/// campaign seed's Philox stream `STREAM_SWEEP_LHS` through rand (shuffle, uniform).
pub fn points(params: &[SweptParam], lhs: Option<u32>, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    let count = point_count(params, lhs)?;
    if count > MAX_SWEEP_POINTS {
        return Err(format!(
            "the sweep has {count} points, more than the {MAX_SWEEP_POINTS} a sweep holds in memory \
             (every point's statistics and runs); sweep fewer values, or split the sweep"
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

/// A sweep ready to run: every point's scenario built and validated and every instance drawn,
/// before any work starts. Point p's run m (group p) has run index m.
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
    instances: Vec<Instance>,
}

impl Plan {
    /// Build every point's scenario and draw every instance (errors name the field and point).
    pub fn new(
        base: Scenario,
        params: Vec<SweptParam>,
        points: Vec<Vec<f64>>,
        runs: u32,
        seed: u64,
    ) -> Result<Plan, ScenarioError> {
        let mut instances = Vec::with_capacity(points.len() * runs as usize);
        for (g, pt) in points.iter().enumerate() {
            let mut s = base.clone();
            for (p, v) in params.iter().zip(pt) {
                s = s.with_param(&p.path, *v)?;
            }
            for m in 0..runs {
                let (params, draws) = s.instance(seed, m)?;
                instances.push(Instance { run: m, group: g, params, draws });
            }
        }
        Ok(Plan { base, params, points, runs, seed, instances })
    }

    /// Run every point × its runs in one campaign on `engine`.
    pub fn run(
        self,
        engine: &dyn Engine,
        mut progress: impl FnMut(u32),
    ) -> Result<SweepOutput, crate::campaign::CampaignError> {
        let Plan { base, params, points, runs, seed, instances } = self;
        let started = jiff::Timestamp::now().to_string();
        let t0 = std::time::Instant::now();
        let (stats, records) = engine.run(&base, seed, instances, points.len(), &mut progress)?;
        let results = results(&points, &records, runs, base.estimator_set());
        Ok(SweepOutput {
            plan: Plan { base, params, points, runs, seed, instances: Vec::new() },
            stats,
            records,
            results,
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

/// Per-point figures from the sweep's records (in instance order, `runs` per point).
pub fn results(pts: &[Vec<f64>], records: &[RunRecord], runs: u32, set: EstimatorSet) -> Vec<PointResult> {
    pts.iter()
        .zip(records.chunks(runs as usize))
        .map(|(v, recs)| PointResult { values: v.clone(), headline: headline(recs, set) })
        .collect()
}

/// Index of the best point by criterion `c` for estimator `e` (first of equals).
pub fn best(res: &[PointResult], e: usize, c: usize) -> usize {
    let mut b = 0;
    for (i, r) in res.iter().enumerate() {
        if r.criteria(e)[c] < res[b].criteria(e)[c] {
            b = i;
        }
    }
    b
}

/// The points no other point dominates (≤ in every criterion, < in one), for estimator `e`.
pub fn pareto(res: &[PointResult], e: usize) -> Vec<usize> {
    let c: Vec<[f64; 5]> = res.iter().map(|r| r.criteria(e)).collect();
    (0..res.len())
        .filter(|&i| {
            !(0..res.len()).any(|j| {
                j != i
                    && c[j].iter().zip(&c[i]).all(|(a, b)| a <= b)
                    && c[j].iter().zip(&c[i]).any(|(a, b)| a < b)
            })
        })
        .collect()
}

/// Everything a sweep produced.
pub struct SweepOutput {
    /// What was swept (its instances spent).
    pub plan: Plan,
    /// Statistics per point.
    pub stats: Vec<EnsembleStats>,
    /// Records in point order.
    pub records: Vec<RunRecord>,
    /// Per-point figures.
    pub results: Vec<PointResult>,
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

/// The best points and the Pareto front of a written sweep, for the caller to print.
pub struct Ranking {
    /// The manifest written.
    pub manifest: crate::output::Manifest,
    /// Best point by each of [`CRITERIA`].
    pub best: Vec<usize>,
    /// The Pareto front.
    pub pareto: Vec<usize>,
}
