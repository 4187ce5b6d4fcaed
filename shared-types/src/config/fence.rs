//! The `[fence]` section: the operating area (the hull of the anchors, the start and the goal
//! grown by a margin, or a polygon) and the plausibility test of the ranges, and their limits.

use serde::{Deserialize, Serialize};

/// One vertex of the fence polygon (`[fence] polygon = [{ x = .., y = .. }, ...]`), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FenceVertex {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
}

/// The operating area and the plausibility test of the ranges (`[fence]`): the planner holds
/// the robot (zero command, a named hold reason) while its estimate is outside the area or
/// the ranges cannot explain it. On by default for every launch file.
///
/// The area is, by default, the convex hull of the anchors, the start and the goal grown by
/// `margin` (a point is inside when it lies within `margin` of the hull); with `polygon`, that
/// polygon exactly (any simple polygon, either orientation; it must contain the start and
/// the goal). The plausibility test is a χ² test over the last `window` epochs of the
/// estimator's normalised range residuals at significance `significance`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FenceConfig {
    /// Hold the robot outside the area and on implausible estimates (the estimator flags
    /// implausible estimates either way).
    pub enabled: bool,
    /// How far beyond the hull of the anchors, the start and the goal the default area
    /// reaches, m (default [`DEFAULT_FENCE_MARGIN`]). Not with `polygon`.
    pub margin: Option<f64>,
    /// The area as a polygon, instead of the hull and its margin.
    pub polygon: Option<Vec<FenceVertex>>,
    /// Epochs (updates with ranges) whose residuals the χ² test sums.
    pub window: u32,
    /// The test's false-alarm probability per epoch: the estimate is implausible when the
    /// window's sum exceeds the χ² quantile of this upper tail.
    pub significance: f64,
}

/// The default `fence.margin`, m. The default mission, `launch/hall-40m.toml`, starts outside
/// its anchors' hull and its TM path dips up to 1.5 m below the hull of the anchors, the start
/// and the goal (its estimates up to 1.8 m), over 40 seeds of `uwbnav simulate`; 3 m keeps a
/// metre beyond that. A real arena is better fenced by the polygon of its walls.
pub const DEFAULT_FENCE_MARGIN: f64 = 3.0;

/// The most vertices a fence polygon may have.
pub const MAX_FENCE_VERTICES: usize = 256;

/// The most epochs of the plausibility test's window (`fence.window`).
pub const MAX_RESIDUAL_WINDOW: u32 = 100;

impl Default for FenceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin: None,
            polygon: None,
            window: 10,
            significance: 1e-6,
        }
    }
}

impl FenceConfig {
    /// The margin around the hull, m (`margin`, default [`DEFAULT_FENCE_MARGIN`]).
    pub fn margin(&self) -> f64 {
        self.margin.unwrap_or(DEFAULT_FENCE_MARGIN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    /// GOOD with a `[fence]` section.
    fn fenced(fence: &str) -> String {
        format!("{GOOD}\n[fence]\n{fence}\n")
    }

    #[test]
    fn the_fence_defaults_to_the_hull_of_anchors_start_and_goal_plus_a_margin() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert!(lf.fence.enabled);
        assert_eq!(
            (lf.fence.window, lf.fence.significance),
            (10, 1e-6),
            "the χ² test's defaults"
        );
        let f = lf.fence();
        assert_eq!(f.margin(), Some(DEFAULT_FENCE_MARGIN));
        // GOOD: anchors (0, 0), (10, 0), (0, 10); the goal (9, 9) is outside their triangle,
        // so it is a vertex of the hull
        assert_eq!(f.vertices().len(), 4, "{f:?}");
        assert!((f.clearance([9.0, 9.0]) - DEFAULT_FENCE_MARGIN).abs() < 1e-12);
        assert!(f.contains([9.0 + 2.0, 9.0 + 2.0]));
        assert!(!f.contains([-3.5, 5.0]));
        let lf = LaunchFile::from_toml_str(&fenced("margin = 0.5"), "x.toml").unwrap();
        assert!(!lf.fence().contains([-0.6, 5.0]));
        let lf = LaunchFile::from_toml_str(&fenced("enabled = false"), "x.toml").unwrap();
        assert_eq!(lf.fence(), Fence::Off);
    }

    #[test]
    fn a_fence_polygon_is_the_area_and_bad_ones_name_the_key() {
        let square = "polygon = [{ x = -1, y = -1 }, { x = 12, y = -1 }, { x = 12, y = 12 }, \
                      { x = -1, y = 12 }]";
        let lf = LaunchFile::from_toml_str(&fenced(square), "x.toml").unwrap();
        let f = lf.fence();
        assert_eq!(f.kind(), "polygon");
        assert!((f.clearance([5.0, 5.0]) - 6.0).abs() < 1e-12);
        assert!(!f.contains([12.5, 5.0]));
        // either orientation
        let cw = "polygon = [{ x = -1, y = -1 }, { x = -1, y = 12 }, { x = 12, y = 12 }, \
                  { x = 12, y = -1 }]";
        assert!(LaunchFile::from_toml_str(&fenced(cw), "x.toml").is_ok());
        for (fence, key, want) in [
            (
                "polygon = [{ x = 0, y = 0 }, { x = 1, y = 0 }]",
                "fence.polygon",
                "at least 3",
            ),
            (
                "polygon = [{ x = -1, y = -1 }, { x = 12, y = 12 }, { x = 12, y = -1 }, \
                 { x = -1, y = 12 }]",
                "fence.polygon",
                "not simple",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 5, y = 5 }, { x = 12, y = 12 }]",
                "fence.polygon",
                "no area",
            ),
            (
                "polygon = [{ x = 3, y = 3 }, { x = 12, y = 3 }, { x = 12, y = 12 }, \
                 { x = 3, y = 12 }]",
                "fence.polygon",
                "the start (1, 1) lies outside the polygon, 2.828 m from it",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 8, y = 0 }, { x = 8, y = 8 }, { x = 0, y = 8 }]",
                "fence.polygon",
                "the goal (9, 9) lies outside the polygon, 1.414 m from it",
            ),
            (
                &format!("margin = 1.0\n{square}"),
                "fence.margin",
                "give one of the two",
            ),
            (
                "polygon = [{ x = 0, y = 0 }, { x = 5, y = 0 }, { x = nan, y = 5 }]",
                "fence.polygon[2].x",
                "not a number",
            ),
            ("window = 0", "fence.window", "1 ≤ window ≤ 100"),
            ("significance = 0.5", "fence.significance", "≤ 0.1"),
            ("margin = -1", "fence.margin", "0 ≤ margin"),
            ("polygon = [{ x = 0, z = 0 }]", "fence.polygon[0]", "z"),
            ("radius = 3", "fence", "radius"),
        ] {
            let e = err(&fenced(fence));
            assert!(e.key().is_some_and(|k| k.starts_with(key)), "{fence}: {e}");
            assert!(e.to_string().contains(want), "{fence}: {e}");
        }
        let many: Vec<String> = (0..=MAX_FENCE_VERTICES)
            .map(|i| {
                let a = i as f64 / (MAX_FENCE_VERTICES + 1) as f64 * std::f64::consts::TAU;
                format!(
                    "{{ x = {}, y = {} }}",
                    5.0 + 20.0 * a.cos(),
                    5.0 + 20.0 * a.sin()
                )
            })
            .collect();
        let e = err(&fenced(&format!("polygon = [{}]", many.join(", "))));
        assert_eq!(e.key(), Some("fence.polygon"), "{e}");
        assert!(e.to_string().contains("at most 256"), "{e}");
        assert_eq!(
            bound("fence.window").unwrap().max,
            f64::from(MAX_RESIDUAL_WINDOW)
        );
    }

    #[test]
    fn every_shipped_launch_file_is_fenced_with_room_around_its_start_and_goal() {
        for f in shipped("launch") {
            let lf = LaunchFile::from_path(&f).unwrap();
            let fence = lf.fence();
            assert_eq!(fence.kind(), "hull+margin", "{}", f.display());
            for p in [[lf.start.x, lf.start.y], [lf.goal.x, lf.goal.y]] {
                assert!(
                    fence.clearance(p) >= DEFAULT_FENCE_MARGIN - 1e-9,
                    "{}: {p:?}",
                    f.display()
                );
            }
        }
    }
}
