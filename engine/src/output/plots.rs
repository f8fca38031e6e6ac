//! The plots: ensemble envelopes of a campaign per estimator and metric, and a sweep's
//! criteria over its points (a line for one parameter, a heatmap for two), each as SVG and PNG.

use super::write_file;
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
    /// A line of text in the panel's upper left (empty: none), e.g. the level the data sits at.
    pub note: String,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Points a line keeps at most: a panel is ~500 px wide, so two per pixel column (the
/// smallest and the largest of each bucket of neighbours) draw the same picture as all of them.
const MAX_LINE_POINTS: usize = 1200;

/// `pts` thinned to the smallest and largest y of each of MAX_LINE_POINTS / 2 buckets, in x
/// order (unchanged when short enough).
fn thin_line(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    if pts.len() <= MAX_LINE_POINTS {
        return pts.to_vec();
    }
    let per = pts.len().div_ceil(MAX_LINE_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_LINE_POINTS);
    for c in pts.chunks(per) {
        let lo = c.iter().min_by(|a, b| a.1.total_cmp(&b.1)).copied().unwrap_or(c[0]);
        let hi = c.iter().max_by(|a, b| a.1.total_cmp(&b.1)).copied().unwrap_or(c[0]);
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out
}

/// A band thinned likewise: per bucket its first x, lowest lo and highest hi.
fn thin_band(band: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
    if band.len() <= MAX_LINE_POINTS {
        return band.to_vec();
    }
    let per = band.len().div_ceil(MAX_LINE_POINTS);
    band.chunks(per)
        .map(|c| {
            let lo = c.iter().map(|b| b.1).fold(f64::INFINITY, f64::min);
            (c[0].0, lo, c.iter().map(|b| b.2).fold(f64::NEG_INFINITY, f64::max))
        })
        .collect()
}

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
    let (x0, x1) = x_span(x0, x1);
    let (y0, y1) = if y0.is_finite() && y1 > y0 {
        (y0, y1)
    } else if y0.is_finite() {
        (y0 * 0.5, y0 * 2.0 + 1.0)
    } else {
        (1.0, 10.0)
    };
    // A log axis over less than a decade gets no labels from plotters: linear there.
    let (log_x, log_y) = (p.log_x && x1 >= 10.0 * x0, p.log_y && y1 >= 10.0 * y0);
    // A log axis over more than a factor 4 labels only 1, 2 and 5 × 10ᵏ (its grid keeps 1 … 9).
    let sparse_x = log_x && x1 > 4.0 * x0;
    let sparse_y = log_y && y1 > 4.0 * y0;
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
                // An unlabelled series continues the one before it (the −3σ of a ±3σ pair).
                let c = COLOURS[if s.label.is_empty() { i.saturating_sub(1) } else { i } % COLOURS.len()];
                // Everything drawn is held inside the axes' range: the bitmap backend does not
                // clip a line to its panel.
                let clamp = |y: f64| y.clamp(y0, y1);
                if !s.band.is_empty() {
                    let band = thin_band(&s.band);
                    let mut poly: Vec<(f64, f64)> =
                        band.iter().filter(|b| ok(b.1) && ok(b.2)).map(|b| (b.0, clamp(b.2))).collect();
                    poly.extend(band.iter().rev().filter(|b| ok(b.1) && ok(b.2)).map(|b| (b.0, clamp(b.1))));
                    chart
                        .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))
                        .map_err(e)?;
                }
                let pts: Vec<(f64, f64)> = thin_line(&s.points)
                    .into_iter()
                    .filter(|q| ok(q.1))
                    .map(|(x, y)| (x, clamp(y)))
                    .collect();
                let style = c.stroke_width(if s.thin { 1 } else { 2 });
                // A lone point draws no line: mark it (a throughput plot of one instance count).
                if pts.len() == 1 {
                    chart.draw_series(pts.iter().map(|&q| Circle::new(q, 4, c.filled()))).map_err(e)?;
                }
                let drawn = chart.draw_series(LineSeries::new(pts, style)).map_err(e)?;
                if text && !s.label.is_empty() {
                    drawn
                        .label(&s.label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
                }
            }
            if text && !p.note.is_empty() {
                chart
                    .plotting_area()
                    .strip_coord_spec()
                    .draw(&Text::new(
                        p.note.clone(),
                        (12, 8),
                        ("sans-serif", 12).into_font().color(&BLACK.mix(0.75)),
                    ))
                    .map_err(e)?;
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
    match (log_x, log_y) {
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

/// Grey of a non-finite value (a cell, a point, the colour bar's `inf` swatch).
const INF_GREY: RGBColor = RGBColor(170, 170, 170);

/// A linear f64 axis with the given ticks (plotters' `WithKeyPoints` over an f64 range takes
/// no label formatter).
struct KeyedAxis {
    lo: f64,
    hi: f64,
    keys: Vec<f64>,
}

/// `lo..hi` with ticks at `keys` (none where plots have no text: tick labels need a font).
fn keyed(lo: f64, hi: f64, keys: Vec<f64>, text: bool) -> KeyedAxis {
    KeyedAxis { lo, hi, keys: if text { keys } else { vec![] } }
}

impl plotters::coord::ranged1d::Ranged for KeyedAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = if self.hi > self.lo { (v - self.lo) / (self.hi - self.lo) } else { 0.5 };
        limit.0 + (f64::from(limit.1 - limit.0) * t).round() as i32
    }

    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() { vec![] } else { self.keys.clone() }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// One criterion of one estimator over a sweep's points, as [`sweep_plot`] draws it.
pub struct SweepFigure<'a> {
    /// The swept parameters' paths.
    pub names: &'a [String],
    /// Parameter values per point.
    pub points: &'a [Vec<f64>],
    /// The criterion per point (+∞ where it has no finite value).
    pub values: &'a [f64],
    /// The estimator ranked (`smo`).
    pub estimator: &'a str,
    /// The criterion's name, its unit as its suffix (`att_rms_mean_arcsec`).
    pub criterion: &'a str,
    /// What an infinite value means (`every run diverged`).
    pub inf_meaning: &'a str,
    /// The best point by this criterion, if any.
    pub best: Option<usize>,
}

/// A criterion name's quantity and unit, from its suffix (`att_rms_mean_arcsec` →
/// `att_rms_mean`, `arcsec`); `None` for a name without one (`divergence_rate`).
pub fn criterion_unit(name: &str) -> (&str, Option<&'static str>) {
    for (suffix, unit) in [("_arcsec", "arcsec"), ("_deg_h", "deg/h"), ("_s", "s")] {
        if let Some(q) = name.strip_suffix(suffix) {
            return (q, Some(unit));
        }
    }
    (name, None)
}

/// `quantity (unit)`, or the bare name of a criterion without a unit.
fn criterion_title(name: &str) -> String {
    match criterion_unit(name) {
        (q, Some(u)) => format!("{q} ({u})"),
        (q, None) => q.to_string(),
    }
}

fn trim_zeros(m: &str) -> &str {
    if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m }
}

/// `v` to `sig` significant digits, plain in [10⁻³, 10⁶), else as `3.9e7`; without trailing
/// zeros where `trim` (parameter values), with them otherwise (figures compared side by side).
fn sig_label(v: f64, sig: usize, trim: bool) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{}", v + 0.0);
    }
    let t = |m: &str| if trim { trim_zeros(m).to_string() } else { m.to_string() };
    let e = v.abs().log10().floor() as i32;
    if (-3..6).contains(&e) {
        let d = (sig as i32 - 1 - e).max(0) as usize;
        t(&format!("{v:.d$}"))
    } else {
        let s = format!("{v:.p$e}", p = sig.max(1) - 1);
        let (m, x) = s.split_once('e').expect("exponent form");
        format!("{}e{x}", t(m))
    }
}

/// Labels of `values` with the fewest significant digits, at least `min_sig`, at which distinct
/// finite values get distinct labels (at most 15 digits); `trim` as in [`sig_label`].
fn value_labels(values: &[f64], min_sig: usize, trim: bool) -> Vec<String> {
    let mut distinct: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    let sig = (min_sig..15)
        .find(|&s| {
            let l: Vec<String> = distinct.iter().map(|v| sig_label(*v, s, trim)).collect();
            l.windows(2).all(|w| w[0] != w[1])
        })
        .unwrap_or(15);
    values.iter().map(|v| sig_label(*v, sig, trim)).collect()
}

/// Labels of more significant digits than this are written relative to an offset.
const MAX_TICK_DIGITS: i32 = 6;

/// The ticks of a linear axis: positions and their labels, the labels of `v − offset` where
/// `offset` is not 0 (then `offset_label` is for the axis title).
#[derive(Clone, Debug, PartialEq)]
struct Ticks {
    at: Vec<f64>,
    labels: Vec<String>,
    offset: f64,
    offset_label: String,
}

/// `v` with the digits down to 10^k: fixed in [10⁻³, 10⁶) (by `mag`, the axis's largest value),
/// else in exponent form.
fn step_label(v: f64, k: i32, mag: f64) -> String {
    if (1e-3..1e6).contains(&mag) {
        let d = (-k).max(0) as usize;
        format!("{:.d$}", v + 0.0)
    } else if v == 0.0 {
        "0".into()
    } else {
        let e = v.abs().log10().floor() as i32;
        format!("{v:.p$e}", p = (e - k).max(0) as usize)
    }
}

/// Ticks of a linear axis over [lo, hi]: the multiples of a 1, 2 or 5 × 10ᵏ step in it, at
/// most `max`, labelled with the decimals the step needs, so that ticks never share a label
/// however small the span is beside the values; labels that would need more than
/// [`MAX_TICK_DIGITS`] significant digits are of `v − offset` instead, the offset the first
/// tick (written in full). A span too small for f64 gives one tick at lo.
fn linear_ticks(lo: f64, hi: f64, max: usize) -> Ticks {
    let mag = lo.abs().max(hi.abs());
    let one = |v: f64| Ticks {
        at: vec![v],
        labels: vec![sig_label(v, 6, true)],
        offset: 0.0,
        offset_label: String::new(),
    };
    if !lo.is_finite() || !hi.is_finite() || hi - lo <= mag * 1e-12 || hi <= lo {
        return one(lo);
    }
    let raw = (hi - lo) / (max.max(2) - 1) as f64;
    let mut k = raw.log10().floor() as i32;
    let p = 10f64.powi(k);
    let m = match [1.0, 2.0, 5.0].into_iter().find(|m| m * p >= raw * (1.0 - 1e-9)) {
        Some(m) => m,
        None => {
            k += 1;
            1.0
        }
    };
    let step = m * 10f64.powi(k);
    let (n0, n1) = ((lo / step).ceil(), (hi / step).floor());
    if n1 < n0 {
        return one(lo);
    }
    let ns: Vec<f64> = (0..=(n1 - n0) as i64).map(|i| n0 + i as f64).collect();
    let at: Vec<f64> = ns.iter().map(|n| n * step + 0.0).collect();
    let digits = mag.log10().floor() as i32 - k + 1;
    if digits <= MAX_TICK_DIGITS {
        let labels = at.iter().map(|v| step_label(*v, k, mag)).collect();
        return Ticks { at, labels, offset: 0.0, offset_label: String::new() };
    }
    let offset = at[0];
    let rel_mag = (n1 - n0) * step;
    let labels = ns.iter().map(|n| step_label((n - n0) * step, k, rel_mag)).collect();
    let offset_label = if (1e-3..1e15).contains(&mag) {
        format!("{offset:.d$}", d = (-k).max(0) as usize)
    } else {
        step_label(offset, k, mag)
    };
    Ticks { at, labels, offset, offset_label }
}

/// Ticks of a log axis over [lo, hi] (0 < lo < hi): 1, 2 and 5 × 10ᵏ, or the powers of ten
/// alone (every few) when those would be more than `max`.
fn log_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let within = |v: &f64| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12);
    let all: Vec<f64> =
        (d0..=d1).flat_map(|d| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(d))).filter(within).collect();
    if all.len() <= max {
        return all;
    }
    let decades: Vec<f64> = (d0..=d1).map(|d| 10f64.powi(d)).filter(within).collect();
    let every = decades.len().div_ceil(max.max(1)).max(1);
    decades.into_iter().step_by(every).collect()
}

/// Smallest max/min of positive values drawn on a log scale (a line's y, its x, a heatmap's
/// colours): a decade or more.
const LOG_RATIO: f64 = 10.0;

/// Smallest span of a linear colour scale, relative to the values' largest magnitude.
const MIN_COLOUR_SPAN: f64 = 0.01;

/// How a heatmap maps a criterion's finite values to colours. All positive and spanning a
/// factor of [`LOG_RATIO`] or more: log10 from the least to the greatest. Otherwise linear over
/// [min, max], but never narrower than [`MIN_COLOUR_SPAN`] (1 %) of the largest magnitude
/// (widened about the midpoint, not below 0 for values that are not): values within 1 % of each
/// other are noise for a gain study, and painted across the full ramp they would look like a
/// cliff; widened, a 0.6 % spread takes 60 % of the ramp and the caption states the range.
#[derive(Clone, Debug, PartialEq)]
struct ColourScale {
    /// Log10 colours.
    log: bool,
    /// The scale's ends (values).
    lo: f64,
    hi: f64,
    /// The least and greatest finite value.
    min: f64,
    max: f64,
}

impl ColourScale {
    /// The scale of these values (`None` when none is finite).
    fn of(values: &[f64]) -> Option<ColourScale> {
        let (min, max) = values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if min > max {
            return None;
        }
        if min > 0.0 && max >= LOG_RATIO * min {
            return Some(ColourScale { log: true, lo: min, hi: max, min, max });
        }
        let floor = match MIN_COLOUR_SPAN * min.abs().max(max.abs()) {
            0.0 => 1.0,
            f => f,
        };
        let (mut lo, mut hi) = (min, max);
        if max - min < floor {
            let mid = 0.5 * (min + max);
            (lo, hi) = (mid - 0.5 * floor, mid + 0.5 * floor);
            if min >= 0.0 && lo < 0.0 {
                (lo, hi) = (0.0, floor);
            }
        }
        Some(ColourScale { log: false, lo, hi, min, max })
    }

    /// Whether the scale is wider than the values (their spread is under 1 %).
    fn widened(&self) -> bool {
        !self.log && (self.hi - self.lo) > (self.max - self.min)
    }

    /// A value's place on the scale, the coordinate of the colour bar (log10 on a log scale).
    fn coord(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }

    /// A value's position in [0, 1] on the ramp (NaN, grey, for a non-finite value).
    fn t(&self, v: f64) -> f64 {
        if !v.is_finite() {
            return f64::NAN;
        }
        let (a, b) = (self.coord(self.lo), self.coord(self.hi));
        if b > a { ((self.coord(v) - a) / (b - a)).clamp(0.0, 1.0) } else { 0.5 }
    }
}

/// The x axis's range over the points' [min, max]: itself when it has a width; around a single
/// x (one instance count in a throughput plot) a factor 2 either side (or ±1 at or below 0),
/// so the point lies inside the axes; [0, 1] when there is no point.
fn x_span(min: f64, max: f64) -> (f64, f64) {
    match (min.is_finite(), max > min) {
        (true, true) => (min, max),
        (true, false) if min > 0.0 => (0.5 * min, 2.0 * min),
        (true, false) => (min - 1.0, min + 1.0),
        _ => (0.0, 1.0),
    }
}

/// "39.06–39.29 arcsec, spread 0.59 %" (max/min for a factor of 2 or more; "all 35.1 arcsec"
/// when every value is the same) over finite values min ≤ max.
fn range_text(min: f64, max: f64, unit: Option<&str>) -> String {
    let u = unit.map_or(String::new(), |u| format!(" {u}"));
    let l = value_labels(&[min, max], 4, false);
    if max == min {
        return format!("all {}{u}", l[0]);
    }
    if min > 0.0 && max >= 2.0 * min {
        return format!("{}–{}{u}, max/min {}", l[0], l[1], sig_label(max / min, 2, true));
    }
    let spread = 100.0 * (max - min) / min.abs().max(max.abs());
    format!("{}–{}{u}, spread {} %", l[0], l[1], sig_label(spread, 2, true))
}

/// The label of the key point `v` among ticks `at` (labels `labels`), for a mesh formatter.
fn label_at(at: &[f64], labels: &[String], v: f64) -> String {
    at.iter()
        .zip(labels)
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map_or(String::new(), |(_, l)| l.clone())
}

/// A figure's header: the title and below it up to two lines of notes, centred.
fn draw_header<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    notes: &[String],
) -> Result<(), String> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    let w = area.dim_in_pixel().0 as i32;
    let centre = Pos::new(HPos::Center, VPos::Top);
    area.draw(&Text::new(
        title.to_string(),
        (w / 2, 6),
        ("sans-serif", 18).into_font().color(&BLACK).pos(centre),
    ))
    .map_err(e)?;
    for (i, n) in notes.iter().enumerate() {
        let style = ("sans-serif", 13).into_font().color(&BLACK.mix(0.8)).pos(centre);
        area.draw(&Text::new(n.clone(), (w / 2, 30 + 17 * i as i32), style)).map_err(e)?;
    }
    Ok(())
}

/// An axis of a line plot in its drawing coordinate (log10 of the value on a log axis): range,
/// ticks, labels and the suffix its title takes (an offset).
struct LineAxis {
    log: bool,
    lo: f64,
    hi: f64,
    at: Vec<f64>,
    labels: Vec<String>,
    title_suffix: String,
}

impl LineAxis {
    /// The axis of these finite values, padded by `pad` of the span; ticks at the values
    /// themselves where `at_values` (a few swept values), else nice ticks.
    fn of(values: &[f64], pad: f64, at_values: bool) -> LineAxis {
        let (min, max) =
            values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        let log = min > 0.0 && max >= LOG_RATIO * min;
        let c = |v: f64| if log { v.log10() } else { v };
        let (cmin, cmax) = (c(min), c(max));
        let mag = cmin.abs().max(cmax.abs());
        let half = if cmax - cmin > 1e-12 * mag {
            pad * (cmax - cmin)
        } else if mag > 0.0 {
            // Every value the same: a span of ±0.1 % about it.
            1e-3 * mag
        } else {
            0.5
        };
        let (lo, hi) = (cmin - half, cmax + half);
        if at_values {
            let mut v = values.to_vec();
            v.sort_by(f64::total_cmp);
            v.dedup();
            let labels = value_labels(&v, 3, true);
            return LineAxis {
                log,
                lo,
                hi,
                at: v.iter().map(|x| c(*x)).collect(),
                labels,
                title_suffix: String::new(),
            };
        }
        if log {
            let at = log_ticks(10f64.powf(lo), 10f64.powf(hi), 10);
            let labels = at.iter().map(|v| tick_label(*v)).collect();
            return LineAxis {
                log,
                lo,
                hi,
                at: at.iter().map(|v| v.log10()).collect(),
                labels,
                title_suffix: String::new(),
            };
        }
        let t = linear_ticks(lo, hi, 8);
        let title_suffix = if t.offset != 0.0 { format!(" − {}", t.offset_label) } else { String::new() };
        LineAxis { log, lo, hi, at: t.at, labels: t.labels, title_suffix }
    }

    fn coord(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }
}

/// The line plot of a criterion over swept parameter `ix`: the finite values joined in order
/// of the parameter, each marked; a non-finite value as a red × on an `inf` row above them; the
/// best point ringed in red; the header states the range and what the marks mean, and a plot
/// with no finite value says so.
fn draw_sweep_line<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &SweepFigure,
    ix: usize,
) -> Result<(), String> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let text = plot_font_available();
    let (header, body) = root.split_vertically(64);
    let mut order: Vec<usize> = (0..fig.points.len()).collect();
    order.sort_by(|&a, &b| fig.points[a][ix].total_cmp(&fig.points[b][ix]));
    let xs: Vec<f64> = fig.points.iter().map(|p| p[ix]).collect();
    let finite: Vec<f64> = fig.values.iter().copied().filter(|v| v.is_finite()).collect();
    let n_inf = fig.values.len() - finite.len();
    let (_, unit) = criterion_unit(fig.criterion);
    let mut x_distinct = xs.clone();
    x_distinct.sort_by(f64::total_cmp);
    x_distinct.dedup();
    let xa = LineAxis::of(if xs.is_empty() { &[0.0] } else { &xs }, 0.04, x_distinct.len() <= 12);
    let (mut ya, inf_y) = if finite.is_empty() {
        let a = LineAxis {
            log: false,
            lo: 0.0,
            hi: 1.0,
            at: vec![],
            labels: vec![],
            title_suffix: String::new(),
        };
        (a, 0.8)
    } else {
        let mut a = LineAxis::of(&finite, 0.08, false);
        let inf_y = a.hi + 0.08 * (a.hi - a.lo);
        if n_inf > 0 {
            a.hi += 0.16 * (a.hi - a.lo);
        }
        (a, inf_y)
    };
    if n_inf > 0 {
        ya.at.push(inf_y);
        ya.labels.push("inf".into());
    }
    let mut notes = Vec::new();
    let mut fixed: Vec<String> = Vec::new();
    for (i, n) in fig.names.iter().enumerate() {
        if i != ix
            && let Some(p) = fig.points.first()
        {
            fixed.push(format!("{n} = {}", sig_label(p[i], 6, true)));
        }
    }
    let mut line1 = if finite.is_empty() {
        "no finite value".to_string()
    } else {
        range_text(
            finite.iter().copied().fold(f64::INFINITY, f64::min),
            finite.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            unit,
        )
    };
    if !fixed.is_empty() {
        line1 += &format!("; fixed: {}", fixed.join(", "));
    }
    notes.push(line1);
    let mut line2 = match fig.best {
        Some(b) => format!("red ring: best, point {b}"),
        None => "no best point".to_string(),
    };
    if n_inf > 0 {
        line2 += &format!("; red × on the inf row: inf ({}) at {n_inf} point(s)", fig.inf_meaning);
    }
    notes.push(line2);
    if text {
        draw_header(&header, &format!("{} {}", fig.estimator.to_uppercase(), fig.criterion), &notes)?;
    }
    let mut b = ChartBuilder::on(&body);
    b.margin(10).margin_right(24);
    if text {
        b.x_label_area_size(44).y_label_area_size(84);
    }
    let mut chart = b
        .build_cartesian_2d(
            keyed(xa.lo, xa.hi, xa.at.clone(), text),
            keyed(ya.lo, ya.hi, ya.at.clone(), text),
        )
        .map_err(e)?;
    let fx = |v: &f64| label_at(&xa.at, &xa.labels, *v);
    let fy = |v: &f64| label_at(&ya.at, &ya.labels, *v);
    let x_title = format!("{}{}", fig.names[ix], if xa.log { " (log scale)" } else { "" });
    let y_title = format!(
        "{}{}{}",
        criterion_title(fig.criterion),
        ya.title_suffix,
        if ya.log { " (log scale)" } else { "" }
    );
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(BLACK.mix(0.12));
    if text {
        mesh.x_desc(&x_title)
            .y_desc(&y_title)
            .label_style(("sans-serif", 13))
            .x_label_formatter(&fx)
            .y_label_formatter(&fy);
    }
    mesh.draw().map_err(e)?;
    let colour = COLOURS[0];
    // Runs of consecutive finite values, each a polyline.
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut runs = Vec::new();
    for &k in &order {
        if fig.values[k].is_finite() {
            run.push((xa.coord(xs[k]), ya.coord(fig.values[k])));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    runs.push(run);
    for r in runs.into_iter().filter(|r| !r.is_empty()) {
        chart.draw_series(LineSeries::new(r.clone(), colour.stroke_width(2))).map_err(e)?;
        chart.draw_series(r.into_iter().map(|p| Circle::new(p, 4, colour.filled()))).map_err(e)?;
    }
    for (k, v) in fig.values.iter().enumerate() {
        if !v.is_finite() {
            chart
                .draw_series(std::iter::once(Cross::new((xa.coord(xs[k]), inf_y), 6, RED.stroke_width(2))))
                .map_err(e)?;
        }
    }
    if let Some(bk) = fig.best {
        let p = (xa.coord(xs[bk]), ya.coord(fig.values[bk]));
        chart.draw_series(std::iter::once(Circle::new(p, 9, RED.stroke_width(2)))).map_err(e)?;
    }
    if finite.is_empty() && text {
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let msg = format!("no finite value at any point: {}", fig.inf_meaning);
        let style =
            ("sans-serif", 16).into_font().color(&RED.mix(0.9)).pos(Pos::new(HPos::Center, VPos::Center));
        chart
            .plotting_area()
            .strip_coord_spec()
            .draw(&Text::new(msg, (w as i32 / 2, h as i32 / 2), style))
            .map_err(e)?;
    }
    root.present().map_err(e)
}

/// The colour bar of a heatmap: the ramp over the scale, ticks labelled in the criterion's
/// unit, the finite values' extremes marked where the scale is wider, and a grey `inf` swatch
/// with its meaning where some value is not finite.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: Option<&ColourScale>,
    fig: &SweepFigure,
    n_inf: usize,
    text: bool,
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    let (_, h) = area.dim_in_pixel();
    let (quantity, unit) = criterion_unit(fig.criterion);
    if text {
        let title = unit.unwrap_or(quantity).to_string();
        let title = if scale.is_some_and(|s| s.log) { format!("{title}, log") } else { title };
        area.draw(&Text::new(title, (10, 14), ("sans-serif", 13).into_font())).map_err(e)?;
    }
    if let Some(s) = scale {
        let (a, b) = (s.coord(s.lo), s.coord(s.hi));
        let (a, b) = if b > a { (a, b) } else { (a - 0.5, a + 0.5) };
        let (mut at, mut labels) = if s.log {
            let v = log_ticks(s.lo, s.hi, 8);
            (
                v.iter().map(|x| x.log10()).collect::<Vec<_>>(),
                v.iter().map(|x| tick_label(*x)).collect::<Vec<_>>(),
            )
        } else {
            let t = linear_ticks(a, b, 7);
            let l = if t.offset != 0.0 {
                t.labels.iter().map(|l| format!("{}+{l}", t.offset_label)).collect()
            } else {
                t.labels
            };
            (t.at, l)
        };
        // The scale's ends labelled, in place of ticks too near them.
        let ends = value_labels(&[s.lo, s.hi], 4, false);
        let near = |t: f64| (t - a).abs() < 0.07 * (b - a) || (t - b).abs() < 0.07 * (b - a);
        (at, labels) = at.into_iter().zip(labels).filter(|(t, _)| !near(*t)).unzip();
        at.extend([a, b]);
        labels.extend(ends);
        let mut cb = ChartBuilder::on(area);
        cb.margin_top(36).margin_bottom(if n_inf > 0 { 90 } else { 40 }).margin_left(10).margin_right(6);
        if text {
            cb.right_y_label_area_size(78);
        }
        let mut chart =
            cb.build_cartesian_2d(keyed(0.0, 1.0, vec![], text), keyed(a, b, at.clone(), text)).map_err(e)?;
        let fy = |v: &f64| label_at(&at, &labels, *v);
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh().disable_x_axis();
        if text {
            mesh.y_label_formatter(&fy).label_style(("sans-serif", 12));
        }
        mesh.draw().map_err(e)?;
        let n = 120;
        chart
            .draw_series((0..n).map(|i| {
                let (y0, y1) = (a + (b - a) * i as f64 / n as f64, a + (b - a) * (i + 1) as f64 / n as f64);
                Rectangle::new([(0.0, y0), (1.0, y1)], ramp((i as f64 + 0.5) / n as f64).filled())
            }))
            .map_err(e)?;
        if s.widened() {
            for v in [s.min, s.max] {
                let y = s.coord(v);
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(0.0, y), (1.0, y)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(e)?;
            }
        }
    }
    if n_inf > 0 || scale.is_none() {
        let y = h as i32 - 80;
        area.draw(&Rectangle::new([(10, y), (34, y + 16)], INF_GREY.filled())).map_err(e)?;
        area.draw(&Rectangle::new([(10, y), (34, y + 16)], BLACK.mix(0.5))).map_err(e)?;
        if text {
            area.draw(&Text::new("inf", (40, y + 1), ("sans-serif", 13).into_font())).map_err(e)?;
            let mut line = String::new();
            let mut lines = Vec::new();
            for w in fig.inf_meaning.split(' ') {
                if !line.is_empty() && line.len() + w.len() > 18 {
                    lines.push(std::mem::take(&mut line));
                }
                if !line.is_empty() {
                    line.push(' ');
                }
                line += w;
            }
            lines.push(line);
            for (i, l) in lines.into_iter().enumerate() {
                let style = ("sans-serif", 11).into_font().color(&BLACK.mix(0.8));
                area.draw(&Text::new(l, (10, y + 22 + 14 * i as i32), style)).map_err(e)?;
            }
        }
    }
    Ok(())
}

/// The heatmap of a criterion over swept parameters `ix` and `iy`: a grid's cells, ticks at
/// their centres labelled with the values (else, a Latin hypercube's points on linear axes),
/// coloured by [`ColourScale`] with a colour bar beside; a non-finite value grey and labelled
/// `inf`; the best point outlined in red; the header states the range and the scale.
fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &SweepFigure,
    ix: usize,
    iy: usize,
) -> Result<(), String> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let text = plot_font_available();
    let (header, body) = root.split_vertically(64);
    let (main, bar) = body.split_horizontally(body.dim_in_pixel().0 as i32 - 150);
    let values = fig.values;
    let scale = ColourScale::of(values);
    let n_inf = values.iter().filter(|v| !v.is_finite()).count();
    let (_, unit) = criterion_unit(fig.criterion);
    let colour =
        |v: f64| scale.as_ref().map_or(INF_GREY, |s| if v.is_finite() { ramp(s.t(v)) } else { INF_GREY });
    let dark = |v: f64| scale.as_ref().is_some_and(|s| v.is_finite() && s.t(v) < 0.45);
    let pts = fig.points;
    let mut xs: Vec<f64> = pts.iter().map(|p| p[ix]).collect();
    let mut ys: Vec<f64> = pts.iter().map(|p| p[iy]).collect();
    for v in [&mut xs, &mut ys] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    let cell = |p: &[f64]| {
        (xs.iter().position(|x| *x == p[ix]).unwrap_or(0), ys.iter().position(|y| *y == p[iy]).unwrap_or(0))
    };
    let mut cells: Vec<(usize, usize)> = pts.iter().map(|p| cell(p)).collect();
    cells.sort_unstable();
    cells.dedup();
    let grid = xs.len() * ys.len() == pts.len() && cells.len() == pts.len();
    let mut line1 = match &scale {
        None => format!("no finite value at any point: {}", fig.inf_meaning),
        Some(s) if s.log => format!("{}; colour: log scale", range_text(s.min, s.max, unit)),
        Some(s) if s.widened() => format!(
            "{} (under 1 %: the colour scale spans 1 %, the values' range marked on the bar)",
            range_text(s.min, s.max, unit)
        ),
        Some(s) => format!("{}; colour: linear", range_text(s.min, s.max, unit)),
    };
    let varying = (0..fig.names.len()).filter(|&i| pts.iter().any(|p| p[i] != pts[0][i])).count();
    let fixed: Vec<String> = (0..fig.names.len())
        .filter(|&i| pts.iter().all(|p| p[i] == pts[0][i]))
        .map(|i| format!("{} = {}", fig.names[i], sig_label(pts[0][i], 6, true)))
        .collect();
    if !fixed.is_empty() {
        line1 += &format!("; fixed: {}", fixed.join(", "));
    }
    let mut line2 = match fig.best {
        Some(b) => format!("{}: best, point {b}", if grid { "red outline" } else { "red ring" }),
        None => "no best point".into(),
    };
    if n_inf > 0 {
        line2 += &format!("; grey: inf ({}) at {n_inf} point(s)", fig.inf_meaning);
    }
    if varying > 2 {
        line2 += &format!("; axes: 2 of {varying} varied parameters (points may overlap)");
    }
    let notes = [line1, line2];
    if text {
        draw_header(&header, &format!("{} {}", fig.estimator.to_uppercase(), fig.criterion), &notes)?;
    }
    let mut b = ChartBuilder::on(&main);
    b.margin(10);
    if text {
        b.x_label_area_size(48).y_label_area_size(84);
    }
    let centred = Pos::new(HPos::Center, VPos::Center);
    if grid {
        let (nx, ny) = (xs.len(), ys.len());
        // At most about 12 labelled centres per axis.
        let centres = |n: usize| -> KeyedAxis {
            keyed(
                0.0,
                n as f64,
                (0..n).step_by(n.div_ceil(12).max(1)).map(|i| i as f64 + 0.5).collect(),
                text,
            )
        };
        let mut chart = b.build_cartesian_2d(centres(nx), centres(ny)).map_err(e)?;
        let (xl, yl) = (value_labels(&xs, 3, true), value_labels(&ys, 3, true));
        let xf = |v: &f64| xl.get(v.floor() as usize).cloned().unwrap_or_default();
        let yf = |v: &f64| yl.get(v.floor() as usize).cloned().unwrap_or_default();
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh();
        if text {
            mesh.x_desc(&fig.names[ix])
                .y_desc(&fig.names[iy])
                .x_label_formatter(&xf)
                .y_label_formatter(&yf)
                .label_style(("sans-serif", 12));
        }
        mesh.draw().map_err(e)?;
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let (cw, ch) = (w as f64 / nx as f64, h as f64 / ny as f64);
        let labels = value_labels(values, 4, false);
        for (k, p) in pts.iter().enumerate() {
            let (i, j) = cell(p);
            let (i, j) = (i as f64, j as f64);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(i, j), (i + 1.0, j + 1.0)],
                    colour(values[k]).filled(),
                )))
                .map_err(e)?;
            if text && cw >= 40.0 && ch >= 16.0 {
                let (label, c) = if values[k].is_finite() {
                    (labels[k].clone(), if dark(values[k]) { WHITE } else { BLACK })
                } else {
                    ("inf".to_string(), BLACK)
                };
                let size = if cw >= 70.0 { 13 } else { 10 };
                let style = ("sans-serif", size).into_font().color(&c).pos(centred);
                chart.draw_series(std::iter::once(Text::new(label, (i + 0.5, j + 0.5), style))).map_err(e)?;
            }
        }
        if let Some(bk) = fig.best {
            let (i, j) = cell(&pts[bk]);
            let (i, j) = (i as f64, j as f64);
            let (dx, dy) = ((3.0 / cw).min(0.2), (3.0 / ch).min(0.2));
            let (x0, y0, x1, y1) = (i + dx, j + dy, i + 1.0 - dx, j + 1.0 - dy);
            // A path, not a rectangle: the SVG backend draws a rectangle's outline 1 px wide.
            let outline = vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)];
            chart.draw_series(std::iter::once(PathElement::new(outline, RED.stroke_width(3)))).map_err(e)?;
        }
    } else {
        let axis = |v: &[f64]| {
            let (a, b) = (v[0], v[v.len() - 1]);
            let d = if b > a { 0.05 * (b - a) } else { 0.5 * a.abs().max(1.0) };
            let t = linear_ticks(a - d, b + d, 8);
            (a - d, b + d, t)
        };
        let ((x0, x1, tx), (y0, y1, ty)) = (axis(&xs), axis(&ys));
        let mut chart = b
            .build_cartesian_2d(keyed(x0, x1, tx.at.clone(), text), keyed(y0, y1, ty.at.clone(), text))
            .map_err(e)?;
        let xf = |v: &f64| label_at(&tx.at, &tx.labels, *v);
        let yf = |v: &f64| label_at(&ty.at, &ty.labels, *v);
        let title = |n: &str, t: &Ticks| {
            if t.offset != 0.0 { format!("{n} − {}", t.offset_label) } else { n.to_string() }
        };
        let (x_title, y_title) = (title(&fig.names[ix], &tx), title(&fig.names[iy], &ty));
        let mut mesh = chart.configure_mesh();
        mesh.bold_line_style(BLACK.mix(0.1));
        if text {
            mesh.x_desc(&x_title)
                .y_desc(&y_title)
                .x_label_formatter(&xf)
                .y_label_formatter(&yf)
                .label_style(("sans-serif", 12));
        }
        mesh.draw().map_err(e)?;
        for (k, p) in pts.iter().enumerate() {
            let at = (p[ix], p[iy]);
            chart.draw_series(std::iter::once(Circle::new(at, 7, colour(values[k]).filled()))).map_err(e)?;
            if !values[k].is_finite() {
                chart.draw_series(std::iter::once(Cross::new(at, 4, BLACK.stroke_width(1)))).map_err(e)?;
            }
        }
        if let Some(bk) = fig.best {
            let at = (pts[bk][ix], pts[bk][iy]);
            chart.draw_series(std::iter::once(Circle::new(at, 11, RED.stroke_width(2)))).map_err(e)?;
        }
    }
    draw_colour_bar(&bar, scale.as_ref(), fig, n_inf, text)?;
    root.present().map_err(e)
}

/// A sweep plot of one criterion over the parameters that vary: a line over one (or the
/// first, if none varies); over two or more, a heatmap of the first two. Writes SVG and PNG;
/// returns the files (none for a sweep without parameters).
pub fn sweep_plot(dir: &Path, stem: &str, fig: &SweepFigure) -> anyhow::Result<Vec<String>> {
    if fig.names.is_empty() || fig.points.is_empty() {
        return Ok(vec![]);
    }
    let varying: Vec<usize> =
        (0..fig.names.len()).filter(|&i| fig.points.iter().any(|p| p[i] != fig.points[0][i])).collect();
    match varying.as_slice() {
        [ix, iy, ..] => write_svg_png!(dir, stem, (860, 640), |root| draw_heatmap(root, fig, *ix, *iy)),
        one => {
            let ix = one.first().copied().unwrap_or(0);
            write_svg_png!(dir, stem, (760, 500), |root| draw_sweep_line(root, fig, ix))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{
        ColourScale, SweepFigure, criterion_unit, linear_ticks, log_tick_label, plot_font_available,
        range_text, sweep_plot, tick_label, value_labels, x_span,
    };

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

    /// Every label distinct and within half a step of its tick (`v − offset` for an offset).
    fn check_ticks(lo: f64, hi: f64) -> super::Ticks {
        let t = linear_ticks(lo, hi, 8);
        assert!(t.at.len() >= 2, "{lo}..{hi}: {t:?}");
        let mut l = t.labels.clone();
        l.dedup();
        assert_eq!(l.len(), t.labels.len(), "{lo}..{hi}: {t:?}");
        let step = t.at[1] - t.at[0];
        for (at, label) in t.at.iter().zip(&t.labels) {
            let v: f64 = label.parse().unwrap();
            assert!((v + t.offset - at).abs() <= 0.5 * step, "{lo}..{hi}: {label} at {at}");
            assert!(*at >= lo && *at <= hi, "{at} in {lo}..{hi}");
        }
        t
    }

    #[test]
    fn sweep_tick_labels_tell_a_tiny_spread_apart() {
        // The short labels of the campaign plots cannot: 39.1 and 39.1.
        assert_eq!(tick_label(39.08), tick_label(39.12));
        let t = check_ticks(39.06, 39.29);
        assert_eq!((t.offset, t.labels[0].as_str()), (0.0, "39.10"));
        check_ticks(39.0601, 39.0605);
        check_ticks(-0.003, 0.004);
        check_ticks(2e-7, 3e-7);
        check_ticks(0.0, 1.0);
        // More than six significant digits: labels of v − offset, the offset in the axis title.
        let t = check_ticks(1e6, 1e6 + 0.5);
        assert_eq!((t.offset, t.offset_label.as_str()), (1e6, "1000000.0"));
        assert_eq!(t.labels[..2], ["0.0", "0.1"]);
        let t = check_ticks(39.06, 39.06 + 1e-6);
        assert!(t.offset > 39.0 && t.offset_label.starts_with("39.06"), "{t:?}");
        assert_eq!(t.labels[..2], ["0", "2e-7"]);
        // One value: one tick.
        assert_eq!(linear_ticks(35.0, 35.0, 8).labels, ["35"]);
        // Values near each other get the digits that tell them apart.
        assert_eq!(value_labels(&[39.0601, 39.0602, 39.0601], 3, true), ["39.0601", "39.0602", "39.0601"]);
        assert_eq!(value_labels(&[0.003, 0.03, 0.3], 3, true), ["0.003", "0.03", "0.3"]);
        assert_eq!(value_labels(&[34.1, 35.12, f64::INFINITY], 4, false), ["34.10", "35.12", "inf"]);
    }

    #[test]
    fn sweep_colour_scale_is_linear_and_widened_for_a_tiny_spread() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // 0.59 % spread: linear over 1 % of the value about the midpoint, not the full ramp.
        let s = ColourScale::of(&[39.06, 39.29, 39.2, f64::INFINITY]).unwrap();
        assert!(!s.log && s.widened());
        assert!(close(s.hi - s.lo, 0.01 * 39.29) && close(s.lo + s.hi, 39.06 + 39.29), "{s:?}");
        let (t0, t1) = (s.t(39.06), s.t(39.29));
        assert!(t0 > 0.2 && t0 < 0.21 && t1 > 0.79 && t1 < 0.8, "{t0} {t1}");
        assert!(s.t(f64::INFINITY).is_nan());
        assert_eq!(range_text(s.min, s.max, Some("arcsec")), "39.06–39.29 arcsec, spread 0.59 %");
        // 3 %: linear over the values.
        let s = ColourScale::of(&[34.1, 35.12, 34.5]).unwrap();
        assert!(!s.log && !s.widened() && s.t(34.1) == 0.0 && s.t(35.12) == 1.0, "{s:?}");
        // A factor of 10 or more: log.
        let s = ColourScale::of(&[2.0, 40.0, 80f64.sqrt()]).unwrap();
        assert!(s.log && close(s.t(80f64.sqrt()), 0.5));
        assert_eq!(range_text(2.0, 40.0, None), "2.000–40.00, max/min 20");
        // Zeros: linear from 0; values of both signs: linear.
        let s = ColourScale::of(&[0.0, 0.0]).unwrap();
        assert!((s.lo, s.hi) == (0.0, 1.0) && s.t(0.0) == 0.0);
        assert!(!ColourScale::of(&[-1.0, 5.0]).unwrap().log);
        assert!(ColourScale::of(&[f64::INFINITY, f64::NAN]).is_none());
    }

    #[test]
    fn sweep_criterion_units() {
        assert_eq!(criterion_unit("att_rms_mean_arcsec"), ("att_rms_mean", Some("arcsec")));
        assert_eq!(criterion_unit("convergence_median_s"), ("convergence_median", Some("s")));
        assert_eq!(criterion_unit("divergence_rate"), ("divergence_rate", None));
    }

    #[test]
    fn a_single_x_lies_inside_its_axis() {
        let (lo, hi) = x_span(256.0, 256.0);
        assert!(lo < 256.0 && 256.0 < hi, "{lo} {hi}");
        let (lo, hi) = x_span(-3.0, -3.0);
        assert!(lo < -3.0 && -3.0 < hi);
        assert_eq!(x_span(1.0, 5.0), (1.0, 5.0));
        assert_eq!(x_span(f64::INFINITY, f64::NEG_INFINITY), (0.0, 1.0));
    }

    #[test]
    fn sweep_plots_render_lines_heatmaps_and_infinite_values() {
        let dir = tempfile::tempdir().unwrap();
        let names: Vec<String> = ["a.k", "a.phi", "a.c"].map(String::from).to_vec();
        let inf = f64::INFINITY;
        let grid: Vec<Vec<f64>> =
            [0.003, 0.03, 0.3].iter().flat_map(|k| [1e-3, 3e-3, 1e-2].map(|p| vec![*k, p, 1.0])).collect();
        let tiny = [inf, inf, inf, 39.06, 39.1, 39.29, 39.2, 39.21, 39.22];
        let line: Vec<Vec<f64>> = [0.003, 0.01, 0.03, 0.1, 0.3].map(|k| vec![k, 1e-3, 1.0]).to_vec();
        let lhs: Vec<Vec<f64>> =
            (0..6).map(|i| vec![0.01 + 0.05 * i as f64, 0.01 - 0.0015 * i as f64, i as f64]).collect();
        // Stem, points, values, best.
        type Case<'a> = (&'a str, &'a [Vec<f64>], Vec<f64>, Option<usize>);
        let cases: [Case; 5] = [
            ("grid", &grid, tiny.to_vec(), Some(3)),
            ("grid_inf", &grid, vec![inf; 9], None),
            ("line", &line, vec![inf, 1e6 + 0.3, 1e6 + 0.1, 1e6 + 0.2, inf], Some(2)),
            ("line_inf", &line, vec![inf; 5], None),
            ("lhs", &lhs, vec![3.0, 30.0, inf, 7.0, 12.0, 300.0], Some(0)),
        ];
        for (stem, points, values, best) in cases {
            let fig = SweepFigure {
                names: &names,
                points,
                values: &values,
                estimator: "smo",
                criterion: "att_rms_mean_arcsec",
                inf_meaning: "every run diverged",
                best,
            };
            let files = sweep_plot(dir.path(), stem, &fig).unwrap();
            assert_eq!(files, [format!("plots/{stem}.svg"), format!("plots/{stem}.png")]);
            let svg = std::fs::read_to_string(dir.path().join(&files[0])).unwrap();
            assert!(std::fs::metadata(dir.path().join(&files[1])).unwrap().len() > 1000);
            if plot_font_available() {
                assert!(svg.contains("att_rms_mean") && svg.contains("inf"), "{stem}");
                match stem {
                    "grid" => assert!(svg.contains("spread 0.59 %") && svg.contains("39.06"), "{stem}"),
                    "line" => assert!(svg.contains("− 1000000.10"), "{stem}"),
                    "grid_inf" | "line_inf" => assert!(svg.contains("no finite value"), "{stem}"),
                    _ => {}
                }
            }
        }
    }
}
