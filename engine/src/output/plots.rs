//! The plots: ensemble envelopes of a campaign per estimator and metric, and a sweep's
//! criteria over its points (a line for one parameter, a heatmap for two), each as SVG and PNG.

use super::write_file;
use crate::campaign::EnsembleStats;
use attmc_reference::bank::{EstimatorSet, NAMES};
use attmc_reference::run::{self, MEKF_EXTRA, PER_ESTIMATOR, metric_index};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Whether a TrueType font was found for plot text (`ATTMC_FONT`, then common system paths);
/// without one, plots are drawn without text (the SVG and PNG are still valid images).
pub fn plot_font_available() -> bool {
    static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FONT.get_or_init(|| {
        let mut candidates: Vec<PathBuf> =
            std::env::var_os("ATTMC_FONT").map(PathBuf::from).into_iter().collect();
        candidates.extend(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/System/Library/Fonts/Supplemental/Arial.ttf",
                "/Library/Fonts/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(PathBuf::from),
        );
        for c in candidates {
            if let Ok(bytes) = std::fs::read(&c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        log::warn!("no TrueType font found (set ATTMC_FONT to a .ttf file): plots are drawn without text");
        false
    })
}

/// One line of a plot: a label, a colour index and (x, y) points; an optional band (x, lo, hi).
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Shaded band.
    pub band: Vec<(f64, f64, f64)>,
    /// Dashed-looking (drawn thinner).
    pub thin: bool,
}

/// A panel: title, axis labels, log y, series.
pub struct Panel {
    /// Title.
    pub title: String,
    /// X label.
    pub x_label: String,
    /// Y label.
    pub y_label: String,
    /// Logarithmic x axis (all x must be positive).
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Series.
    pub series: Vec<Series>,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &Panel,
    text: bool,
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    let xs = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.0).chain(s.band.iter().map(|b| b.0)))
        .filter(|x| !p.log_x || *x > 0.0);
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let ys = p
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|q| q.1).chain(s.band.iter().flat_map(|b| [b.1, b.2])));
    let ok = |y: f64| y.is_finite() && (!p.log_y || y > 0.0);
    let (y0, y1) =
        ys.filter(|y| ok(*y)).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    let (x0, x1) = if x0.is_finite() && x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
    let (y0, y1) = if y0.is_finite() && y1 > y0 {
        (y0, y1)
    } else if y0.is_finite() {
        (y0 * 0.5, y0 * 2.0 + 1.0)
    } else {
        (1.0, 10.0)
    };
    // A log axis over more than a factor 4 labels only 1, 2 and 5 × 10ᵏ (its grid keeps 1 … 9).
    let sparse_x = p.log_x && x1 > 4.0 * x0;
    let sparse_y = p.log_y && y1 > 4.0 * y0;
    let mut b = ChartBuilder::on(area);
    b.margin(8);
    if text {
        b.caption(&p.title, ("sans-serif", 18)).x_label_area_size(36).y_label_area_size(64);
    }
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            let fx = |v: &f64| if sparse_x { log_tick_label(*v) } else { tick_label(*v) };
            let fy = |v: &f64| if sparse_y { log_tick_label(*v) } else { tick_label(*v) };
            let mut mesh = chart.configure_mesh();
            if text {
                mesh.x_desc(&p.x_label)
                    .y_desc(&p.y_label)
                    .label_style(("sans-serif", 13))
                    .x_label_formatter(&fx)
                    .y_label_formatter(&fy)
                    .max_light_lines(2);
            } else {
                mesh.x_labels(0).y_labels(0);
            }
            mesh.draw().map_err(e)?;
            for (i, s) in p.series.iter().enumerate() {
                let c = COLOURS[i % COLOURS.len()];
                if !s.band.is_empty() {
                    let mut poly: Vec<(f64, f64)> =
                        s.band.iter().filter(|b| ok(b.1) && ok(b.2)).map(|b| (b.0, b.2)).collect();
                    poly.extend(s.band.iter().rev().filter(|b| ok(b.1) && ok(b.2)).map(|b| (b.0, b.1)));
                    chart
                        .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))
                        .map_err(e)?;
                }
                let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|q| ok(q.1)).collect();
                let style = c.stroke_width(if s.thin { 1 } else { 2 });
                let drawn = chart.draw_series(LineSeries::new(pts, style)).map_err(e)?;
                if text {
                    drawn
                        .label(&s.label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
                }
            }
            if text {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.4))
                    .label_font(("sans-serif", 12))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(e)?;
            }
        }};
    }
    let pad = 0.05 * (y1 - y0);
    match (p.log_x, p.log_y) {
        (false, true) => finish!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(e)?),
        (false, false) => finish!(b.build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad)).map_err(e)?),
        (true, true) => finish!(b.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(e)?),
        (true, false) => {
            finish!(b.build_cartesian_2d((x0..x1).log_scale(), (y0 - pad)..(y1 + pad)).map_err(e)?)
        }
    }
    Ok(())
}

/// An axis tick: at most three significant digits without trailing zeros, and in [0.01, 10⁴)
/// as a plain number, else as `7e5` / `2.5e-3` (plotters' default prints `700000.0`).
fn tick_label(v: f64) -> String {
    fn trim(m: &str) -> &str {
        if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m }
    }
    let a = v.abs();
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if (0.01..1e4).contains(&a) {
        let digits = (2 - a.log10().floor() as i32).max(0) as usize;
        return trim(&format!("{v:.digits$}")).to_string();
    }
    let s = format!("{v:.2e}");
    let (m, e) = s.split_once('e').expect("exponent form");
    format!("{}e{e}", trim(m))
}

/// [`tick_label`] at 1, 2 and 5 × 10ᵏ, nothing elsewhere (a log axis's minor ticks).
fn log_tick_label(v: f64) -> String {
    let m = v.abs() / 10f64.powf(v.abs().log10().floor());
    if [1.0, 2.0, 5.0, 10.0].iter().any(|k| (m - k).abs() < 1e-6 * k) { tick_label(v) } else { String::new() }
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[Panel],
    cols: usize,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    let text = plot_font_available();
    for (a, p) in areas.iter().zip(panels) {
        draw_panel(a, p, text)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Draw a figure twice, into `plots/<stem>.svg` and `plots/<stem>.png`, each under a temporary
/// name then renamed (plotters picks the bitmap encoder from the extension, so the PNG's
/// temporary name ends in .png); evaluates to the two relative paths. A macro because the
/// drawing code is generic over the backend.
macro_rules! write_svg_png {
    ($dir:expr, $stem:expr, $size:expr, |$root:ident| $draw:expr) => {{
        let (dir, stem, size): (&Path, &str, (u32, u32)) = ($dir, $stem, $size);
        let plots = dir.join("plots");
        std::fs::create_dir_all(&plots)?;
        let mut svg = String::new();
        {
            let $root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            $draw.map_err(anyhow::Error::msg)?;
        }
        write_file(&plots.join(format!("{stem}.svg")), |w| Ok(w.write_all(svg.as_bytes())?))?;
        let png_path = plots.join(format!("{stem}.png"));
        let tmp = plots.join(format!(".{stem}.tmp.{}.png", std::process::id()));
        let drawn = {
            let $root = BitMapBackend::new(&tmp, size).into_drawing_area();
            $draw
        };
        if let Err(e) = drawn.and_then(|()| std::fs::rename(&tmp, &png_path).map_err(|e| e.to_string())) {
            let _ = std::fs::remove_file(&tmp);
            anyhow::bail!("{}: {e}", png_path.display());
        }
        Ok(vec![format!("plots/{stem}.svg"), format!("plots/{stem}.png")])
    }};
}

/// Write `plots/<stem>.svg` and `.png` of the panels (in a grid of `cols` columns), each
/// atomically; returns the two relative paths.
pub fn write_plot(dir: &Path, stem: &str, panels: &[Panel], cols: usize) -> anyhow::Result<Vec<String>> {
    let rows = panels.len().div_ceil(cols) as u32;
    let size = (520 * cols as u32, 340 * rows);
    write_svg_png!(dir, stem, size, |root| draw_panels(root, panels, cols))
}

/// (t, mean), (t, lo, hi) of the ±3σ band, (t, p95) of one metric column.
type Envelope = (Vec<(f64, f64)>, Vec<(f64, f64, f64)>, Vec<(f64, f64)>);

fn column(st: &EnsembleStats, k: usize) -> Envelope {
    let mut mean = Vec::new();
    let mut band = Vec::new();
    let mut p95 = Vec::new();
    for (t, row) in st.times_s.iter().zip(&st.stats) {
        let m = &row[k].moments;
        if m.count == 0 {
            continue;
        }
        mean.push((*t, m.mean));
        let s3 = 3.0 * m.std();
        band.push((*t, (m.mean - s3).max(m.min), m.mean + s3));
        p95.push((*t, row[k].quantile(0.95)));
    }
    (mean, band, p95)
}

/// The campaign plots of the estimators of `set`: attitude-error envelopes (mean, mean ± 3σ
/// band clipped at the smallest value) per estimator beside the controller's true pointing
/// error, rate error, MEKF misalignment-estimate convergence (when the MEKF is run). Returns
/// the files.
pub fn campaign_plots(dir: &Path, st: &EnsembleStats, set: EstimatorSet) -> anyhow::Result<Vec<String>> {
    let mut files = Vec::new();
    let panel = |k: usize, title: String, unit: &str| -> Panel {
        let (mean, band, p95) = column(st, k);
        Panel {
            title,
            x_label: "t (s)".into(),
            y_label: unit.into(),
            log_x: false,
            log_y: true,
            series: vec![
                Series { label: "mean, ±3σ band".into(), points: mean, band, thin: false },
                Series { label: "p95".into(), points: p95, band: vec![], thin: true },
            ],
        }
    };
    let env = |metric: usize, unit: &str, what: &str| -> Vec<Panel> {
        set.indices()
            .map(|e| panel(metric_index(e, metric), format!("{} {what}", NAMES[e].to_uppercase()), unit))
            .collect()
    };
    let mut att = env(0, "attitude error (arcsec)", "attitude error");
    att.push(panel(run::POINTING_COLUMN, "CONTROL true pointing error".into(), "pointing error (arcsec)"));
    files.extend(write_plot(dir, "attitude_error", &att, 2)?);
    let rate = env(1, "rate error (deg/h)", "rate error");
    files.extend(write_plot(dir, "rate_error", &rate, rate.len().min(2))?);
    if !set.has(attmc_reference::bank::MEKF) {
        return Ok(files);
    }
    let base = 4 * PER_ESTIMATOR.len();
    let mis: Vec<Panel> = [2usize, 3]
        .iter()
        .map(|&j| panel(base + j, format!("MEKF {}", MEKF_EXTRA[j]), "misalignment error (arcsec)"))
        .collect();
    files.extend(write_plot(dir, "misalignment", &mis, 2)?);
    Ok(files)
}

/// A colour for t ∈ [0, 1] on a viridis-like ramp (grey for NaN).
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] =
        [(68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37)];
    if !t.is_finite() {
        return RGBColor(170, 170, 170);
    }
    let x = t.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + (f64::from(q) - f64::from(p)) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    names: &[String],
    pts: &[Vec<f64>],
    values: &[f64],
    title: &str,
    best: usize,
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let text = plot_font_available();
    let logv: Vec<f64> =
        values.iter().map(|v| if *v > 0.0 && v.is_finite() { v.log10() } else { f64::NAN }).collect();
    let (lo, hi) = logv
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
    let norm = |v: f64| if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    let mut xs: Vec<f64> = pts.iter().map(|p| p[0]).collect();
    let mut ys: Vec<f64> = pts.iter().map(|p| p[1]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    ys.sort_by(f64::total_cmp);
    ys.dedup();
    let grid = xs.len() * ys.len() == pts.len();
    let mut b = ChartBuilder::on(&root);
    b.margin(12);
    if text {
        b.caption(title, ("sans-serif", 18)).x_label_area_size(40).y_label_area_size(70);
    }
    if grid {
        let mut chart = b.build_cartesian_2d(0f64..xs.len() as f64, 0f64..ys.len() as f64).map_err(e)?;
        let xf = |v: &f64| xs.get(v.floor() as usize).map_or(String::new(), |x| format!("{x:.4}"));
        let yf = |v: &f64| ys.get(v.floor() as usize).map_or(String::new(), |y| format!("{y:.4}"));
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh();
        if text {
            mesh.x_desc(&names[0])
                .y_desc(&names[1])
                .x_labels(xs.len() + 1)
                .y_labels(ys.len() + 1)
                .x_label_formatter(&xf)
                .y_label_formatter(&yf)
                .label_style(("sans-serif", 12));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(e)?;
        for (k, p) in pts.iter().enumerate() {
            let i = xs.iter().position(|x| *x == p[0]).unwrap_or(0) as f64;
            let j = ys.iter().position(|y| *y == p[1]).unwrap_or(0) as f64;
            let c = ramp(norm(logv[k]));
            chart
                .draw_series(std::iter::once(Rectangle::new([(i, j), (i + 1.0, j + 1.0)], c.filled())))
                .map_err(e)?;
            if k == best {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(i + 0.04, j + 0.04), (i + 0.96, j + 0.96)],
                        RED.stroke_width(3),
                    )))
                    .map_err(e)?;
            }
            if text {
                let label = if values[k].is_finite() { format!("{:.3}", values[k]) } else { "–".into() };
                chart
                    .draw_series(std::iter::once(Text::new(
                        label,
                        (i + 0.3, j + 0.55),
                        ("sans-serif", 13).into_font().color(&BLACK),
                    )))
                    .map_err(e)?;
            }
        }
    } else {
        let pad = |v: &[f64]| {
            let (a, b) = (v[0], v[v.len() - 1]);
            let d = if b > a { 0.05 * (b - a) } else { 0.5 * a.abs().max(1.0) };
            (a - d)..(b + d)
        };
        let mut chart = b.build_cartesian_2d(pad(&xs), pad(&ys)).map_err(e)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(&names[0]).y_desc(&names[1]).label_style(("sans-serif", 12));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(e)?;
        for (k, p) in pts.iter().enumerate() {
            let c = ramp(norm(logv[k]));
            chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 7, c.filled()))).map_err(e)?;
            if k == best {
                chart
                    .draw_series(std::iter::once(Circle::new((p[0], p[1]), 10, RED.stroke_width(2))))
                    .map_err(e)?;
            }
        }
    }
    root.present().map_err(e)
}

/// A sweep plot of one criterion: a line over a single parameter; over two or more, a heatmap
/// of the first two (a grid: cells; a Latin hypercube: coloured points; log colour scale),
/// the best point outlined in red. Writes SVG and PNG; returns the files.
pub fn sweep_plot(
    dir: &Path,
    stem: &str,
    names: &[String],
    pts: &[Vec<f64>],
    values: &[f64],
    title: &str,
    best: usize,
) -> anyhow::Result<Vec<String>> {
    if names.len() == 1 {
        let mut line: Vec<(f64, f64)> = pts.iter().zip(values).map(|(p, v)| (p[0], *v)).collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        let panel = Panel {
            title: title.into(),
            x_label: names[0].clone(),
            y_label: title.into(),
            log_x: false,
            log_y: values.iter().all(|v| *v > 0.0),
            series: vec![Series { label: title.into(), points: line, band: vec![], thin: false }],
        };
        return write_plot(dir, stem, &[panel], 1);
    }
    write_svg_png!(dir, stem, (720, 560), |root| draw_heatmap(root, names, pts, values, title, best))
}

#[cfg(test)]
mod tests {
    use super::{log_tick_label, tick_label};

    #[test]
    fn tick_labels_are_short() {
        for (v, want) in [
            (700_000.0, "7e5"),
            (250_000.0, "2.5e5"),
            (1e6, "1e6"),
            (999_999.0, "1e6"),
            (100.0, "100"),
            (2.0, "2"),
            (3.25, "3.25"),
            (0.05, "0.05"),
            (0.0025, "2.5e-3"),
            (-1500.0, "-1500"),
            (0.0, "0"),
        ] {
            assert_eq!(tick_label(v), want, "{v}");
        }
        let minor: Vec<String> = [1e3, 2e3, 3e3, 5e3, 7e3, 1e4].iter().map(|&v| log_tick_label(v)).collect();
        assert_eq!(minor, ["1000", "2000", "", "5000", "", "1e4"]);
    }
}
