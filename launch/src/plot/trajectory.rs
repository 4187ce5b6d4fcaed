//! `uwbnav plot trajectory`: a simulated run (the CSV of `uwbnav simulate --trajectory`),
//! its truth, its estimate with 2σ ellipses, the anchors, the start and the goal.

use std::path::Path;

use anyhow::{Context, Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;
use uwbnav_types::LaunchFile;

use super::draw::{DResult, Frame, GM_COLOUR, TM_COLOUR, area_of, fit_size, legend, render};

/// One step of the CSV of `uwbnav simulate --trajectory`, the columns this plot draws.
#[derive(serde::Deserialize)]
struct TrajRow {
    #[serde(rename = "x_m")]
    x: f64,
    #[serde(rename = "y_m")]
    y: f64,
    #[serde(rename = "est_x_m")]
    ex: f64,
    #[serde(rename = "est_y_m")]
    ey: f64,
    #[serde(rename = "cov_xx")]
    cxx: f64,
    #[serde(rename = "cov_xy")]
    cxy: f64,
    #[serde(rename = "cov_yy")]
    cyy: f64,
}

/// The columns [`TrajRow`] reads.
const COLUMNS: [&str; 7] = [
    "x_m", "y_m", "est_x_m", "est_y_m", "cov_xx", "cov_xy", "cov_yy",
];

fn read_trajectory(path: &Path) -> Result<Vec<TrajRow>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("cannot read {}", path.display()))?;
    if header.is_empty() {
        bail!("{} is empty", path.display());
    }
    if let Some(name) = COLUMNS.iter().find(|c| !header.iter().any(|h| h == **c)) {
        bail!(
            "{}: no column `{name}`: expected the CSV of `uwbnav simulate --trajectory`",
            path.display()
        );
    }
    let mut rows = Vec::new();
    for (n, row) in reader.deserialize::<TrajRow>().enumerate() {
        rows.push(row.with_context(|| format!("{} line {}: bad row", path.display(), n + 2))?);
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
