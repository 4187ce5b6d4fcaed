//! The α schedules' campaigns: the exponential schedule's final distance over φ and τ as
//! heat maps, and the information schedule's over ζ as boxes (Fig. 10) with the worst
//! uncertainty along the path (Fig. 11).

use std::path::PathBuf;

use anyhow::Result;
use montecarlo::analysis::select;
use montecarlo::campaign::Campaign;
use montecarlo::rows::Row;
use plotters::prelude::*;

use super::draw::{boxes, each_panel, halves, heatmap, labels, lines, num, render};

/// The exponential α schedule: mean and variance of the final distance over φ × τ, one
/// figure per layout and target.
pub(super) fn alpha_exp(
    c: &Campaign,
    rows: &[Row],
    out: &mut impl FnMut(&str) -> PathBuf,
) -> Result<()> {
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
    Ok(())
}

/// The information α schedule: the final distance per ζ as boxes (Fig. 10), one figure per
/// layout and target, and the worst position and heading std along the path over ζ
/// (Fig. 11).
pub(super) fn alpha_info(
    c: &Campaign,
    rows: &[Row],
    out: &mut impl FnMut(&str) -> PathBuf,
) -> Result<()> {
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
                        at(&layout, &target, noise, z)
                            .map(|r| (z.clone(), r.stats.final_error_box, r.stats.final_error_mean))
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
    Ok(())
}
