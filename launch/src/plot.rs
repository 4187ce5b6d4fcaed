//! `uwbnav plot` and the campaign plots, drawn with plotters as PNG and SVG.
//!
//! Text needs a TrueType font; plotters' `ab_glyph` renderer takes one from memory, so no
//! fontconfig is needed: the first of `$UWBNAV_FONT` and the usual DejaVu / Liberation paths
//! is loaded (Debian: `apt-get install fonts-dejavu-core`, which `.ci/run` installs).
//!
//! Every chart is set up by one [`Frame`] (caption, margin, label areas, mesh, axis
//! descriptions, label font) and closes with one [`legend`] style, and a figure of several
//! panels lists what differs between them in a table drawn by [`each_panel`]: a figure says
//! only what is its own, and the figures keep one look.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail};
use montecarlo::analysis::select;
use montecarlo::campaign::{Analysis, Campaign};
use montecarlo::rows::Row;
use nalgebra::Vector2;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use uwbnav_types::{LaunchFile, Potential};

use crate::scenario;

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Load a font for plotters once.
fn ensure_font() -> Result<()> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut candidates: Vec<PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("UWBNAV_FONT") {
            candidates.push(PathBuf::from(p));
        }
        candidates.extend(FONT_PATHS.iter().map(PathBuf::from));
        for p in &candidates {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no TrueType font found for the plots (tried $UWBNAV_FONT and {}); install \
             fonts-dejavu-core or set UWBNAV_FONT to a .ttf file",
            FONT_PATHS.join(", ")
        ))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Draw the same figure as `stem.png` and `stem.svg`.
macro_rules! render {
    ($stem:expr, $size:expr, |$root:ident| $body:expr) => {{
        ensure_font()?;
        let stem: &Path = $stem;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
            $body.map_err(|e| anyhow!("{}: {e}", png.display()))?;
            $root
                .present()
                .map_err(|e| anyhow!("{}: {e}", png.display()))?;
        }
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
            $body.map_err(|e| anyhow!("{}: {e}", svg.display()))?;
            $root
                .present()
                .map_err(|e| anyhow!("{}: {e}", svg.display()))?;
        }
        Ok::<(), anyhow::Error>(())
    }};
}

/// One line of a line chart: name, points, colour, dashed.
type Series = (String, Vec<(f64, f64)>, RGBColor, bool);

type DResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart of these figures: x and y in metres, seconds, conditions...
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What the background of a chart shows.
#[derive(Clone, Copy)]
enum Grid<'a> {
    /// The mesh both ways.
    Lines,
    /// No mesh (a heat map fills its area).
    Blank,
    /// Categories at the integers of x, named by these labels; the mesh across only.
    Categories(&'a [String]),
}

/// The frame every chart of this module is drawn in: caption, margin, label areas, mesh,
/// axis descriptions and label font. Built in one place so that the figures look alike and
/// a change of style is made once; the constructors are the two looks the figures use, the
/// setters the few departures from them.
struct Frame<'a> {
    title: &'a str,
    title_px: u32,
    margin: u32,
    y_label_area: u32,
    x_desc: Option<&'a str>,
    y_desc: &'a str,
    label_px: u32,
    grid: Grid<'a>,
}

impl<'a> Frame<'a> {
    /// A chart of quantities: caption 18 px, labels 13 px, the mesh both ways.
    fn new(title: &'a str, x_desc: &'a str, y_desc: &'a str) -> Self {
        Self {
            title,
            title_px: 18,
            margin: 10,
            y_label_area: 60,
            x_desc: Some(x_desc),
            y_desc,
            label_px: 13,
            grid: Grid::Lines,
        }
    }

    /// A chart over named categories: caption 17 px, labels 12 px, no x description.
    fn categories(title: &'a str, labels: &'a [String], y_desc: &'a str) -> Self {
        Self {
            title_px: 17,
            x_desc: None,
            label_px: 12,
            grid: Grid::Categories(labels),
            ..Self::new(title, "", y_desc)
        }
    }

    fn margin(self, margin: u32) -> Self {
        Self { margin, ..self }
    }

    fn y_label_area(self, y_label_area: u32) -> Self {
        Self {
            y_label_area,
            ..self
        }
    }

    fn x_desc(self, x_desc: &'a str) -> Self {
        Self {
            x_desc: Some(x_desc),
            ..self
        }
    }

    fn without_mesh(self) -> Self {
        Self {
            grid: Grid::Blank,
            ..self
        }
    }

    /// The chart on `area` over `x` × `y`, its mesh and axes drawn.
    fn draw<'b, DB: DrawingBackend>(
        &self,
        area: &'b DrawingArea<DB, Shift>,
        x: std::ops::Range<f64>,
        y: std::ops::Range<f64>,
    ) -> Result<Chart<'b, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
        let mut chart = ChartBuilder::on(area)
            .caption(self.title, ("sans-serif", self.title_px))
            .margin(self.margin)
            .x_label_area_size(40)
            .y_label_area_size(self.y_label_area)
            .build_cartesian_2d(x, y)?;
        let names = match self.grid {
            Grid::Categories(labels) => labels,
            _ => &[],
        };
        let category = |x: &f64| category_label(names, *x);
        let mut mesh = chart.configure_mesh();
        match self.grid {
            Grid::Lines => {}
            Grid::Blank => {
                mesh.disable_mesh();
            }
            Grid::Categories(labels) => {
                mesh.disable_x_mesh()
                    .x_labels(labels.len().max(1))
                    .x_label_formatter(&category);
            }
        }
        if let Some(d) = self.x_desc {
            mesh.x_desc(d);
        }
        mesh.y_desc(self.y_desc)
            .label_style(("sans-serif", self.label_px))
            .draw()?;
        Ok(chart)
    }
}

/// The legend of every chart: the series' labels in a white, nearly opaque box with a black
/// border (at plotters' default place unless `at`).
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    at: Option<SeriesLabelPosition>,
) -> DResult<DB> {
    let mut labels = chart.configure_series_labels();
    if let Some(at) = at {
        labels.position(at);
    }
    labels
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
}

/// The left and right halves of a figure.
fn halves<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>) -> [DrawingArea<DB, Shift>; 2] {
    let (a, b) = root.split_horizontally(root.dim_in_pixel().0 as i32 / 2);
    [a, b]
}

/// Draw panel `k` of a figure with `draw(panel, k)`, each in turn, stopping at the first
/// error.
fn each_panel<DB: DrawingBackend, T>(
    panels: &[DrawingArea<DB, Shift>],
    mut draw: impl FnMut(
        &DrawingArea<DB, Shift>,
        usize,
    ) -> Result<T, DrawingAreaErrorKind<DB::ErrorType>>,
) -> DResult<DB> {
    for (k, panel) in panels.iter().enumerate() {
        draw(panel, k)?;
    }
    Ok(())
}

/// A perceptually ordered colour map (viridis, 5 stops, linear in between), `t` in [0, 1].
fn colour(t: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + f * (q as f64 - p as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Width of a heat map's colour bar with its labels, pixels.
const HEATMAP_BAR: u32 = 110;

/// The image size whose plotting area, after `extra` pixels of labels, caption, margins and
/// colour bar (width, height), has the aspect `w / h` of the area drawn, so metres are as long
/// across as up. The plotting area's long side is 900 px, its short side at least 240 px (a
/// longer side then, up to 1600 px: beyond that the aspect gives way).
fn fit_size(w: f64, h: f64, extra: (u32, u32)) -> (u32, u32) {
    let aspect = if w > 0.0 && h > 0.0 && (w / h).is_finite() {
        w / h
    } else {
        1.0
    };
    let (long, short_min, long_max) = (900.0, 240.0, 1600.0);
    let (pw, ph) = if aspect >= 1.0 {
        let ph = (long / aspect).max(short_min);
        ((ph * aspect).min(long_max), ph)
    } else {
        let pw = (long * aspect).max(short_min);
        (pw, (pw / aspect).min(long_max))
    };
    (pw.round() as u32 + extra.0, ph.round() as u32 + extra.1)
}

/// A heat map of `z[j][i]` over `xs[i]`, `ys[j]` (cell centres) with a colour bar. Returns
/// the plotting area's size in pixels.
#[allow(clippy::too_many_arguments)]
fn heatmap<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    xs: &[f64],
    ys: &[f64],
    z: &[Vec<f64>],
    unit: &str,
    marks: &[(f64, f64, &str)],
) -> Result<(u32, u32), DrawingAreaErrorKind<DB::ErrorType>> {
    let (main, bar) = area.split_horizontally(area.dim_in_pixel().0 as i32 - HEATMAP_BAR as i32);
    let finite: Vec<f64> = z
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let half = |v: &[f64]| {
        if v.len() > 1 {
            (v[1] - v[0]).abs() / 2.0
        } else {
            0.5
        }
    };
    let (hx, hy) = (half(xs), half(ys));
    let x0 = xs.iter().copied().fold(f64::INFINITY, f64::min) - hx;
    let x1 = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max) + hx;
    let y0 = ys.iter().copied().fold(f64::INFINITY, f64::min) - hy;
    let y1 = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max) + hy;
    let mut chart = Frame::new(title, xlabel, ylabel)
        .margin(8)
        .y_label_area(55)
        .without_mesh()
        .draw(&main, x0..x1, y0..y1)?;
    let plot_px = chart.plotting_area().dim_in_pixel();
    chart.draw_series(ys.iter().enumerate().flat_map(|(j, &y)| {
        xs.iter().enumerate().map(move |(i, &x)| {
            let v = z[j][i];
            let c = if v.is_finite() {
                colour((v - lo) / (hi - lo))
            } else {
                RGBColor(200, 200, 200)
            };
            Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], c.filled())
        })
    }))?;
    for &(x, y, label) in marks {
        chart.draw_series([
            Circle::new((x, y), 5, WHITE.filled()),
            Circle::new((x, y), 5, BLACK.stroke_width(1)),
        ])?;
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (x, y),
            ("sans-serif", 13).into_font().color(&WHITE),
        )))?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(36)
        .margin_bottom(48)
        .margin_right(8)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(unit)
        .label_style(("sans-serif", 12))
        .draw()?;
    let n = 64;
    cb.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour((k as f64 + 0.5) / n as f64).filled(),
        )
    }))?;
    Ok(plot_px)
}

/// A line chart with several named series sharing `x`.
fn lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    at: SeriesLabelPosition,
) -> DResult<DB> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (x0, x1) = min_max(pts.iter().map(|p| p.0));
    let (_, y1) = min_max(pts.iter().map(|p| p.1));
    let mut chart = Frame::new(title, xlabel, ylabel).draw(area, x0..x1, 0.0..y1 * 1.08)?;
    // Solid series first, dashed ones over them, so that a dashed curve lying on a solid one
    // stays visible (its gaps show the solid colour); the dashed series' markers are rings
    // around the solid series' dots, so coinciding points show both.
    let order = series
        .iter()
        .filter(|s| !s.3)
        .chain(series.iter().filter(|s| s.3));
    for (name, data, c, dashed) in order {
        let c = *c;
        let data: Vec<(f64, f64)> = data.iter().copied().filter(|p| p.1.is_finite()).collect();
        if *dashed {
            chart
                .draw_series(DashedLineSeries::new(data.clone(), 8, 6, c.stroke_width(2)))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new([(0, 0), (7, 0)], c.stroke_width(2))
                        + PathElement::new([(13, 0), (20, 0)], c.stroke_width(2))
                        + Circle::new((10, 0), 5, c.stroke_width(2))
                });
            chart.draw_series(data.iter().map(|&p| Circle::new(p, 5, c.stroke_width(2))))?;
        } else {
            chart
                .draw_series(LineSeries::new(data.clone(), c.stroke_width(2)))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new([(0, 0), (20, 0)], c.stroke_width(2))
                        + Circle::new((10, 0), 3, c.filled())
                });
            chart.draw_series(data.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
        }
    }
    legend(&mut chart, Some(at))
}

/// The largest difference of two curves relative to the largest |y| of either, when they have
/// the same abscissae (`None` when they cannot be compared: empty, other lengths or x).
fn relative_gap(a: &[(f64, f64)], b: &[(f64, f64)]) -> Option<f64> {
    if a.is_empty() || a.len() != b.len() || a.iter().zip(b).any(|(p, q)| p.0 != q.0) {
        return None;
    }
    let scale = a
        .iter()
        .chain(b)
        .map(|p| p.1.abs())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let mut gap = 0.0f64;
    for (p, q) in a.iter().zip(b) {
        if p.1 == q.1 {
            continue;
        }
        if !(p.1.is_finite() && q.1.is_finite()) {
            return None;
        }
        gap = gap.max((p.1 - q.1).abs() / scale);
    }
    Some(gap)
}

/// Two curves coincide on a chart when they differ by at most 0.1 % of the largest |y| of
/// either: well under a pixel on a 400 px tall chart.
fn coincide(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    relative_gap(a, b).is_some_and(|g| g <= 1e-3)
}

/// A Fig. 5 panel title, saying when TM and GM coincide (or nearly: within 2 %), so the
/// reader does not look for a missing curve.
fn fig5_title(base: &str, tm: &[(f64, f64)], gm: &[(f64, f64)]) -> String {
    match relative_gap(tm, gm) {
        _ if coincide(tm, gm) => format!("{base}: TM and GM coincide"),
        Some(g) if g <= 0.02 => format!("{base}: TM and GM within {:.1} %", 100.0 * g),
        _ => base.to_string(),
    }
}

fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    (lo, hi)
}

/// Box-and-whisker plot: one box per label, from the 7 box figures of each.
fn boxes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    items: &[(String, [f64; 7], f64)],
) -> DResult<DB> {
    let y1 = items
        .iter()
        .map(|(_, b, _)| b[5])
        .filter(|v| v.is_finite())
        .fold(0.1f64, f64::max);
    let n = items.len().max(1);
    let labels: Vec<String> = items.iter().map(|i| i.0.clone()).collect();
    let mut chart = Frame::categories(title, &labels, ylabel)
        .x_desc(xlabel)
        .y_label_area(55)
        .draw(area, -0.5..(n as f64 - 0.5), 0.0..y1 * 1.1)?;
    let blue = RGBColor(31, 119, 180);
    for (k, (_, b, mean)) in items.iter().enumerate() {
        let x = k as f64;
        if !b.iter().all(|v| v.is_finite()) {
            continue;
        }
        // the box (filled, then outlined), the median, the whiskers and their caps
        let quartiles = [(x - 0.3, b[2]), (x + 0.3, b[4])];
        chart.draw_series([
            Rectangle::new(quartiles, blue.mix(0.35).filled()),
            Rectangle::new(quartiles, blue.stroke_width(1)),
        ])?;
        chart.draw_series([
            PathElement::new([(x - 0.3, b[3]), (x + 0.3, b[3])], BLACK.stroke_width(2)),
            PathElement::new([(x, b[1]), (x, b[2])], BLACK),
            PathElement::new([(x, b[4]), (x, b[5])], BLACK),
            PathElement::new([(x - 0.15, b[1]), (x + 0.15, b[1])], BLACK),
            PathElement::new([(x - 0.15, b[5]), (x + 0.15, b[5])], BLACK),
        ])?;
        if mean.is_finite() {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (x, *mean),
                5,
                RED.filled(),
            )))?;
        }
    }
    chart.draw_series(DashedLineSeries::new(
        vec![(-0.5, 1.0), (n as f64 - 0.5, 1.0)],
        6,
        4,
        RED.mix(0.6).stroke_width(1),
    ))?;
    Ok(())
}

/// Grouped bars: for each group label, one bar per series.
/// The label of the category at integer position `x` of a categorical axis (empty between
/// categories and outside them).
fn category_label(labels: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
        labels[i as usize].clone()
    } else {
        String::new()
    }
}

fn bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    ylabel: &str,
    groups: &[String],
    series: &[(String, Vec<f64>, RGBColor)],
) -> DResult<DB> {
    let y1 = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold(1e-6f64, f64::max);
    let n = groups.len().max(1);
    let mut chart = Frame::categories(title, groups, ylabel).draw(
        area,
        -0.5..(n as f64 - 0.5),
        0.0..y1 * 1.15,
    )?;
    let w = 0.8 / series.len().max(1) as f64;
    for (s, (name, vals, c)) in series.iter().enumerate() {
        let c = *c;
        chart
            .draw_series(
                vals.iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(g, v)| {
                        let x = g as f64 - 0.4 + s as f64 * w;
                        Rectangle::new([(x, 0.0), (x + w * 0.9, *v)], c.filled())
                    }),
            )?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
    }
    legend(&mut chart, None)
}

/// One panel of bars: title, y description, series (name, one value per group, colour).
type BarPanel<'a> = (&'a str, &'a str, Vec<(String, Vec<f64>, RGBColor)>);

/// A figure of bar charts over the same groups, its panels side by side.
fn bar_figure(stem: &Path, size: (u32, u32), groups: &[String], panels: &[BarPanel]) -> Result<()> {
    render!(stem, size, |root| {
        each_panel(&root.split_evenly((1, panels.len())), |area, k| {
            let (title, ylabel, series) = &panels[k];
            bars(area, title, ylabel, groups, series)
        })
    })
}

/// A figure of the position RMSE per group, two series: the first in the TM colour, the
/// second in the GM colour.
fn rmse_bars(
    stem: &Path,
    size: (u32, u32),
    title: &str,
    groups: &[String],
    [(a, va), (b, vb)]: [(&str, Vec<f64>); 2],
) -> Result<()> {
    let series = vec![(a.into(), va, TM_COLOUR), (b.into(), vb, GM_COLOUR)];
    bar_figure(stem, size, groups, &[(title, "RMSE xy [m]", series)])
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or(f64::NAN)
}

fn labels(c: &Campaign, axis: &str) -> Vec<String> {
    c.axis(axis)
        .map(|i| c.axes[i].levels.iter().map(|l| l.label.clone()).collect())
        .unwrap_or_default()
}

const TM_COLOUR: RGBColor = RGBColor(214, 39, 40);
const GM_COLOUR: RGBColor = RGBColor(31, 119, 180);

/// The plots of a campaign, from its rows, into `dir`. Returns the files written.
pub fn campaign_plots(c: &Campaign, rows: &[Row], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut written = Vec::new();
    let mut out = |stem: &str| {
        let p = dir.join(stem);
        written.push(p.with_extension("png"));
        written.push(p.with_extension("svg"));
        p
    };
    match c.spec.analysis {
        Analysis::TmVsGm => {
            let noise = labels(c, "noise");
            let series = |pot: &str, f: fn(&Row) -> f64| -> Vec<(f64, f64)> {
                noise
                    .iter()
                    .enumerate()
                    .filter_map(|(i, n)| {
                        select(c, rows, &[("noise", n), ("potential", pot)])
                            .first()
                            .map(|r| ((i + 1) as f64, f(r)))
                    })
                    .collect()
            };
            let xlabel = format!(
                "noise condition 1..{} (σρ 0.01→0.1 m, σv = σω 0.001→0.2)",
                noise.len()
            );
            let (tm_xy, gm_xy) = (
                series("tm", |r| r.stats.rmse_xy),
                series("gm", |r| r.stats.rmse_xy),
            );
            let (tm_th, gm_th) = (
                series("tm", |r| r.stats.rmse_theta),
                series("gm", |r| r.stats.rmse_theta),
            );
            let title_xy = fig5_title("Fig. 5-a: position RMSE", &tm_xy, &gm_xy);
            let title_th = fig5_title("Fig. 5-b: heading RMSE", &tm_th, &gm_th);
            // the paper's Fig. 5: TM dashed, GM solid
            let tm_name = "TM: trace minimisation, Tr N (eq. 16)";
            let gm_name = "GM: GDOP minimisation (eq. 25)";
            let panels = [
                (title_xy, "RMSE xy [m]", tm_xy, gm_xy),
                (title_th, "RMSE θ [rad]", tm_th, gm_th),
            ];
            let stem = out("fig5-tm-vs-gm");
            render!(&stem, (1200, 480), |root| {
                each_panel(&halves(&root), |area, k| {
                    let (title, ylabel, tm, gm) = &panels[k];
                    lines(
                        area,
                        title,
                        &xlabel,
                        ylabel,
                        &[
                            (tm_name.into(), tm.clone(), TM_COLOUR, true),
                            (gm_name.into(), gm.clone(), GM_COLOUR, false),
                        ],
                        // the RMSE grows with the noise: the upper left is empty
                        SeriesLabelPosition::UpperLeft,
                    )
                })
            })?;
        }
        Analysis::AlphaExp => {
            let phis: Vec<f64> = labels(c, "phi").iter().map(|s| num(s)).collect();
            let taus: Vec<f64> = labels(c, "tau").iter().map(|s| num(s)).collect();
            for layout in labels(c, "layout") {
                for target in labels(c, "target") {
                    let grid = |f: fn(&Row) -> f64| -> Vec<Vec<f64>> {
                        labels(c, "tau")
                            .iter()
                            .map(|t| {
                                labels(c, "phi")
                                    .iter()
                                    .map(|p| {
                                        select(
                                            c,
                                            rows,
                                            &[
                                                ("layout", &layout),
                                                ("target", &target),
                                                ("phi", p),
                                                ("tau", t),
                                            ],
                                        )
                                        .first()
                                        .map_or(f64::NAN, |r| f(r))
                                    })
                                    .collect()
                            })
                            .collect()
                    };
                    let mean = grid(|r| r.stats.final_error_mean);
                    let var = grid(|r| r.stats.final_error_var);
                    let panels = [("mean final distance", mean, "m"), ("variance", var, "m²")];
                    let stem = out(&format!("alpha-exp-{layout}-target-{target}"));
                    render!(&stem, (1200, 520), |root| {
                        each_panel(&halves(&root), |area, k| {
                            let (what, z, unit) = &panels[k];
                            heatmap(
                                area,
                                &format!("{layout}, target {target}: {what}"),
                                "φ",
                                "τ",
                                &phis,
                                &taus,
                                z,
                                unit,
                                &[],
                            )
                        })
                    })?;
                }
            }
        }
        Analysis::AlphaInfo => {
            let zetas = labels(c, "zeta");
            // the row of a condition of this campaign's four axes
            let at = |layout: &str, target: &str, noise: &str, zeta: &str| {
                select(
                    c,
                    rows,
                    &[
                        ("layout", layout),
                        ("target", target),
                        ("noise", noise),
                        ("zeta", zeta),
                    ],
                )
                .first()
                .copied()
            };
            for layout in labels(c, "layout") {
                for target in labels(c, "target") {
                    let items = |noise: &str| -> Vec<(String, [f64; 7], f64)> {
                        zetas
                            .iter()
                            .filter_map(|z| {
                                at(&layout, &target, noise, z).map(|r| {
                                    (z.clone(), r.stats.final_error_box, r.stats.final_error_mean)
                                })
                            })
                            .collect()
                    };
                    let stem = out(&format!("alpha-info-box-{layout}-target-{target}"));
                    render!(&stem, (1200, 480), |root| {
                        each_panel(&halves(&root), |area, k| {
                            let noise = ["medium", "high"][k];
                            boxes(
                                area,
                                &format!("Fig. 10: {layout}, target {target}, {noise} noise"),
                                "ζ",
                                "final distance to target [m]",
                                &items(noise),
                            )
                        })
                    })?;
                }
            }
            let palette = [
                RGBColor(214, 39, 40),
                RGBColor(31, 119, 180),
                RGBColor(44, 160, 44),
                RGBColor(148, 103, 189),
            ];
            let curves = |noise: &str, f: fn(&Row) -> f64| {
                let mut s = Vec::new();
                let mut k = 0;
                for layout in labels(c, "layout") {
                    for target in labels(c, "target") {
                        let pts = zetas
                            .iter()
                            .filter_map(|z| at(&layout, &target, noise, z).map(|r| (num(z), f(r))))
                            .collect();
                        s.push((
                            format!("{layout}, target {target}"),
                            pts,
                            palette[k % palette.len()],
                            false,
                        ));
                        k += 1;
                    }
                }
                s
            };
            const POSITION_STD: &str = "worst sqrt(Tr Ξ) along path [m]";
            const HEADING_STD: &str = "worst σθ along path [rad]";
            let position: fn(&Row) -> f64 = |r| r.stats.max_std_xy;
            let heading: fn(&Row) -> f64 = |r| r.stats.max_std_theta;
            let panels = [
                (
                    "Fig. 11-a: position std, medium noise",
                    "medium",
                    POSITION_STD,
                    position,
                ),
                (
                    "Fig. 11-b: heading std, medium noise",
                    "medium",
                    HEADING_STD,
                    heading,
                ),
                (
                    "Fig. 11-c: position std, high noise",
                    "high",
                    POSITION_STD,
                    position,
                ),
                (
                    "Fig. 11-d: heading std, high noise",
                    "high",
                    HEADING_STD,
                    heading,
                ),
            ];
            let stem = out("alpha-info-std");
            render!(&stem, (1200, 900), |root| {
                each_panel(&root.split_evenly((2, 2)), |area, k| {
                    let (title, noise, ylabel, f) = panels[k];
                    lines(
                        area,
                        title,
                        "ζ",
                        ylabel,
                        &curves(noise, f),
                        SeriesLabelPosition::MiddleRight,
                    )
                })
            })?;
        }
        Analysis::Optimality => {
            let mut groups = Vec::new();
            let (mut gx, mut ax, mut gc, mut ac) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for r in rows {
                groups.push(r.labels.join(" / "));
                let x = r.reference;
                gx.push(x.map_or(f64::NAN, |x| x.px.max(x.py)));
                ax.push(r.stats.max_std_x.max(r.stats.max_std_y));
                gc.push(x.map_or(f64::NAN, |x| x.cost));
                ac.push(r.stats.path_cost);
            }
            let series = |graph: Vec<f64>, apf: Vec<f64>| {
                vec![
                    ("graph optimum".to_string(), graph, GM_COLOUR),
                    ("APF (mean of runs)".to_string(), apf, TM_COLOUR),
                ]
            };
            bar_figure(
                &out("table1-optimality"),
                (1200, 480),
                &groups,
                &[
                    (
                        "Table I: worst-case position std",
                        "max(σx, σy) [m]",
                        series(gx, ax),
                    ),
                    ("path cost ∫ Tr Ξ ds", "cost [m³]", series(gc, ac)),
                ],
            )?;
        }
        Analysis::Experiment => {
            let mut groups = Vec::new();
            let (mut o, mut n) = (Vec::new(), Vec::new());
            for speed in labels(c, "speed") {
                for target in labels(c, "target") {
                    groups.push(format!("{speed} m/s, {target}"));
                    let g = |p: &str| {
                        select(
                            c,
                            rows,
                            &[("speed", &speed), ("path", p), ("target", &target)],
                        )
                        .first()
                        .map_or(f64::NAN, |r| r.stats.rmse_xy)
                    };
                    o.push(g("optimal"));
                    n.push(g("non-optimal"));
                }
            }
            let stem = out("table2-experiment");
            let title = "Table II in simulation: position RMSE";
            let series = [("optimal (TM)", o), ("non-optimal (straight)", n)];
            rmse_bars(&stem, (1000, 480), title, &groups, series)?;
        }
        Analysis::TdmaAlignment => {
            let pairs = montecarlo::analysis::tdma_pairs(c, rows);
            let groups: Vec<String> = pairs.iter().map(|(s, _, _)| format!("{s} m/s")).collect();
            let on: Vec<f64> = pairs.iter().map(|p| p.1).collect();
            let off: Vec<f64> = pairs.iter().map(|p| p.2).collect();
            let stem = out("tdma-alignment");
            let series = [
                ("aligned to the epoch", on),
                ("stacked (paper's baseline)", off),
            ];
            rmse_bars(
                &stem,
                (800, 480),
                "TDMA sweep: position RMSE",
                &groups,
                series,
            )?;
        }
        Analysis::None => {
            let items: Vec<(String, [f64; 7], f64)> = rows
                .iter()
                .map(|r| {
                    (
                        r.index.to_string(),
                        r.stats.final_error_box,
                        r.stats.final_error_mean,
                    )
                })
                .collect();
            let stem = out("final-error");
            render!(&stem, (1000, 480), |root| {
                boxes(
                    &root,
                    "final distance to the goal per condition",
                    "condition",
                    "m",
                    &items,
                )
            })?;
        }
    }
    Ok(written)
}

/// Draw plots.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Fig. 3: the uncertainty potential Ṽ over the area, with the anchors, start and goal.
    Field {
        /// Launch file (default: launch/hall-40m.toml).
        file: Option<PathBuf>,
        /// tm, gm or trace (default: the launch file's).
        #[arg(long, value_parser = parse_potential)]
        potential: Option<Potential>,
        /// Output path without extension (default: field-<scenario>-<potential>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A simulated run (the CSV of `uwbnav simulate --trajectory`): truth, estimate with 2σ
    /// ellipses, anchors and goal.
    Trajectory {
        /// The trajectory CSV.
        run: PathBuf,
        /// The launch file the run came from (default: launch/hall-40m.toml).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Output path without extension (default: the CSV's path).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw an ellipse every N steps.
        #[arg(long, default_value_t = 5)]
        every: usize,
    },
}

fn parse_potential(s: &str) -> Result<Potential, String> {
    match Potential::parse(s) {
        Some(Potential::None) => Err("`none` has no field to draw: use tm, gm or trace".into()),
        Some(p) => Ok(p),
        None => Err(format!("unknown potential `{s}`: expected tm, gm or trace")),
    }
}

/// Run `uwbnav plot`.
pub fn main(args: Args) -> Result<ExitCode> {
    match args.what {
        What::Field {
            file,
            potential,
            out,
        } => {
            let (lf, _) = scenario::load(file.as_deref())?;
            let pot = potential.unwrap_or(match lf.planner.potential {
                Potential::None => Potential::Tm,
                p => p,
            });
            let stem = out.unwrap_or_else(|| PathBuf::from(format!("field-{}-{pot}", lf.name)));
            field(&lf, pot, &stem)?;
            println!("written {}.png and .svg", stem.display());
        }
        What::Trajectory {
            run,
            scenario: sc,
            out,
            every,
        } => {
            let (lf, _) = scenario::load(sc.as_deref())?;
            let stem = out.unwrap_or_else(|| run.with_extension(""));
            trajectory(&lf, &run, &stem, every.max(1))?;
            println!("written {}.png and .svg", stem.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn area_of(lf: &LaunchFile) -> (f64, f64, f64, f64) {
    let xs = lf
        .anchors
        .iter()
        .map(|a| a.x)
        .chain([lf.start.x, lf.goal.x]);
    let ys = lf
        .anchors
        .iter()
        .map(|a| a.y)
        .chain([lf.start.y, lf.goal.y]);
    let (x0, x1) = min_max(xs);
    let (y0, y1) = min_max(ys);
    let m = 0.08 * (x1 - x0).max(y1 - y0) + 0.5;
    (x0 - m, x1 + m, y0 - m, y1 + m)
}

/// Pixels of a field plot around its plotting area: y labels, margins and colour bar across;
/// caption, margins and x labels up.
const FIELD_EXTRA: (u32, u32) = (55 + 16 + HEATMAP_BAR, 40 + 16 + 32);

/// The field plot's image size: the area's aspect kept.
fn field_size(lf: &LaunchFile) -> (u32, u32) {
    let (x0, x1, y0, y1) = area_of(lf);
    fit_size(x1 - x0, y1 - y0, FIELD_EXTRA)
}

/// What a potential is, for titles (the paper's names, Section III, and equations), and the
/// colour bar's label: the quantity and its unit. Tr N / σρ² is a sum of squared distances
/// (m²); Tr N is that times σρ² (m⁴); GDOP and Tr Ξ / σρ² are ratios (1).
fn potential_text(pot: Potential, kept: bool) -> (&'static str, &'static str) {
    match (pot, kept) {
        (Potential::Tm, false) => (
            "TM (trace minimisation: Tr N / σρ², eqs. 16-17)",
            "Ṽ = Tr N / σρ²  [m²]",
        ),
        (Potential::Tm, true) => (
            "TM (trace minimisation: Tr N, eq. 16, σρ² kept)",
            "Ṽ = Tr N  [m⁴]",
        ),
        (Potential::Gm, _) => (
            "GM (GDOP minimisation: GDOP, eq. 25)",
            "log10 GDOP  (dimensionless)",
        ),
        (Potential::Trace, _) => (
            "exact trace (Tr Ξ / σρ², eq. 9)",
            "log10 Tr Ξ / σρ²  (dimensionless)",
        ),
        (Potential::None, _) => ("no potential", ""),
    }
}

/// Fig. 3: Ṽ over the area (log10 for GM and trace, whose range is wide), the image sized so
/// that a metre is as long across as up.
pub fn field(lf: &LaunchFile, pot: Potential, stem: &Path) -> Result<()> {
    let prm = apf_planner::PlannerParams::from_config(&LaunchFile {
        planner: uwbnav_types::PlannerConfig {
            potential: pot,
            ..lf.planner
        },
        ..lf.clone()
    });
    let (x0, x1, y0, y1) = area_of(lf);
    let size = field_size(lf);
    // cells about 5 px square
    let (nx, ny) = (
        ((size.0 - FIELD_EXTRA.0) / 5).clamp(20, 300) as usize,
        ((size.1 - FIELD_EXTRA.1) / 5).clamp(20, 300) as usize,
    );
    let xs: Vec<f64> = (0..nx)
        .map(|i| x0 + (i as f64 + 0.5) * (x1 - x0) / nx as f64)
        .collect();
    let ys: Vec<f64> = (0..ny)
        .map(|j| y0 + (j as f64 + 0.5) * (y1 - y0) / ny as f64)
        .collect();
    let log = pot != Potential::Tm;
    let z: Vec<Vec<f64>> = ys
        .iter()
        .map(|&y| {
            xs.iter()
                .map(|&x| {
                    let v = prm.v_tilde(Vector2::new(x, y)).0;
                    if log { v.max(1e-12).log10() } else { v }
                })
                .collect()
        })
        .collect();
    let mut marks: Vec<(f64, f64, String)> = lf
        .anchors
        .iter()
        .map(|a| (a.x, a.y, format!(" A{}", a.id)))
        .collect();
    marks.push((lf.start.x, lf.start.y, " start".into()));
    marks.push((lf.goal.x, lf.goal.y, " goal".into()));
    let marks: Vec<(f64, f64, &str)> = marks.iter().map(|(x, y, s)| (*x, *y, s.as_str())).collect();
    let kept =
        pot == Potential::Tm && lf.planner.tm_range_variance == uwbnav_types::TmRangeVariance::Kept;
    let (what, unit) = potential_text(pot, kept);
    let title = format!("Fig. 3: Ṽ of {what}, {}", lf.name);
    render!(stem, size, |root| {
        heatmap(&root, &title, "x [m]", "y [m]", &xs, &ys, &z, unit, &marks)
    })
}

struct TrajRow {
    x: f64,
    y: f64,
    ex: f64,
    ey: f64,
    cxx: f64,
    cxy: f64,
    cyy: f64,
}

fn read_trajectory(path: &Path) -> Result<Vec<TrajRow>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .with_context(|| format!("{} is empty", path.display()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).with_context(|| {
            format!(
                "{}: no column `{name}`: expected the CSV of `uwbnav simulate --trajectory`",
                path.display()
            )
        })
    };
    let idx = [
        col("x_m")?,
        col("y_m")?,
        col("est_x_m")?,
        col("est_y_m")?,
        col("cov_xx")?,
        col("cov_xy")?,
        col("cov_yy")?,
    ];
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let get = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|s| s.parse().ok())
                .with_context(|| format!("{} line {}: bad number", path.display(), n + 2))
        };
        rows.push(TrajRow {
            x: get(idx[0])?,
            y: get(idx[1])?,
            ex: get(idx[2])?,
            ey: get(idx[3])?,
            cxx: get(idx[4])?,
            cxy: get(idx[5])?,
            cyy: get(idx[6])?,
        });
    }
    if rows.is_empty() {
        bail!("{}: no steps", path.display());
    }
    Ok(rows)
}

/// The 2σ ellipse of a 2x2 covariance around `c`, as a closed polyline.
fn ellipse(c: (f64, f64), cxx: f64, cxy: f64, cyy: f64) -> Vec<(f64, f64)> {
    let tr = cxx + cyy;
    let det = cxx * cyy - cxy * cxy;
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let (l1, l2) = ((0.5 * tr + disc).max(0.0), (0.5 * tr - disc).max(0.0));
    let ang = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (a, b) = (2.0 * l1.sqrt(), 2.0 * l2.sqrt());
    (0..=40)
        .map(|k| {
            let t = k as f64 / 40.0 * std::f64::consts::TAU;
            let (u, v) = (a * t.cos(), b * t.sin());
            (
                c.0 + u * ang.cos() - v * ang.sin(),
                c.1 + u * ang.sin() + v * ang.cos(),
            )
        })
        .collect()
}

/// A run: truth, estimate with 2σ ellipses, anchors, start, goal.
pub fn trajectory(lf: &LaunchFile, csv: &Path, stem: &Path, every: usize) -> Result<()> {
    let rows = read_trajectory(csv)?;
    let (mut x0, mut x1, mut y0, mut y1) = area_of(lf);
    for r in &rows {
        if r.ex.is_finite() && r.ey.is_finite() && r.ex.abs() < 1e6 && r.ey.abs() < 1e6 {
            x0 = x0.min(r.ex);
            x1 = x1.max(r.ex);
            y0 = y0.min(r.ey);
            y1 = y1.max(r.ey);
        }
    }
    let title = format!("{}: truth, estimate and its 2σ ellipses", lf.name);
    let bounds = (x0, x1, y0, y1);
    let size = fit_size(x1 - x0, y1 - y0, TRAJECTORY_EXTRA);
    render!(stem, size, |root| {
        draw_trajectory(&root, lf, &rows, every, &title, bounds)
    })
}

/// Pixels of a trajectory plot around its plotting area (across, up).
const TRAJECTORY_EXTRA: (u32, u32) = (50 + 20, 40 + 20 + 32);

/// Truth: thin and under everything, a reference the estimate is read against.
const TRUTH_COLOUR: RGBColor = RGBColor(0, 0, 0);
/// The 2σ ellipses: orange, apart from the blue estimate they surround.
const ELLIPSE_COLOUR: RGBColor = RGBColor(255, 127, 14);

fn draw_trajectory<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    lf: &LaunchFile,
    rows: &[TrajRow],
    every: usize,
    title: &str,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> DResult<DB> {
    let mut chart =
        Frame::new(title, "x [m]", "y [m]")
            .y_label_area(50)
            .draw(root, x0..x1, y0..y1)?;
    let ok = |r: &&TrajRow| r.ex.abs() < 1e6 && r.cxx.is_finite() && r.cxx < 1e6;
    chart
        .draw_series(LineSeries::new(
            rows.iter().map(|r| (r.x, r.y)),
            TRUTH_COLOUR.stroke_width(1),
        ))?
        .label("truth")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], TRUTH_COLOUR.stroke_width(1)));
    let mut first = true;
    for (k, r) in rows.iter().enumerate().filter(|(_, r)| ok(r)) {
        if k % every == 0 {
            let drawn = chart.draw_series(std::iter::once(PathElement::new(
                ellipse((r.ex, r.ey), r.cxx, r.cxy, r.cyy),
                ELLIPSE_COLOUR.stroke_width(1),
            )))?;
            if first {
                drawn
                    .label(format!("2σ ellipse, every {every} steps"))
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, ELLIPSE_COLOUR.stroke_width(1)));
                first = false;
            }
        }
    }
    chart
        .draw_series(LineSeries::new(
            rows.iter().filter(ok).map(|r| (r.ex, r.ey)),
            GM_COLOUR.stroke_width(1),
        ))?
        .label("estimate")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GM_COLOUR.stroke_width(2)));
    chart
        .draw_series(
            lf.anchors
                .iter()
                .map(|a| TriangleMarker::new((a.x, a.y), 8, RED.filled())),
        )?
        .label("anchors")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RED.filled()));
    for a in &lf.anchors {
        chart.draw_series(std::iter::once(Text::new(
            format!(" A{}", a.id),
            (a.x, a.y),
            ("sans-serif", 13),
        )))?;
    }
    chart
        .draw_series(std::iter::once(Circle::new(
            (lf.goal.x, lf.goal.y),
            7,
            TM_COLOUR.stroke_width(2),
        )))?
        .label("goal")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, TM_COLOUR.stroke_width(2)));
    chart
        .draw_series(std::iter::once(Circle::new(
            (lf.start.x, lf.start.y),
            5,
            BLACK.filled(),
        )))?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    // anchors stand at corners: the middle of the bottom edge is the likelier empty spot
    legend(&mut chart, Some(SeriesLabelPosition::LowerMiddle))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hall() -> LaunchFile {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("hall-40m.toml");
        LaunchFile::from_path(&p).unwrap()
    }

    #[test]
    fn curves_coincide_exactly_when_equal_within_the_tolerance() {
        let a: Vec<(f64, f64)> = (1..=15).map(|i| (i as f64, 0.1 * i as f64)).collect();
        assert!(coincide(&a, &a));
        let near: Vec<(f64, f64)> = a.iter().map(|p| (p.0, p.1 * (1.0 + 1e-5))).collect();
        assert!(relative_gap(&a, &near).unwrap() < 2e-5);
        assert!(coincide(&a, &near));
        let mut off = a.clone();
        off[7].1 += 0.01;
        assert!(!coincide(&a, &off), "one point 0.01 apart (0.7 % of 1.5)");
        assert!(!coincide(&a, &a[..14]), "different lengths");
        assert!(!coincide(&[], &[]), "nothing drawn, nothing to say");
        let shifted: Vec<(f64, f64)> = a.iter().map(|p| (p.0 + 1.0, p.1)).collect();
        assert!(!coincide(&a, &shifted), "other abscissae");
        let zeros = vec![(1.0, 0.0), (2.0, 0.0)];
        assert!(coincide(&zeros, &zeros));
    }

    #[test]
    fn fig5_title_says_coincide_only_when_the_curves_do() {
        let tm = vec![(1.0, 0.02), (2.0, 0.05)];
        let gm = vec![(1.0, 0.03), (2.0, 0.05)];
        assert!(fig5_title("Fig. 5-a", &tm, &tm).contains("coincide"));
        assert!(!fig5_title("Fig. 5-a", &tm, &gm).contains("coincide"));
        assert!(
            !fig5_title("Fig. 5-a", &tm, &gm).contains("within"),
            "0.01 of 0.05: 20 %"
        );
        let close = vec![(1.0, 0.0202), (2.0, 0.05)];
        assert_eq!(
            fig5_title("Fig. 5-a", &tm, &close),
            "Fig. 5-a: TM and GM within 0.4 %"
        );
    }

    #[test]
    fn fit_size_keeps_the_aspect_within_limits() {
        for (w, h) in [(40.0, 12.0), (12.0, 40.0), (10.0, 10.0), (47.4, 19.4)] {
            let (pw, ph) = fit_size(w, h, (0, 0));
            let r = pw as f64 / ph as f64;
            assert!((r / (w / h) - 1.0).abs() < 0.01, "{w}x{h}: {pw}x{ph}");
            assert!(pw.max(ph) <= 1600 && pw.min(ph) >= 240, "{pw}x{ph}");
        }
        // a corridor too long to keep: the limits win, no 10 000 px image
        let (pw, ph) = fit_size(100.0, 1.0, (0, 0));
        assert!(pw <= 1600 && ph >= 240, "{pw}x{ph}");
        assert_eq!(fit_size(f64::NAN, 0.0, (10, 20)), (910, 920));
    }

    /// The field plot of the 40 m x 12 m hall: the image is wide, and its plotting area has
    /// the area's aspect (a metre as long across as up), measured on the chart plotters draws.
    #[test]
    fn field_plot_of_the_hall_keeps_its_aspect() {
        ensure_font().unwrap();
        let lf = hall();
        let (x0, x1, y0, y1) = area_of(&lf);
        let aspect = (x1 - x0) / (y1 - y0);
        let (w, h) = field_size(&lf);
        assert!(w as f64 / h as f64 > 1.8, "{w}x{h}");
        let xs: Vec<f64> = (0..40)
            .map(|i| x0 + (i as f64 + 0.5) * (x1 - x0) / 40.0)
            .collect();
        let ys: Vec<f64> = (0..12)
            .map(|j| y0 + (j as f64 + 0.5) * (y1 - y0) / 12.0)
            .collect();
        let z: Vec<Vec<f64>> = ys
            .iter()
            .map(|&y| xs.iter().map(|&x| x + y).collect())
            .collect();
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let (what, unit) = potential_text(Potential::Tm, false);
        let title = format!("Fig. 3: Ṽ of {what}, {}", lf.name);
        let (pw, ph) = heatmap(&root, &title, "x [m]", "y [m]", &xs, &ys, &z, unit, &[]).unwrap();
        let r = pw as f64 / ph as f64;
        assert!(
            (r / aspect - 1.0).abs() < 0.03,
            "plotting area {pw}x{ph} ({r:.3}) for an area of aspect {aspect:.3}"
        );
        // and the image written has that size
        let dir = std::env::temp_dir().join(format!("uwbnav-plot-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stem = dir.join("field");
        field(&lf, Potential::Tm, &stem).unwrap();
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        let be = |i: usize| u32::from_be_bytes(png[i..i + 4].try_into().unwrap());
        assert_eq!((be(16), be(20)), (w, h), "IHDR width, height");
        std::fs::remove_dir_all(&dir).ok();
    }
}
