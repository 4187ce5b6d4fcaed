//! `uwbnav plot` and the campaign plots, drawn with plotters as PNG and SVG.
//!
//! Text needs a TrueType font; plotters' `ab_glyph` renderer takes one from memory, so no
//! fontconfig is needed: the first of `$UWBNAV_FONT` and the usual DejaVu / Liberation paths
//! is loaded (Debian: `apt-get install fonts-dejavu-core`, which `.ci/run` installs).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail};
use montecarlo::analysis::select;
use montecarlo::campaign::{Analysis, Campaign};
use montecarlo::rows::Row;
use nalgebra::Vector2;
use plotters::coord::Shift;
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
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let plot_px = chart.plotting_area().dim_in_pixel();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 13))
        .draw()?;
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
    for (x, y, label) in marks {
        chart.draw_series(std::iter::once(Circle::new((*x, *y), 5, WHITE.filled())))?;
        chart.draw_series(std::iter::once(Circle::new(
            (*x, *y),
            5,
            BLACK.stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (*x, *y),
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
    legend: SeriesLabelPosition,
) -> DResult<DB> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (x0, x1) = min_max(pts.iter().map(|p| p.0));
    let (_, y1) = min_max(pts.iter().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..y1 * 1.08)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 13))
        .draw()?;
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
    chart
        .configure_series_labels()
        .position(legend)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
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
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..y1 * 1.1)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| category_label(&labels, *x))
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 12))
        .draw()?;
    let blue = RGBColor(31, 119, 180);
    for (k, (_, b, mean)) in items.iter().enumerate() {
        let x = k as f64;
        if !b.iter().all(|v| v.is_finite()) {
            continue;
        }
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.3, b[2]), (x + 0.3, b[4])],
            blue.mix(0.35).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.3, b[2]), (x + 0.3, b[4])],
            blue.stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            [(x - 0.3, b[3]), (x + 0.3, b[3])],
            BLACK.stroke_width(2),
        )))?;
        for (a, c) in [(b[1], b[2]), (b[4], b[5])] {
            chart.draw_series(std::iter::once(PathElement::new([(x, a), (x, c)], BLACK)))?;
        }
        for w in [b[1], b[5]] {
            chart.draw_series(std::iter::once(PathElement::new(
                [(x - 0.15, w), (x + 0.15, w)],
                BLACK,
            )))?;
        }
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
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..y1 * 1.15)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| category_label(groups, *x))
        .y_desc(ylabel)
        .label_style(("sans-serif", 12))
        .draw()?;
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
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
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
            let stem = out("fig5-tm-vs-gm");
            render!(&stem, (1200, 480), |root| {
                let (a, b) = root.split_horizontally(600);
                lines(
                    &a,
                    &title_xy,
                    &xlabel,
                    "RMSE xy [m]",
                    &[
                        (tm_name.into(), tm_xy.clone(), TM_COLOUR, true),
                        (gm_name.into(), gm_xy.clone(), GM_COLOUR, false),
                    ],
                    // the RMSE grows with the noise: the upper left is empty
                    SeriesLabelPosition::UpperLeft,
                )
                .and_then(|_| {
                    lines(
                        &b,
                        &title_th,
                        &xlabel,
                        "RMSE θ [rad]",
                        &[
                            (tm_name.into(), tm_th.clone(), TM_COLOUR, true),
                            (gm_name.into(), gm_th.clone(), GM_COLOUR, false),
                        ],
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
                    let stem = out(&format!("alpha-exp-{layout}-target-{target}"));
                    render!(&stem, (1200, 520), |root| {
                        let (a, b) = root.split_horizontally(600);
                        heatmap(
                            &a,
                            &format!("{layout}, target {target}: mean final distance"),
                            "φ",
                            "τ",
                            &phis,
                            &taus,
                            &mean,
                            "m",
                            &[],
                        )
                        .and_then(|_| {
                            heatmap(
                                &b,
                                &format!("{layout}, target {target}: variance"),
                                "φ",
                                "τ",
                                &phis,
                                &taus,
                                &var,
                                "m²",
                                &[],
                            )
                        })
                    })?;
                }
            }
        }
        Analysis::AlphaInfo => {
            let zetas = labels(c, "zeta");
            for layout in labels(c, "layout") {
                for target in labels(c, "target") {
                    let items = |noise: &str| -> Vec<(String, [f64; 7], f64)> {
                        zetas
                            .iter()
                            .filter_map(|z| {
                                select(
                                    c,
                                    rows,
                                    &[
                                        ("layout", &layout),
                                        ("target", &target),
                                        ("noise", noise),
                                        ("zeta", z),
                                    ],
                                )
                                .first()
                                .map(|r| {
                                    (z.clone(), r.stats.final_error_box, r.stats.final_error_mean)
                                })
                            })
                            .collect()
                    };
                    let stem = out(&format!("alpha-info-box-{layout}-target-{target}"));
                    render!(&stem, (1200, 480), |root| {
                        let (a, b) = root.split_horizontally(600);
                        boxes(
                            &a,
                            &format!("Fig. 10: {layout}, target {target}, medium noise"),
                            "ζ",
                            "final distance to target [m]",
                            &items("medium"),
                        )
                        .and_then(|_| {
                            boxes(
                                &b,
                                &format!("Fig. 10: {layout}, target {target}, high noise"),
                                "ζ",
                                "final distance to target [m]",
                                &items("high"),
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
                            .filter_map(|z| {
                                select(
                                    c,
                                    rows,
                                    &[
                                        ("layout", &layout),
                                        ("target", &target),
                                        ("noise", noise),
                                        ("zeta", z),
                                    ],
                                )
                                .first()
                                .map(|r| (num(z), f(r)))
                            })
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
            let stem = out("alpha-info-std");
            render!(&stem, (1200, 900), |root| {
                let panels = root.split_evenly((2, 2));
                lines(
                    &panels[0],
                    "Fig. 11-a: position std, medium noise",
                    "ζ",
                    "worst sqrt(Tr Ξ) along path [m]",
                    &curves("medium", |r| r.stats.max_std_xy),
                    SeriesLabelPosition::MiddleRight,
                )
                .and_then(|_| {
                    lines(
                        &panels[1],
                        "Fig. 11-b: heading std, medium noise",
                        "ζ",
                        "worst σθ along path [rad]",
                        &curves("medium", |r| r.stats.max_std_theta),
                        SeriesLabelPosition::MiddleRight,
                    )
                })
                .and_then(|_| {
                    lines(
                        &panels[2],
                        "Fig. 11-c: position std, high noise",
                        "ζ",
                        "worst sqrt(Tr Ξ) along path [m]",
                        &curves("high", |r| r.stats.max_std_xy),
                        SeriesLabelPosition::MiddleRight,
                    )
                })
                .and_then(|_| {
                    lines(
                        &panels[3],
                        "Fig. 11-d: heading std, high noise",
                        "ζ",
                        "worst σθ along path [rad]",
                        &curves("high", |r| r.stats.max_std_theta),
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
            let stem = out("table1-optimality");
            render!(&stem, (1200, 480), |root| {
                let (a, b) = root.split_horizontally(600);
                bars(
                    &a,
                    "Table I: worst-case position std",
                    "max(σx, σy) [m]",
                    &groups,
                    &[
                        ("graph optimum".into(), gx.clone(), GM_COLOUR),
                        ("APF (mean of runs)".into(), ax.clone(), TM_COLOUR),
                    ],
                )
                .and_then(|_| {
                    bars(
                        &b,
                        "path cost ∫ Tr Ξ ds",
                        "cost [m³]",
                        &groups,
                        &[
                            ("graph optimum".into(), gc.clone(), GM_COLOUR),
                            ("APF (mean of runs)".into(), ac.clone(), TM_COLOUR),
                        ],
                    )
                })
            })?;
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
            render!(&stem, (1000, 480), |root| {
                bars(
                    &root,
                    "Table II in simulation: position RMSE",
                    "RMSE xy [m]",
                    &groups,
                    &[
                        ("optimal (TM)".into(), o.clone(), TM_COLOUR),
                        ("non-optimal (straight)".into(), n.clone(), GM_COLOUR),
                    ],
                )
            })?;
        }
        Analysis::TdmaAlignment => {
            let pairs = montecarlo::analysis::tdma_pairs(c, rows);
            let groups: Vec<String> = pairs.iter().map(|(s, _, _)| format!("{s} m/s")).collect();
            let on: Vec<f64> = pairs.iter().map(|p| p.1).collect();
            let off: Vec<f64> = pairs.iter().map(|p| p.2).collect();
            let stem = out("tdma-alignment");
            render!(&stem, (800, 480), |root| {
                bars(
                    &root,
                    "TDMA sweep: position RMSE",
                    "RMSE xy [m]",
                    &groups,
                    &[
                        ("aligned to the epoch".into(), on.clone(), TM_COLOUR),
                        ("stacked (paper's baseline)".into(), off.clone(), GM_COLOUR),
                    ],
                )
            })?;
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

/// What a potential is, for titles: the paper's names (Section III) and equations.
fn potential_title(pot: Potential, kept: bool) -> &'static str {
    match (pot, kept) {
        (Potential::Tm, false) => "TM (trace minimisation: Tr N / σρ², eqs. 16-17)",
        (Potential::Tm, true) => "TM (trace minimisation: Tr N, eq. 16, σρ² kept)",
        (Potential::Gm, _) => "GM (GDOP minimisation: GDOP, eq. 25)",
        (Potential::Trace, _) => "exact trace (Tr Ξ / σρ², eq. 9)",
        (Potential::None, _) => "no potential",
    }
}

/// The colour bar's label: the quantity and its unit. Tr N / σρ² is a sum of squared
/// distances (m²); Tr N is that times σρ² (m⁴); GDOP and Tr Ξ / σρ² are ratios (1).
fn potential_unit(pot: Potential, kept: bool) -> &'static str {
    match (pot, kept) {
        (Potential::Tm, false) => "Ṽ = Tr N / σρ²  [m²]",
        (Potential::Tm, true) => "Ṽ = Tr N  [m⁴]",
        (Potential::Gm, _) => "log10 GDOP  (dimensionless)",
        (Potential::Trace, _) => "log10 Tr Ξ / σρ²  (dimensionless)",
        (Potential::None, _) => "",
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
    let title = format!("Fig. 3: Ṽ of {}, {}", potential_title(pot, kept), lf.name);
    let unit = potential_unit(pot, kept);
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
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style(("sans-serif", 13))
        .draw()?;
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
    chart
        .configure_series_labels()
        // anchors stand at corners: the middle of the bottom edge is the likelier empty spot
        .position(SeriesLabelPosition::LowerMiddle)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()?;
    Ok(())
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
        let title = format!(
            "Fig. 3: Ṽ of {}, {}",
            potential_title(Potential::Tm, false),
            lf.name
        );
        let (pw, ph) = heatmap(
            &root,
            &title,
            "x [m]",
            "y [m]",
            &xs,
            &ys,
            &z,
            potential_unit(Potential::Tm, false),
            &[],
        )
        .unwrap();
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
