//! The plots of a run, after the paper's figures: coordinates of the tether
//! points against time (figs. 5-6), tether shapes at chosen times (figs.
//! 7-8), total energy against time (fig. 9); for a run with a rigid body on
//! an orbit also the tether in the body's orbital frame and the libration
//! angles against time. Each is drawn once per backend, as PNG (bitmap) and
//! SVG.
//!
//! Text is rendered with the DejaVu Sans font embedded in the binary and
//! registered with plotters' `ab_glyph` support, so plots come out the same on
//! a machine without any system fonts (no fontconfig, no font files).

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::{body, OutputError};
use crate::record::{Outcome, RunRecord, Sample};

/// DejaVu Sans (licence in `assets/DejaVuSans.LICENSE`).
static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
const FONT_FAMILY: &str = "sans-serif";

/// Register the embedded font under the family names plotters asks for.
/// Idempotent; every plotting entry point calls it.
pub fn register_fonts() -> Result<(), OutputError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        for family in ["sans-serif", "serif", "monospace"] {
            plotters::style::register_font(family, FontStyle::Normal, FONT)
                .map_err(|_| format!("the embedded font is not a valid font for `{family}`"))?;
        }
        Ok(())
    })
    .clone()
    .map_err(|message| OutputError::Plot {
        path: "DejaVuSans.ttf".into(),
        message,
    })
}

/// Drawing errors of any backend, as text.
trait Msg<T> {
    fn msg(self) -> Result<T, String>;
}
impl<T, E: std::fmt::Display> Msg<T> for Result<T, E> {
    fn msg(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

/// A figure drawable on any plotters backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draw `fig` into `<stem>.png` and `<stem>.svg`; returns the file names.
fn save<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Vec<String>, OutputError> {
    let png = format!("{stem}.png");
    let svg = format!("{stem}.svg");
    let fail = |name: &str| {
        let path = dir.join(name);
        move |message| OutputError::Plot { path, message }
    };
    {
        let path = dir.join(&png);
        let root = BitMapBackend::new(&path, fig.size()).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present().msg())
            .map_err(fail(&png))?;
    }
    {
        let path = dir.join(&svg);
        let root = SVGBackend::new(&path, fig.size()).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present().msg())
            .map_err(fail(&svg))?;
    }
    Ok(vec![png, svg])
}

/// Draw the three plots into `dir`; returns the names of the files written.
pub(super) fn write_plots(
    r: &RunRecord,
    dir: &Path,
    shape_times: &[f64],
) -> Result<Vec<String>, OutputError> {
    register_fonts()?;
    let chains = chains(r);
    let mut names = save(&Coordinates { r, chains: &chains }, dir, "coordinates")?;
    let shapes = Shapes {
        r,
        chains: &chains,
        samples: shape_samples(&r.samples, shape_times),
    };
    names.extend(save(&shapes, dir, "shapes")?);
    names.extend(save(&EnergyPlot { r }, dir, "energy")?);
    if body::has_body(r) && body::has_orbit(r) {
        let shapes = OrbitalShape {
            r,
            chains: &chains,
            samples: orbital_shape_samples(&r.samples, shape_times),
        };
        names.extend(save(&shapes, dir, "orbital-shape")?);
        let librations = body::librations(r);
        if !librations.is_empty() {
            names.extend(save(&LibrationPlot { r, librations }, dir, "libration")?);
        }
    }
    Ok(names)
}

// ---------------------------------------------------------------- helpers

const TITLE: i32 = 28;
const AXIS_TITLE: i32 = 22;
const TICKS: i32 = 18;
const LEGEND: i32 = 18;
const MARGIN: u32 = 14;
const X_LABELS: u32 = 56;
const Y_LABELS: u32 = 104;

fn font(size: i32) -> TextStyle<'static> {
    (FONT_FAMILY, size).into_font().color(&BLACK)
}

/// Coordinate `c` of point `p` (0 for components the model lacks).
fn comp(r: &RunRecord, xs: &[f64], p: usize, c: usize) -> f64 {
    if c < r.dimensions {
        xs[p * r.dimensions + c]
    } else {
        0.0
    }
}

/// Values too large to place on an axis (a run blowing up) are left out
/// like NaN.
fn plottable(v: f64) -> bool {
    v.is_finite() && v.abs() < 1e150
}

/// Axis range covering the plottable values, padded; never empty.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| plottable(*v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= 1e-12 * scale || hi == lo {
        let pad = if scale == 0.0 { 1.0 } else { 0.05 * scale };
        return (lo - pad, hi + pad);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}
/// The chart type of every panel: f64 against f64.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A panel in the house style: margins, label areas, light grid, tick labels
/// and axis titles, optionally a caption.
/// The house-style legend of a panel, in `corner`.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    corner: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(corner)
        .label_font(font(LEGEND))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .msg()
}

fn axes<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, Shift>,
    caption: Option<&str>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, String> {
    let mut builder = ChartBuilder::on(panel);
    builder
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS);
    if let Some(c) = caption {
        builder.caption(c, font(LEGEND));
    }
    let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).msg()?;
    let (tx, ty) = (ticker(x0, x1), ticker(y0, y1));
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&tx)
        .y_label_formatter(&ty)
        .label_style(font(TICKS))
        .axis_desc_style(font(AXIS_TITLE))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .msg()?;
    Ok(chart)
}

/// An axis range `(lo, hi)`.
type Span = (f64, f64);

/// Equal aspect for a panel drawn with [`axes`]: stretch the range whose
/// metres per pixel are fewer, after measuring the plotting area that layout
/// leaves.
fn equal_aspect<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<(Span, Span), String> {
    let (w, h) = {
        let probe = ChartBuilder::on(panel)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .msg()?;
        probe.plotting_area().dim_in_pixel()
    };
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let per_px = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    Ok((
        (cx - 0.5 * per_px * w, cx + 0.5 * per_px * w),
        (cy - 0.5 * per_px * h, cy + 0.5 * per_px * h),
    ))
}

/// Tick label formatter for an axis spanning `lo..hi`: as many digits as
/// the tick spacing needs, exponent form for tiny or huge magnitudes.
fn ticker(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    // finer than any tick spacing plotters picks; trailing zeros are trimmed
    let step = ((hi - lo) / 20.0).abs().max(f64::MIN_POSITIVE);
    let big = lo.abs().max(hi.abs());
    let sci = !(1e-3..1e5).contains(&big);
    move |v: &f64| {
        let v = *v;
        if v.abs() < step * 1e-6 {
            return "0".into();
        }
        if sci {
            let digits = ((v.abs() / step).log10().ceil()).clamp(1.0, 8.0) as usize;
            let s = format!("{v:.digits$e}");
            // 1.50e-9 → 1.5e-9
            match s.split_once('e') {
                Some((m, e)) if m.contains('.') => {
                    format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
                }
                _ => s,
            }
        } else {
            let decimals = (-step.log10()).ceil().clamp(0.0, 10.0) as usize;
            let s = format!("{v:.decimals$}");
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        }
    }
}

/// Colour at `f` in 0..=1 along a viridis-like ramp (stopping short of its
/// pale yellow, which is hard to see on white).
fn ramp(f: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (200.0, 200.0, 30.0),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = f * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let u = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * u).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn fraction(i: usize, n: usize) -> f64 {
    if n <= 1 {
        0.0
    } else {
        i as f64 / (n - 1) as f64
    }
}

/// Split a curve at unplottable points so a NaN never becomes a line to the
/// corner.
fn finite_runs(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for (x, y) in points {
        if plottable(x) && plottable(y) {
            runs.last_mut().expect("never empty").push((x, y));
        } else if !runs.last().expect("never empty").is_empty() {
            runs.push(Vec::new());
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

/// Draw one curve (possibly in several finite runs); the first run carries
/// the legend entry if `label` is given.
fn curve<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: impl Iterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: Option<String>,
) -> Result<(), String> {
    let mut label = label;
    for run in finite_runs(points) {
        let series = chart.draw_series(LineSeries::new(run, style)).msg()?;
        if let Some(text) = label.take() {
            series
                .label(text)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    Ok(())
}

/// The corner of the plotting range `x0..x1 × y0..y1` where the fewest of
/// `points` fall, for the legend box.
fn legend_corner(
    points: impl Iterator<Item = (f64, f64)>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    // a legend box covers about this fraction of the width and height
    let (fx, fy) = (0.25, 0.4);
    let mut count = [0usize; 4]; // UL, UR, LL, LR
    for (x, y) in points {
        let (u, v) = ((x - x0) / (x1 - x0), (y - y0) / (y1 - y0));
        let (left, right) = (u <= fx, u >= 1.0 - fx);
        let (low, high) = (v <= fy, v >= 1.0 - fy);
        count[0] += usize::from(left && high);
        count[1] += usize::from(right && high);
        count[2] += usize::from(left && low);
        count[3] += usize::from(right && low);
    }
    // ties go to the upper right, then upper left, …
    let best = [1, 0, 3, 2]
        .into_iter()
        .min_by_key(|&i| count[i])
        .expect("four corners");
    [
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::LowerLeft,
        SeriesLabelPosition::LowerRight,
    ][best]
        .clone()
}

/// Polylines of point indices following the elements in record order: an
/// element continues the current line when it starts where the last ended.
/// Without element ends, the points in record order.
fn chains(r: &RunRecord) -> Vec<Vec<usize>> {
    if r.element_ends.is_empty() {
        return vec![(0..r.point_names.len()).collect()];
    }
    let mut chains: Vec<Vec<usize>> = Vec::new();
    for &(a, b) in &r.element_ends {
        match chains.last_mut() {
            Some(c) if c.last() == Some(&a) => c.push(b),
            _ => chains.push(vec![a, b]),
        }
    }
    chains
}

/// Points in tether order (along the chains), then any not on a chain.
fn tether_order(r: &RunRecord, chains: &[Vec<usize>]) -> Vec<usize> {
    let mut seen = vec![false; r.point_names.len()];
    let mut order = Vec::new();
    for p in chains
        .iter()
        .flatten()
        .copied()
        .chain(0..r.point_names.len())
    {
        if !seen[p] {
            seen[p] = true;
            order.push(p);
        }
    }
    order
}

/// Whether point `p` moves at all over the record (anchors do not).
fn moves(r: &RunRecord, p: usize) -> bool {
    let d = r.dimensions;
    let Some(first) = r.samples.first() else {
        return false;
    };
    let x0 = &first.positions[p * d..(p + 1) * d];
    r.samples.iter().any(|s| {
        s.positions[p * d..(p + 1) * d] != *x0
            || s.velocities[p * d..(p + 1) * d].iter().any(|v| *v != 0.0)
    })
}

fn outcome_note(r: &RunRecord) -> String {
    match &r.outcome {
        Outcome::Completed => String::new(),
        Outcome::Diverged { t, .. } => format!(" (run diverged at t = {t} s)"),
        Outcome::Interrupted { t } => format!(" (run interrupted at t = {t} s)"),
    }
}

/// The sample nearest to each requested time, in time order, without
/// repeats; five spread evenly over the run when none are requested.
pub(crate) fn shape_samples(samples: &[Sample], times: &[f64]) -> Vec<usize> {
    let n = samples.len();
    if n == 0 {
        return vec![];
    }
    let mut picked: Vec<usize> = if times.is_empty() {
        (0..5).map(|k| k * (n - 1) / 4).collect()
    } else {
        times
            .iter()
            .filter(|t| t.is_finite())
            .filter_map(|&t| {
                (0..n).min_by(|&a, &b| {
                    (samples[a].t - t)
                        .abs()
                        .total_cmp(&(samples[b].t - t).abs())
                })
            })
            .collect()
    };
    picked.sort_unstable();
    picked.dedup();
    picked
}

/// A sample time for a legend: at most four decimals, no trailing zeros
/// (output times accumulate rounding, 2.0000000000000004 is "2").
fn short_time(t: f64) -> String {
    let s = format!("{t:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

// ------------------------------------------------------------ coordinates

/// x(t), y(t) (and z(t) in 3-D) of every point that moves, one panel per
/// coordinate, coloured along the tether.
struct Coordinates<'a> {
    r: &'a RunRecord,
    chains: &'a [Vec<usize>],
}

impl Figure for Coordinates<'_> {
    fn size(&self) -> (u32, u32) {
        if self.r.dimensions == 3 {
            (1200, 1150)
        } else {
            (1200, 800)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let r = self.r;
        root.fill(&WHITE).msg()?;
        let title = format!(
            "{}: coordinates of the tether points{}",
            r.model,
            outcome_note(r)
        );
        let body = root.titled(&title, font(TITLE)).msg()?;
        let mut points: Vec<usize> = tether_order(r, self.chains)
            .into_iter()
            .filter(|&p| moves(r, p))
            .collect();
        if points.is_empty() {
            points = tether_order(r, self.chains);
        }
        let n_panels = r.dimensions.clamp(2, 3);
        let (t0, t1) = range(r.samples.iter().map(|s| s.t));
        let panels = body.split_evenly((n_panels, 1));
        for (c, panel) in panels.iter().enumerate() {
            let (lo, hi) = range(
                r.samples
                    .iter()
                    .flat_map(|s| points.iter().map(move |&p| comp(r, &s.positions, p, c))),
            );
            let y_desc = format!("{} (m)", AXIS_NAMES[c]);
            let mut chart = axes(panel, None, (t0, t1), (lo, hi), "t (s)", &y_desc)?;
            let n = points.len();
            for (i, &p) in points.iter().enumerate() {
                // name every point when few, else the two ends of the ramp
                let label =
                    (c == 0 && (n <= 6 || i == 0 || i + 1 == n)).then(|| r.point_names[p].clone());
                let style = ramp(fraction(i, n)).stroke_width(2);
                curve(
                    &mut chart,
                    r.samples.iter().map(|s| (s.t, comp(r, &s.positions, p, c))),
                    style,
                    label,
                )?;
            }
            if c == 0 && n > 0 {
                let corner = legend_corner(
                    r.samples.iter().flat_map(|s| {
                        points
                            .iter()
                            .map(move |&p| (s.t, comp(r, &s.positions, p, c)))
                    }),
                    (t0, t1),
                    (lo, hi),
                );
                legend(&mut chart, corner)?;
            }
        }
        Ok(())
    }
}

// ----------------------------------------------------------------- shapes

/// The tether at a few times: y against x (and z against x in 3-D), equal
/// scales on both axes, points joined element by element.
struct Shapes<'a> {
    r: &'a RunRecord,
    chains: &'a [Vec<usize>],
    samples: Vec<usize>,
}

impl Figure for Shapes<'_> {
    fn size(&self) -> (u32, u32) {
        if self.r.dimensions == 3 {
            (1600, 800)
        } else {
            (1200, 800)
        }
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let r = self.r;
        root.fill(&WHITE).msg()?;
        let title = format!(
            "{}: tether shapes{}{}",
            r.model,
            if r.dimensions == 3 {
                " (projections)"
            } else {
                ""
            },
            outcome_note(r)
        );
        let body = root.titled(&title, font(TITLE)).msg()?;
        let views: &[usize] = if r.dimensions == 3 { &[1, 2] } else { &[1] };
        let panels = body.split_evenly((1, views.len()));
        let shown: Vec<&Sample> = self.samples.iter().map(|&i| &r.samples[i]).collect();
        for (&v, panel) in views.iter().zip(&panels) {
            let coords = |c: usize| {
                shown.iter().flat_map(move |s| {
                    (0..r.point_names.len()).map(move |p| comp(r, &s.positions, p, c))
                })
            };
            let ((x0, x1), (y0, y1)) = equal_aspect(panel, range(coords(0)), range(coords(v)))?;

            let y_desc = format!("{} (m)", AXIS_NAMES[v]);
            let mut chart = axes(panel, None, (x0, x1), (y0, y1), "x (m)", &y_desc)?;
            let n = shown.len();
            for (i, s) in shown.iter().enumerate() {
                let color = ramp(fraction(i, n));
                let style = color.stroke_width(2);
                let mut label = Some(format!("t = {} s", short_time(s.t)));
                for chain in self.chains {
                    let pts = chain
                        .iter()
                        .map(|&p| (comp(r, &s.positions, p, 0), comp(r, &s.positions, p, v)));
                    curve(&mut chart, pts, style, label.take())?;
                }
                let nodes: Vec<(f64, f64)> = (0..r.point_names.len())
                    .map(|p| (comp(r, &s.positions, p, 0), comp(r, &s.positions, p, v)))
                    .filter(|&(x, y)| plottable(x) && plottable(y))
                    .collect();
                chart
                    .draw_series(
                        nodes
                            .into_iter()
                            .map(|xy| Circle::new(xy, 3, color.filled())),
                    )
                    .msg()?;
            }
            if n > 0 {
                let corner = legend_corner(
                    shown.iter().flat_map(|s| {
                        (0..r.point_names.len()).map(move |p| {
                            (comp(r, &s.positions, p, 0), comp(r, &s.positions, p, v))
                        })
                    }),
                    (x0, x1),
                    (y0, y1),
                );
                legend(&mut chart, corner)?;
            }
        }
        Ok(())
    }
}

// ----------------------------------------------------------------- energy

/// Top: total energy (less the work of external forces) minus its initial
/// value; bottom: its parts.
struct EnergyPlot<'a> {
    r: &'a RunRecord,
}

impl Figure for EnergyPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let r = self.r;
        root.fill(&WHITE).msg()?;
        let e0 = r.samples.first().map(Sample::total).unwrap_or(0.0);
        let title = format!(
            "{}: total energy E = kinetic + elastic + gravity − work{}",
            r.model,
            outcome_note(r)
        );
        let body = root.titled(&title, font(TITLE)).msg()?;
        let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 / 2);
        let (t0, t1) = range(r.samples.iter().map(|s| s.t));

        // drift
        let drift: Vec<(f64, f64)> = r.samples.iter().map(|s| (s.t, s.total() - e0)).collect();
        let (lo, hi) = range(drift.iter().map(|p| p.1));
        let caption = format!(
            "E − E(0), E(0) = {} J;  audit over all steps: max |E − E(0)| = {:.2e} J at t = {} s",
            super::format_f64(e0),
            r.audit.max_abs_drift,
            short_time(r.audit.max_drift_time)
        );
        let mut chart = axes(
            &top,
            Some(&caption),
            (t0, t1),
            (lo, hi),
            "t (s)",
            "E − E(0) (J)",
        )?;
        curve(&mut chart, drift.into_iter(), BLACK.stroke_width(2), None)?;

        // parts
        type Part = (&'static str, fn(&Sample) -> f64, RGBColor);
        let parts: [Part; 5] = [
            ("kinetic", |s| s.energy.kinetic, RGBColor(31, 119, 180)),
            ("elastic", |s| s.energy.elastic, RGBColor(214, 39, 40)),
            ("gravity", |s| s.energy.gravity, RGBColor(44, 160, 44)),
            ("− work", |s| -s.work, RGBColor(148, 103, 189)),
            ("total", Sample::total, BLACK),
        ];
        let (lo, hi) = range(
            r.samples
                .iter()
                .flat_map(|s| parts.iter().map(move |(_, f, _)| f(s))),
        );
        let mut chart = axes(&bottom, None, (t0, t1), (lo, hi), "t (s)", "energy (J)")?;
        let corner = legend_corner(
            r.samples
                .iter()
                .flat_map(|s| parts.iter().map(move |(_, f, _)| (s.t, f(s)))),
            (t0, t1),
            (lo, hi),
        );
        for (name, f, color) in parts {
            curve(
                &mut chart,
                r.samples.iter().map(|s| (s.t, f(s))),
                color.stroke_width(2),
                Some(name.to_string()),
            )?;
        }
        legend(&mut chart, corner)?;
        Ok(())
    }
}

// ---------------------------------------------------------- orbital shape

/// The samples whose shapes `orbital-shape` draws: those of the shape times
/// when they pick at least two, else eight spread evenly over the run.
pub(crate) fn orbital_shape_samples(samples: &[Sample], times: &[f64]) -> Vec<usize> {
    let picked = if times.is_empty() {
        Vec::new()
    } else {
        shape_samples(samples, times)
    };
    if picked.len() >= 2 {
        return picked;
    }
    let n = samples.len();
    if n == 0 {
        return picked;
    }
    let mut even: Vec<usize> = (0..8).map(|k| k * (n - 1) / 7).collect();
    even.dedup();
    even
}

/// The tethers in the orbital frame of the body at a few times, relative to
/// its reference point `O`: radial (up, away from the Earth) against
/// along-track, and against cross-track; equal scales.
struct OrbitalShape<'a> {
    r: &'a RunRecord,
    chains: &'a [Vec<usize>],
    samples: Vec<usize>,
}

impl Figure for OrbitalShape<'_> {
    fn size(&self) -> (u32, u32) {
        (1600, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let r = self.r;
        root.fill(&WHITE).msg()?;
        let title = format!(
            "{}: {} in the orbital frame, relative to the body's point O{}",
            r.model,
            if body::tethers(r).len() > 1 {
                "tethers"
            } else {
                "tether"
            },
            outcome_note(r)
        );
        let body_area = root.titled(&title, font(TITLE)).msg()?;
        // orbital coordinates (radial, along, cross) of every point, per shown sample
        let shown: Vec<(f64, Vec<[f64; 3]>)> = self
            .samples
            .iter()
            .map(|&i| {
                let s = &r.samples[i];
                let f = body::frame(s);
                let xs = (0..r.point_names.len())
                    .map(|p| f.coords(body::point(s, p)))
                    .collect();
                (s.t, xs)
            })
            .collect();
        let views = [(1, "along-track (m)"), (2, "cross-track (m)")];
        let panels = body_area.split_evenly((1, views.len()));
        for ((h, x_desc), panel) in views.into_iter().zip(&panels) {
            let xy = |x: &[f64; 3]| (x[h], x[0]);
            let all = || {
                shown
                    .iter()
                    .flat_map(|(_, xs)| xs.iter().map(xy))
                    .chain(std::iter::once((0.0, 0.0)))
            };
            let ((x0, x1), (y0, y1)) =
                equal_aspect(panel, range(all().map(|p| p.0)), range(all().map(|p| p.1)))?;
            let mut chart = axes(panel, None, (x0, x1), (y0, y1), x_desc, "radial (m)")?;
            let n = shown.len();
            for (i, (t, xs)) in shown.iter().enumerate() {
                let color = ramp(fraction(i, n));
                let style = color.stroke_width(2);
                let mut label = Some(format!("t = {} s", short_time(*t)));
                for chain in self.chains {
                    curve(
                        &mut chart,
                        chain.iter().map(|&p| xy(&xs[p])),
                        style,
                        label.take(),
                    )?;
                }
                let nodes: Vec<(f64, f64)> = xs
                    .iter()
                    .map(xy)
                    .filter(|&(x, y)| plottable(x) && plottable(y))
                    .collect();
                chart
                    .draw_series(
                        nodes
                            .into_iter()
                            .map(|xy| Circle::new(xy, 3, color.filled())),
                    )
                    .msg()?;
            }
            let origin = BLACK.stroke_width(2);
            chart
                .draw_series(std::iter::once(Cross::new((0.0, 0.0), 7, origin)))
                .msg()?
                .label("O")
                .legend(move |(x, y)| Cross::new((x + 12, y), 6, origin));
            let corner = legend_corner(all(), (x0, x1), (y0, y1));
            legend(&mut chart, corner)?;
        }
        Ok(())
    }
}

// -------------------------------------------------------------- libration

/// Top: in-plane (pitch) angle of each tether's chord against time; bottom:
/// its out-of-plane (roll) angle.
struct LibrationPlot<'a> {
    r: &'a RunRecord,
    librations: Vec<body::Libration>,
}

/// An angle axis range of at least 0.01° (rounding noise stays flat).
fn angle_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = range(values);
    const MIN_SPAN: f64 = 0.01;
    if hi - lo >= MIN_SPAN {
        return (lo, hi);
    }
    let c = 0.5 * (lo + hi);
    (c - 0.5 * MIN_SPAN, c + 0.5 * MIN_SPAN)
}

impl Figure for LibrationPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let r = self.r;
        root.fill(&WHITE).msg()?;
        let title = format!(
            "{}: libration of the {} in the orbital frame{}",
            r.model,
            if self.librations.len() > 1 {
                "tether chords"
            } else {
                "tether chord"
            },
            outcome_note(r)
        );
        let body_area = root.titled(&title, font(TITLE)).msg()?;
        let (top, bottom) = body_area.split_vertically(body_area.dim_in_pixel().1 / 2);
        let (t0, t1) = range(r.samples.iter().map(|s| s.t));
        let n = self.librations.len();
        let reference = if self.librations.iter().all(|l| l.toward_earth) {
            "the nadir (−radial)"
        } else if self.librations.iter().all(|l| !l.toward_earth) {
            "the zenith (+radial)"
        } else {
            "the local vertical"
        };
        let panels = [
            (
                &top,
                0,
                format!("in-plane (pitch) angle from {reference}, positive along-track"),
                "in-plane (°)",
            ),
            (
                &bottom,
                1,
                "out-of-plane (roll) angle, positive toward the orbit normal".to_string(),
                "out-of-plane (°)",
            ),
        ];
        for (panel, k, caption, y_desc) in panels {
            let (lo, hi) = angle_range(
                self.librations
                    .iter()
                    .flat_map(|l| l.rows.iter().map(move |row| row[k])),
            );
            let mut chart = axes(panel, Some(&caption), (t0, t1), (lo, hi), "t (s)", y_desc)?;
            for (i, l) in self.librations.iter().enumerate() {
                let color = if n == 1 { BLACK } else { ramp(fraction(i, n)) };
                let label = format!(
                    "{} ({} → {}){}",
                    l.tether.name,
                    r.point_names[l.tether.from],
                    r.point_names[l.tether.to],
                    if reference == "the local vertical" {
                        if l.toward_earth {
                            ", from nadir"
                        } else {
                            ", from zenith"
                        }
                    } else {
                        ""
                    }
                );
                curve(
                    &mut chart,
                    r.samples.iter().zip(&l.rows).map(|(s, row)| (s.t, row[k])),
                    color.stroke_width(2),
                    Some(label),
                )?;
            }
            let corner = legend_corner(
                self.librations.iter().flat_map(|l| {
                    r.samples
                        .iter()
                        .zip(&l.rows)
                        .map(move |(s, row)| (s.t, row[k]))
                }),
                (t0, t1),
                (lo, hi),
            );
            legend(&mut chart, corner)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends_and_middle() {
        assert_eq!(ramp(0.0), RGBColor(68, 1, 84));
        assert_eq!(ramp(1.0), RGBColor(200, 200, 30));
        assert_eq!(ramp(0.5), RGBColor(33, 145, 140));
        assert_eq!(ramp(f64::NAN), ramp(0.0));
    }

    #[test]
    fn ticks_resolve_their_spacing() {
        let t = ticker(0.0, 12.0);
        assert_eq!(t(&2.0), "2");
        assert_eq!(t(&1.5), "1.5");
        let t = ticker(-3e-9, 3e-9);
        assert_eq!(t(&1.5e-9), "1.5e-9");
        assert_eq!(t(&0.0), "0");
        let t = ticker(-36000.0, 1000.0);
        assert_eq!(t(&-30000.0), "-30000");
        let t = ticker(0.0, 2e5);
        assert_eq!(t(&1.5e5), "1.5e5");
    }

    #[test]
    fn legend_times() {
        assert_eq!(short_time(2.0000000000000004), "2");
        assert_eq!(short_time(0.25), "0.25");
        assert_eq!(short_time(1.23456), "1.2346");
    }

    #[test]
    fn legend_goes_where_the_curves_are_not() {
        let rising = (0..100).map(|i| (f64::from(i), f64::from(i)));
        let corner = legend_corner(rising, (0.0, 99.0), (0.0, 99.0));
        assert!(
            matches!(corner, SeriesLabelPosition::UpperLeft),
            "{corner:?}"
        );
        let high = (0..100).map(|i| (f64::from(i), 90.0));
        let corner = legend_corner(high, (0.0, 99.0), (0.0, 99.0));
        assert!(
            matches!(corner, SeriesLabelPosition::LowerRight),
            "{corner:?}"
        );
    }

    #[test]
    fn runs_split_at_nan() {
        let pts = [
            (0.0, 1.0),
            (1.0, f64::NAN),
            (2.0, 2.0),
            (3.0, 3.0),
            (4.0, 1e200),
        ];
        assert_eq!(
            finite_runs(pts.into_iter()),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(range([0.0, 0.0].into_iter()), (-1.0, 1.0));
        let (lo, hi) = range([5.0].into_iter());
        assert!(lo < 5.0 && hi > 5.0);
        assert_eq!(range([f64::NAN].into_iter()), (0.0, 1.0));
    }
}
