//! `report.html`: the key figures, the caller's sections, the scenario's dispersions and every
//! plot (shown from its SVG file in `plots/`, each linked to its PNG and to the CSV it is drawn
//! from); the page refers only to files of its own directory.

use super::manifest::Manifest;
use super::write_file;
use crate::campaign::Headline;
use std::io::Write;
use std::path::Path;

/// HTML-escape.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn fmt_opt(v: f64, prec: usize) -> String {
    if v.is_finite() { format!("{v:.prec$}") } else { "–".into() }
}

/// The headline table as HTML.
pub fn headline_table(h: &[Headline]) -> String {
    let mut s = String::from(
        "<table><tr><th>estimator</th><th>runs</th><th>diverged</th><th>att RMS mean (″)</th><th>att RMS p95 (″)</th>\
         <th>convergence median (s)</th><th>chatter mean (″)</th><th>thesis mis RMS (″)</th><th>MEKF mis RMS (″)</th></tr>\n",
    );
    for r in h {
        s += &format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            esc(r.estimator),
            r.runs,
            r.diverged,
            fmt_opt(r.att_rms_mean_arcsec, 3),
            fmt_opt(r.att_rms_p95_arcsec, 3),
            fmt_opt(r.convergence_median_s, 1),
            fmt_opt(r.chatter_mean_arcsec, 3),
            fmt_opt(r.thesis_mis_rms_arcsec, 3),
            fmt_opt(r.mekf_mis_rms_arcsec, 3),
        );
    }
    s + "</table>\n"
}

/// A figure of the report: its SVG (the PNG beside it), the table it is drawn from, and which
/// rows or columns of it.
pub struct Figure {
    /// `plots/<stem>.svg`.
    pub svg: String,
    /// The CSV file (`stats.csv`, `points.csv`).
    pub csv: String,
    /// Which of its rows or columns.
    pub rows: String,
}

impl Figure {
    /// The figures of a list of plot files (SVG and PNG), each drawn from `csv` `rows`.
    pub fn of(files: &[String], csv: &str, rows: &dyn Fn(&str) -> String) -> Vec<Figure> {
        files
            .iter()
            .filter(|f| f.ends_with(".svg"))
            .map(|f| Figure { svg: f.clone(), csv: csv.into(), rows: rows(f) })
            .collect()
    }
}

/// The dispersion table: each dispersed parameter and its distribution.
pub fn dispersion_table(d: &[(String, String)]) -> String {
    if d.is_empty() {
        return "<p>No parameter is dispersed: every run draws the same values.</p>\n".into();
    }
    let mut s = String::from("<table><tr><th>parameter</th><th>distribution per run</th></tr>\n");
    for (p, what) in d {
        s += &format!("<tr><td>{}</td><td style=\"text-align:left\">{}</td></tr>\n", esc(p), esc(what));
    }
    s + "</table>\n"
}

/// Write `report.html`: the manifest's key figures, `sections` (title, HTML), the scenario's
/// dispersions, and every figure from its SVG file, linked to its SVG, its PNG and its CSV.
pub fn write_report(
    dir: &Path,
    m: &Manifest,
    sections: &[(String, String)],
    figures: &[Figure],
) -> anyhow::Result<()> {
    let mut h = String::new();
    h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n";
    h += &format!("<title>attmc {} — {}</title>\n", esc(&m.kind), esc(&m.scenario_name));
    h += "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}\
          table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}\
          th{background:#eee}td:first-child{text-align:left}figure{margin:1.5em 0}img{max-width:100%;height:auto}\
          pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:12px}</style></head><body>\n";
    h += &format!("<h1>attmc {}: {}</h1>\n", esc(&m.kind), esc(&m.scenario_name));
    h += &format!(
        "<p>{} runs, seed {}, shard {}, backend {} on <b>{}</b> ({}); {} → {}; {:.2} s of computation, {:.3e} instance-steps/s. \
         attmc {} ({}).</p>\n",
        m.runs,
        m.seed,
        esc(&m.shard),
        esc(&m.backend),
        esc(&m.adapter),
        esc(&m.precision),
        esc(&m.start_time),
        esc(&m.end_time),
        m.compute_s,
        m.instance_steps_per_s,
        esc(&m.tool_version),
        esc(&m.git_revision)
    );
    h += "<h2>Key figures</h2>\n";
    h += &headline_table(&m.headline);
    for (title, body) in sections {
        h += &format!("<h2>{}</h2>\n{body}\n", esc(title));
    }
    h += "<h2>Plots</h2>\n";
    for f in figures {
        let svg = esc(&f.svg);
        let png = svg.trim_end_matches(".svg").to_string() + ".png";
        h += &format!(
            "<figure><img src=\"{svg}\" alt=\"{svg}\">\n<figcaption><a href=\"{svg}\">{svg}</a> · <a href=\"{png}\">{png}</a> · \
             drawn from <a href=\"{csv}\">{csv}</a> ({rows})</figcaption></figure>\n",
            csv = esc(&f.csv),
            rows = esc(&f.rows)
        );
    }
    h += "<h2>Dispersions</h2>\n";
    match crate::scenario::Scenario::from_toml_str(&m.scenario_toml, "manifest scenario") {
        Ok(s) => h += &dispersion_table(&s.dispersions()),
        Err(e) => h += &format!("<p>{}</p>\n", esc(&e.to_string())),
    }
    h += "<h2>Scenario</h2>\n<pre>";
    h += &esc(&m.scenario_toml);
    h += "</pre>\n<p>Files: ";
    h += &m
        .files
        .iter()
        .filter(|f| f.as_str() != "report.html")
        .map(|f| format!("<a href=\"{f}\">{f}</a>"))
        .collect::<Vec<_>>()
        .join(" · ");
    h += "</p>\n</body></html>\n";
    write_file(&dir.join("report.html"), |w| Ok(w.write_all(h.as_bytes())?))
}
