//! Where the robot works: the anchors (`anchors = [...]`), the start pose (`start`) and the
//! goal (`goal`), and how the anchors spread in the plane ([`AnchorSpread`]), which decides
//! whether a position can be estimated from them at all.

use serde::{Deserialize, Serialize};

/// One UWB anchor, fixed in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnchorConfig {
    /// Identifier, as the UWB device reports it (unique within the file).
    pub id: u32,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Height, m. Ranges are projected onto the plane of the tag (`robot.tag_height`).
    #[serde(default)]
    pub z: f64,
    /// Simulation only: constant bias added to this anchor's simulated ranges, m.
    #[serde(default)]
    pub bias: f64,
}

impl AnchorConfig {
    /// The anchor's position `[x, y, z]`, m.
    pub fn position(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

/// Initial pose of the robot (the truth, in simulation; the estimator is not told it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    #[serde(default)]
    pub theta: f64,
}

/// The goal position and when it counts as reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// The planner stops when its estimate is within this distance of the goal, m.
    #[serde(default = "default_goal_tolerance")]
    pub tolerance: f64,
}

fn default_goal_tolerance() -> f64 {
    0.3
}

/// How the anchors spread in the plane: the root-mean-square distances of their positions
/// from their centroid along the line that fits them best and across it (the singular values
/// of the centred anchor matrix over √n). Computed on coordinates centred and divided by
/// their largest deviation, so that it is exact to rounding at any scale: anchors 1 mm apart
/// and anchors 10 km apart in the same shape have the same [`ratio`](Self::ratio).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnchorSpread {
    /// Along the best-fitting line, m.
    pub along: f64,
    /// Across it, m: 0 exactly when the anchors are collinear.
    pub across: f64,
}

impl AnchorSpread {
    /// The spread of `anchors`; `None` with fewer than two anchors or a coordinate that is
    /// not finite.
    pub fn of(anchors: &[AnchorConfig]) -> Option<Self> {
        if anchors.len() < 2
            || anchors
                .iter()
                .any(|a| !(a.x.is_finite() && a.y.is_finite()))
        {
            return None;
        }
        let n = anchors.len() as f64;
        let (mx, my) = anchors
            .iter()
            .fold((0.0, 0.0), |(sx, sy), a| (sx + a.x / n, sy + a.y / n));
        let scale = anchors
            .iter()
            .map(|a| (a.x - mx).abs().max((a.y - my).abs()))
            .fold(0.0, f64::max);
        if !(scale > 0.0 && scale.is_finite()) {
            return Some(Self {
                along: 0.0,
                across: 0.0,
            });
        }
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for a in anchors {
            let (dx, dy) = ((a.x - mx) / scale, (a.y - my) / scale);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // eigenvalues of the 2x2 scatter matrix; the smaller from the determinant, which
        // does not cancel as the difference of the larger and the discriminant would
        let l1 = 0.5 * (sxx + syy) + (0.5 * (sxx - syy)).hypot(sxy);
        let l2 = if l1 > 0.0 {
            ((sxx * syy - sxy * sxy) / l1).max(0.0)
        } else {
            0.0
        };
        Some(Self {
            along: scale * (l1 / n).sqrt(),
            across: scale * (l2 / n).sqrt(),
        })
    }

    /// `(across / along)²`, the ratio of the smaller to the larger eigenvalue of the scatter
    /// matrix: 0 when the anchors are collinear, 1 when they spread evenly.
    pub fn ratio(&self) -> f64 {
        if self.along > 0.0 {
            (self.across / self.along).powi(2)
        } else {
            0.0
        }
    }
}

/// [`AnchorSpread::ratio`] of the anchors; `None` with fewer than two anchors or a
/// coordinate that is not finite.
pub fn anchor_spread_ratio(anchors: &[AnchorConfig]) -> Option<f64> {
    AnchorSpread::of(anchors).map(|s| s.ratio())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn spread_ratio() {
        let a = |x, y| AnchorConfig {
            id: 0,
            x,
            y,
            z: 0.0,
            bias: 0.0,
        };
        let r = anchor_spread_ratio(&[a(0.0, 0.0), a(1.0, 0.0), a(0.0, 1.0), a(1.0, 1.0)]).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
        let r = anchor_spread_ratio(&[a(0.0, 0.0), a(1.0, 1.0), a(2.0, 2.0)]).unwrap();
        assert!(r < 1e-12);
    }

    #[test]
    fn collinear_only_for_collinear_anchors_at_any_scale() {
        let a = |x, y| AnchorConfig {
            id: 0,
            x,
            y,
            z: 0.0,
            bias: 0.0,
        };
        // the same right triangle at every scale: the same spread ratio
        let triangle = |k: f64| AnchorSpread::of(&[a(0.0, 0.0), a(k, 0.0), a(0.0, 2.0 * k)]);
        let unit = triangle(1.0).unwrap().ratio();
        assert!(unit > 0.1, "{unit}");
        for scale in [1e-3, 1e4, 1e300, 1e307] {
            let s = triangle(scale).unwrap();
            assert!((s.ratio() - unit).abs() < 1e-12, "scale {scale}: {s:?}");
            assert!(
                s.across.is_finite() && s.across > 0.0,
                "scale {scale}: {s:?}"
            );
        }
        // collinear anchors far from the origin: exactly collinear
        let s =
            AnchorSpread::of(&[a(9000.0, 9000.0), a(9000.5, 9000.5), a(9001.0, 9001.0)]).unwrap();
        assert!(s.ratio() < 1e-20, "{s:?}");
        assert!(AnchorSpread::of(&[a(f64::NAN, 0.0), a(1.0, 0.0)]).is_none());
        // and so in a launch file: collinear is said of collinear anchors only
        let e = err(&GOOD
            .replace("x = 0.0, y = 0.0 }", "x = 9000.0, y = 9000.0 }")
            .replace("x = 10.0, y = 0.0 }", "x = 9000.5, y = 9000.5 }")
            .replace("x = 0.0, y = 10.0 }", "x = 9001.0, y = 9001.0 }"));
        assert_eq!(e.key(), Some("anchors"));
        assert!(e.to_string().contains("the anchors are collinear"), "{e}");
        // a tiny triangle is small, not collinear
        LaunchFile::from_toml_str(
            &GOOD
                .replace("x = 10.0, y = 0.0 }", "x = 0.001, y = 0.0 }")
                .replace("x = 0.0, y = 10.0 }", "x = 0.0, y = 0.001 }"),
            "x.toml",
        )
        .unwrap();
    }
}
