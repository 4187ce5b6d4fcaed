//! `uwbnav plot field`: the uncertainty potential Ṽ over the operating area (the paper's
//! Fig. 3), with the anchors, the start and the goal, the image sized so that a metre is as
//! long across as up.

use std::path::Path;

use anyhow::Result;
use nalgebra::Vector2;
use uwbnav_types::{LaunchFile, Potential};

use super::draw::{HEATMAP_BAR, area_of, fit_size, heatmap, render};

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

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    use crate::plot::draw::ensure_font;

    fn hall() -> LaunchFile {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("hall-40m.toml");
        LaunchFile::from_path(&p).unwrap()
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
