//! The comparison of the TM and GM potentials over the noise conditions (the paper's Fig. 5),
//! and how its panel titles say when the two curves coincide.

use std::path::PathBuf;

use anyhow::Result;
use montecarlo::analysis::select;
use montecarlo::campaign::Campaign;
use montecarlo::rows::Row;
use plotters::prelude::*;

use super::draw::{GM_COLOUR, TM_COLOUR, each_panel, halves, labels, lines, render};

/// Fig. 5: the position and heading RMSE of TM (dashed) and GM (solid) per noise condition.
pub(super) fn tm_vs_gm(
    c: &Campaign,
    rows: &[Row],
    out: &mut impl FnMut(&str) -> PathBuf,
) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
