//! A sweep's directory: points.csv, stats.csv and runs.csv with a leading point column, one
//! plot per criterion, report.html and manifest.json.

use super::{CRITERIA, Ranking, SweepOutput, best, inf_meaning, no_best_reason, pareto};
use attmc_reference::bank::NAMES;
use std::path::Path;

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
    pub fn write(
        &self,
        dir: &Path,
        e: usize,
        formats: crate::output::parquet::Formats,
    ) -> anyhow::Result<Ranking> {
        use crate::output::html::esc;
        use crate::output::write_file;
        let names = self.names();
        let est = NAMES[e];
        let set = self.plan.base.estimator_set();
        let pareto = pareto(&self.results, e);
        let best: Vec<Option<usize>> = (0..CRITERIA.len()).map(|c| best(&self.results, e, c)).collect();
        let mut files = vec!["points.csv".to_string(), "stats.csv".into(), "runs.csv".into()];
        write_file(&dir.join("points.csv"), |f| {
            let mut w = csv::Writer::from_writer(f);
            let mut h: Vec<String> = vec!["point".into()];
            h.extend(names.iter().cloned());
            for n in set.names() {
                h.extend(CRITERIA.iter().map(|c| format!("{n}_{c}")));
            }
            h.push(format!("pareto_{est}"));
            w.write_record(&h)?;
            for (i, r) in self.results.iter().enumerate() {
                let mut row = vec![i.to_string()];
                row.extend(r.values.iter().map(|v| format!("{v:e}")));
                for k in set.indices() {
                    row.extend(r.criteria(k).iter().map(|v| format!("{v:e}")));
                }
                row.push(u8::from(pareto.contains(&i)).to_string());
                w.write_record(&row)?;
            }
            Ok(w.flush()?)
        })?;
        for (from, name) in [(&self.stats_file, "stats.csv"), (&self.runs_file, "runs.csv")] {
            let to = dir.join(name);
            if std::fs::rename(from, &to).is_err() {
                write_file(&to, |w| {
                    std::io::copy(&mut std::fs::File::open(from)?, w)?;
                    Ok(())
                })?;
            }
        }
        files.extend(formats.write(dir, &["points", "stats", "runs"])?);
        // One plot per criterion but the divergence rate.
        let mut plots = Vec::new();
        let mut figures = Vec::new();
        for (c, crit) in CRITERIA.iter().enumerate().take(4) {
            let vals: Vec<f64> = self.results.iter().map(|r| r.criteria(e)[c]).collect();
            let fig = crate::output::plots::SweepFigure {
                names: &names,
                points: &self.plan.points,
                values: &vals,
                estimator: est,
                criterion: crit,
                inf_meaning: inf_meaning(c),
                best: best[c],
            };
            let drawn = crate::output::plots::sweep_plot(dir, &format!("sweep_{crit}"), &fig)?;
            figures.extend(crate::output::html::Figure::of(&drawn, "points.csv", &|_| {
                format!("column {est}_{crit}")
            }));
            plots.extend(drawn);
        }
        files.extend(plots.iter().cloned());
        files.extend(["report.html".into(), "manifest.json".into()]);
        let mut best_html = String::from(
            "<table><tr><th>criterion</th><th>point</th><th>parameters</th><th>value</th></tr>\n",
        );
        for (c, crit) in CRITERIA.iter().enumerate() {
            best_html += &match best[c] {
                Some(b) => format!(
                    "<tr><td>{crit}</td><td>{b}</td><td>{}</td><td>{:.4}</td></tr>\n",
                    esc(&self.describe(b)),
                    self.results[b].criteria(e)[c]
                ),
                None => format!("<tr><td>{crit}</td><td colspan=\"3\">{}</td></tr>\n", no_best_reason(c)),
            };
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
        // The point whose figures head the report: the best by the first criterion, else point 0.
        let key = best[0].unwrap_or(0);
        let key_text = match best[0] {
            Some(_) => format!("those of the best point by {}", CRITERIA[0]),
            None => format!("point 0's: no point has a finite {} ({})", CRITERIA[0], inf_meaning(0)),
        };
        let manifest = crate::output::Manifest {
            seed: self.plan.seed,
            overrides: self.overrides.clone(),
            backend: self.backend.clone(),
            adapter: self.device.clone(),
            precision: self.precision.clone(),
            start_time: self.started.clone(),
            headline: self.results[key].headline.clone(),
            files,
            ..crate::output::Manifest::new("sweep", &self.plan.base, self.n_runs as usize, self.compute_s)
        };
        let sections = vec![
            (
                format!(
                    "Sweep: {} point(s) × {} run(s), ranked by the {est}",
                    self.plan.points.len(),
                    self.plan.runs
                ),
                format!(
                    "<p>Swept: {}. The key figures above are {key_text}. A point whose runs all \
                     diverged, or whose figure is infinite (inf: {} or, for {}, {}), is never \
                     best; the plots mark such points.</p>",
                    esc(&names.join(", ")),
                    inf_meaning(0),
                    CRITERIA[2],
                    inf_meaning(2)
                ),
            ),
            ("Best point by each criterion".to_string(), best_html),
            (format!("Pareto front ({} point(s))", pareto.len()), front),
        ];
        crate::output::html::write_report(dir, &manifest, &sections, &figures)?;
        crate::output::write_json_pretty(&dir.join("manifest.json"), &manifest)?;
        Ok(Ranking { manifest, best, pareto })
    }
}
