//! What the plots share: the font, one figure drawn as PNG and SVG ([`render!`]), the chart
//! kinds the figures are made of (heat map, lines, boxes, bars), the colours and image sizes,
//! and the levels of a campaign's axes.
//!
//! Every chart is set up by one [`Frame`] (caption, margin, label areas, mesh, axis
//! descriptions, label font) and closes with one [`legend`] style, and a figure of several
//! panels lists what differs between them in a table drawn by [`each_panel`]: a figure says
//! only what is its own, and the figures keep one look.
//!
//! Text needs a TrueType font; plotters' `ab_glyph` renderer takes one from memory, so no
//! fontconfig is needed: the first of `$UWBNAV_FONT` and the usual DejaVu / Liberation paths
//! is loaded (Debian: `apt-get install fonts-dejavu-core`, which `.ci/run` installs).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Result, anyhow};
use montecarlo::campaign::Campaign;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use uwbnav_types::LaunchFile;

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Load a font for plotters once.
pub(super) fn ensure_font() -> Result<()> {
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
        $crate::plot::draw::ensure_font()?;
        let stem: &::std::path::Path = $stem;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        {
            let $root = ::plotters::prelude::IntoDrawingArea::into_drawing_area(
                ::plotters::prelude::BitMapBackend::new(&png, $size),
            );
            $root
                .fill(&::plotters::prelude::WHITE)
                .map_err(|e| ::anyhow::anyhow!("{e}"))?;
            $body.map_err(|e| ::anyhow::anyhow!("{}: {e}", png.display()))?;
            $root
                .present()
                .map_err(|e| ::anyhow::anyhow!("{}: {e}", png.display()))?;
        }
        {
            let $root = ::plotters::prelude::IntoDrawingArea::into_drawing_area(
                ::plotters::prelude::SVGBackend::new(&svg, $size),
            );
            $root
                .fill(&::plotters::prelude::WHITE)
                .map_err(|e| ::anyhow::anyhow!("{e}"))?;
            $body.map_err(|e| ::anyhow::anyhow!("{}: {e}", svg.display()))?;
            $root
                .present()
                .map_err(|e| ::anyhow::anyhow!("{}: {e}", svg.display()))?;
        }
        Ok::<(), ::anyhow::Error>(())
    }};
}
pub(super) use render;

/// One line of a line chart: name, points, colour, dashed.
pub(super) type Series = (String, Vec<(f64, f64)>, RGBColor, bool);

pub(super) type DResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart of these figures: x and y in metres, seconds, conditions...
pub(super) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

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
pub(super) struct Frame<'a> {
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
    pub(super) fn new(title: &'a str, x_desc: &'a str, y_desc: &'a str) -> Self {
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
    pub(super) fn categories(title: &'a str, labels: &'a [String], y_desc: &'a str) -> Self {
        Self {
            title_px: 17,
            x_desc: None,
            label_px: 12,
            grid: Grid::Categories(labels),
            ..Self::new(title, "", y_desc)
        }
    }

    pub(super) fn margin(self, margin: u32) -> Self {
        Self { margin, ..self }
    }

    pub(super) fn y_label_area(self, y_label_area: u32) -> Self {
        Self {
            y_label_area,
            ..self
        }
    }

    pub(super) fn x_desc(self, x_desc: &'a str) -> Self {
        Self {
            x_desc: Some(x_desc),
            ..self
        }
    }

    pub(super) fn without_mesh(self) -> Self {
        Self {
            grid: Grid::Blank,
            ..self
        }
    }

    /// The chart on `area` over `x` × `y`, its mesh and axes drawn.
    pub(super) fn draw<'b, DB: DrawingBackend>(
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
pub(super) fn legend<'a, DB: DrawingBackend + 'a>(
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
pub(super) fn halves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
) -> [DrawingArea<DB, Shift>; 2] {
    let (a, b) = root.split_horizontally(root.dim_in_pixel().0 as i32 / 2);
    [a, b]
}

/// Draw panel `k` of a figure with `draw(panel, k)`, each in turn, stopping at the first
/// error.
pub(super) fn each_panel<DB: DrawingBackend, T>(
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
pub(super) const HEATMAP_BAR: u32 = 110;

/// The image size whose plotting area, after `extra` pixels of labels, caption, margins and
/// colour bar (width, height), has the aspect `w / h` of the area drawn, so metres are as long
/// across as up. The plotting area's long side is 900 px, its short side at least 240 px (a
/// longer side then, up to 1600 px: beyond that the aspect gives way).
pub(super) fn fit_size(w: f64, h: f64, extra: (u32, u32)) -> (u32, u32) {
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
pub(super) fn heatmap<DB: DrawingBackend>(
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
pub(super) fn lines<DB: DrawingBackend>(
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
pub(super) fn boxes<DB: DrawingBackend>(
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

/// Grouped bars: for each group label, one bar per series.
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
pub(super) type BarPanel<'a> = (&'a str, &'a str, Vec<(String, Vec<f64>, RGBColor)>);

/// A figure of bar charts over the same groups, its panels side by side.
pub(super) fn bar_figure(
    stem: &Path,
    size: (u32, u32),
    groups: &[String],
    panels: &[BarPanel],
) -> Result<()> {
    render!(stem, size, |root| {
        each_panel(&root.split_evenly((1, panels.len())), |area, k| {
            let (title, ylabel, series) = &panels[k];
            bars(area, title, ylabel, groups, series)
        })
    })
}

/// A figure of the position RMSE per group, two series: the first in the TM colour, the
/// second in the GM colour.
pub(super) fn rmse_bars(
    stem: &Path,
    size: (u32, u32),
    title: &str,
    groups: &[String],
    [(a, va), (b, vb)]: [(&str, Vec<f64>); 2],
) -> Result<()> {
    let series = vec![(a.into(), va, TM_COLOUR), (b.into(), vb, GM_COLOUR)];
    bar_figure(stem, size, groups, &[(title, "RMSE xy [m]", series)])
}

pub(super) fn num(s: &str) -> f64 {
    s.parse().unwrap_or(f64::NAN)
}

pub(super) fn labels(c: &Campaign, axis: &str) -> Vec<String> {
    c.axis(axis)
        .map(|i| c.axes[i].levels.iter().map(|l| l.label.clone()).collect())
        .unwrap_or_default()
}

pub(super) const TM_COLOUR: RGBColor = RGBColor(214, 39, 40);
pub(super) const GM_COLOUR: RGBColor = RGBColor(31, 119, 180);

pub(super) fn area_of(lf: &LaunchFile) -> (f64, f64, f64, f64) {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
