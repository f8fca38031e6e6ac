//! Parameter sweeps: a grid or a Latin hypercube over scenario parameters given by path. Every
//! point × its runs goes into one campaign (per-instance parameters; point p's run m uses run
//! m's random streams, so the points are compared on common random numbers), and each point
//! gets the figures a gain study ranks by: steady-state error mean and p95 over runs,
//! convergence time, chattering and divergence rate; the best point by each and the Pareto
//! front over all five.

use crate::campaign::{EnsembleStats, Headline, Instance, RunRecord, headline};
use crate::scenario::{ParamPath, Scenario, ScenarioError};
use attmc_reference::bank::NAMES;
use std::path::Path;

/// How one swept parameter takes its values.
#[derive(Clone, Debug, PartialEq)]
pub enum Axis {
    /// These values (a grid axis).
    Values(Vec<f64>),
    /// A range [lo, hi] (a Latin-hypercube dimension; a grid needs a count of values).
    Range(f64, f64),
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
                if n == 1 {
                    Axis::Values(vec![lo])
                } else {
                    Axis::Values((0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect())
                }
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

/// SplitMix64 (Steele, Lea & Flood 2014): the Latin hypercube's permutations and jitter.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The points: the grid (first parameter slowest) or, with `lhs = Some(n)`, a Latin hypercube
/// of n points over the ranges (one point per stratum of every parameter, seeded by `seed`).
pub fn points(params: &[SweptParam], lhs: Option<u32>, seed: u64) -> Result<Vec<Vec<f64>>, String> {
    match lhs {
        None => {
            let mut pts: Vec<Vec<f64>> = vec![vec![]];
            for p in params {
                let vals = match &p.axis {
                    Axis::Values(v) => v.clone(),
                    Axis::Range(lo, hi) => {
                        return Err(format!(
                            "--param `{}`: LO:HI without N is a Latin-hypercube range; give N for a grid ({lo}:{hi}:N) or use --lhs",
                            p.name
                        ));
                    }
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
            let mut rng = SplitMix(seed ^ 0x4c48_535f_7377_6565); // "LHS_swee"
            let mut cols = Vec::new();
            for p in params {
                let (lo, hi) = match &p.axis {
                    Axis::Range(lo, hi) => (*lo, *hi),
                    Axis::Values(v) if v.len() >= 2 => (
                        v.iter().copied().fold(f64::INFINITY, f64::min),
                        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ),
                    Axis::Values(v) => (v[0], v[0]),
                };
                let mut strata: Vec<usize> = (0..n).collect();
                for i in (1..n).rev() {
                    let j = (rng.next() % (i as u64 + 1)) as usize;
                    strata.swap(i, j);
                }
                cols.push(
                    strata
                        .into_iter()
                        .map(|k| lo + (hi - lo) * (k as f64 + rng.uniform()) / n as f64)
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

    /// Run every point × its runs in one campaign on the CPU reference or the GPU.
    pub fn run(
        self,
        gpu: Option<(&crate::gpu::GpuContext, attmc_shaders::Precision)>,
        progress: impl FnMut(u32),
    ) -> Result<SweepOutput, crate::campaign::CampaignError> {
        let Plan { base, params, points, runs, seed, instances } = self;
        let started = jiff::Timestamp::now().to_string();
        let t0 = std::time::Instant::now();
        let groups = points.len();
        let (stats, records, device, precision) = match gpu {
            None => {
                let (s, r) = crate::campaign::run_cpu_instances(&base, seed, instances, groups, progress);
                (s, r, format!("reference ({} threads)", rayon::current_num_threads()), "f64".to_string())
            }
            Some((g, p)) => {
                use crate::gpu_campaign::{GpuOptions, run_gpu_instances};
                let o = GpuOptions::default();
                let (s, r) = match p {
                    attmc_shaders::Precision::F32 => {
                        run_gpu_instances::<f32>(g, &base, seed, instances, groups, &o, progress)?
                    }
                    attmc_shaders::Precision::F64 => {
                        run_gpu_instances::<f64>(g, &base, seed, instances, groups, &o, progress)?
                    }
                };
                (s, r, g.report.name.clone(), p.to_string())
            }
        };
        let results = results(&points, &records, runs);
        let backend = if gpu.is_some() { "gpu" } else { "cpu" };
        Ok(SweepOutput {
            plan: Plan { base, params, points, runs, seed, instances: Vec::new() },
            stats,
            records,
            results,
            backend: backend.into(),
            device,
            precision,
            started,
            compute_s: t0.elapsed().as_secs_f64(),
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
        let h = &self.headline[e];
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
pub fn results(pts: &[Vec<f64>], records: &[RunRecord], runs: u32) -> Vec<PointResult> {
    pts.iter()
        .zip(records.chunks(runs as usize))
        .map(|(v, recs)| PointResult { values: v.clone(), headline: headline(recs) })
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
}

/// The best points and the Pareto front of a written sweep, for the caller to print.
pub struct Ranking {
    /// The manifest written.
    pub manifest: crate::report::Manifest,
    /// Best point by each of [`CRITERIA`].
    pub best: Vec<usize>,
    /// The Pareto front.
    pub pareto: Vec<usize>,
}

impl SweepOutput {
    /// The swept parameters' full paths.
    pub fn names(&self) -> Vec<String> {
        self.plan.params.iter().map(|p| p.path.to_string()).collect()
    }

    /// "path = value, ..." of point i.
    pub fn describe(&self, i: usize) -> String {
        self.names()
            .iter()
            .zip(&self.results[i].values)
            .map(|(n, v)| format!("{n} = {v:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Write the sweep's directory (each file under a temporary name, then renamed):
    /// points.csv, stats.csv and runs.csv with a leading point column, one plot per criterion,
    /// report.html and last manifest.json. Points are ranked by estimator `e`.
    pub fn write(&self, dir: &Path, e: usize) -> anyhow::Result<Ranking> {
        use crate::output::{self, write_file};
        use crate::report::esc;
        let names = self.names();
        let est = NAMES[e];
        let pareto = pareto(&self.results, e);
        let best: Vec<usize> = (0..CRITERIA.len()).map(|c| best(&self.results, e, c)).collect();
        let mut files = vec!["points.csv".to_string(), "stats.csv".into(), "runs.csv".into()];
        write_file(&dir.join("points.csv"), |f| {
            let mut w = csv::Writer::from_writer(f);
            let mut h: Vec<String> = vec!["point".into()];
            h.extend(names.iter().cloned());
            for n in NAMES {
                h.extend(CRITERIA.iter().map(|c| format!("{n}_{c}")));
            }
            h.push(format!("pareto_{est}"));
            w.write_record(&h)?;
            for (i, r) in self.results.iter().enumerate() {
                let mut row = vec![i.to_string()];
                row.extend(r.values.iter().map(|v| format!("{v:e}")));
                for k in 0..4 {
                    row.extend(r.criteria(k).iter().map(|v| format!("{v:e}")));
                }
                row.push(u8::from(pareto.contains(&i)).to_string());
                w.write_record(&row)?;
            }
            Ok(w.flush()?)
        })?;
        write_file(&dir.join("stats.csv"), |w| Ok(output::write_stats_points(w, &self.stats)?))?;
        write_file(&dir.join("runs.csv"), |f| {
            let draw_paths = self.plan.base.dispersed_paths();
            let mut w = csv::Writer::from_writer(f);
            let mut h = vec!["point".to_string()];
            h.extend(names.iter().cloned());
            h.extend(output::runs_header(&draw_paths));
            w.write_record(&h)?;
            for (k, r) in self.records.iter().enumerate() {
                let p = k / self.plan.runs as usize;
                let mut row = vec![p.to_string()];
                row.extend(self.results[p].values.iter().map(|v| format!("{v:e}")));
                row.extend(output::runs_row(r, &draw_paths));
                w.write_record(&row)?;
            }
            Ok(w.flush()?)
        })?;
        // One plot per criterion but the divergence rate.
        let mut plots = Vec::new();
        for (c, crit) in CRITERIA.iter().enumerate().take(4) {
            let vals: Vec<f64> = self.results.iter().map(|r| r.criteria(e)[c]).collect();
            let title = format!("{} {crit}", est.to_uppercase());
            let stem = format!("sweep_{crit}");
            plots.extend(crate::report::sweep_plot(
                dir,
                &stem,
                &names,
                &self.plan.points,
                &vals,
                &title,
                best[c],
            )?);
        }
        files.extend(plots.iter().cloned());
        files.extend(["report.html".into(), "manifest.json".into()]);
        let mut best_html = String::from(
            "<table><tr><th>criterion</th><th>point</th><th>parameters</th><th>value</th></tr>\n",
        );
        for (c, crit) in CRITERIA.iter().enumerate() {
            best_html += &format!(
                "<tr><td>{crit}</td><td>{}</td><td>{}</td><td>{:.4}</td></tr>\n",
                best[c],
                esc(&self.describe(best[c])),
                self.results[best[c]].criteria(e)[c]
            );
        }
        best_html += "</table>\n";
        let mut front = String::from("<table><tr><th>point</th><th>parameters</th>");
        for c in CRITERIA {
            front += &format!("<th>{c}</th>");
        }
        front += "</tr>\n";
        for &i in &pareto {
            front += &format!("<tr><td>{i}</td><td>{}</td>", esc(&self.describe(i)));
            for v in self.results[i].criteria(e) {
                front += &format!("<td>{v:.4}</td>");
            }
            front += "</tr>\n";
        }
        front += "</table>\n";
        let manifest = crate::report::Manifest {
            seed: self.plan.seed,
            backend: self.backend.clone(),
            adapter: self.device.clone(),
            precision: self.precision.clone(),
            start_time: self.started.clone(),
            headline: self.results[best[0]].headline.clone(),
            files,
            ..crate::report::Manifest::new("sweep", &self.plan.base, self.records.len(), self.compute_s)
        };
        let sections = vec![
            (
                format!(
                    "Sweep: {} point(s) × {} run(s), ranked by the {est}",
                    self.plan.points.len(),
                    self.plan.runs
                ),
                format!(
                    "<p>Swept: {}. The key figures above are those of the best point by {}.</p>",
                    esc(&names.join(", ")),
                    CRITERIA[0]
                ),
            ),
            ("Best point by each criterion".to_string(), best_html),
            (format!("Pareto front ({} point(s))", pareto.len()), front),
        ];
        crate::report::write_report(dir, &manifest, &sections, &plots)?;
        crate::report::write_json_pretty(&dir.join("manifest.json"), &manifest)?;
        Ok(Ranking { manifest, best, pareto })
    }
}
