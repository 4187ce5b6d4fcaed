//! The scene of a run, built from the pipeline's samples: what a viewer's 3D panel shows.
//!
//! Why a crate of its own: two processes draw the same picture in two encodings. The
//! live view (`processes/live-view`) serves it over the Foxglove WebSocket protocol as
//! protobuf `foxglove.SceneUpdate`; the recorder (`processes/recording`, module `scene`)
//! writes it into the MCAP file as CDR `foxglove_msgs/msg/SceneUpdate`, so that a recording
//! opens in Foxglove with the same 3D view the robot showed live. The picture is decided
//! once, here, free of I/O and of either encoding: samples in, plain primitives out
//! ([`Entity`]: spheres, texts, lines, cylinders in the `map` frame), and the unit tests check
//! the geometry (ellipse axes of a known covariance, circle radii, bounded paths) without a
//! socket or a file. How those primitives map onto Foxglove's schema is decided here too,
//! once for both encodings ([`scene_encoding!`]); each encoder only names its message types.
//! The fixtures of the tests (a launch file, samples) are the module `testing`, behind the
//! feature of that name, for the tests of the crates that feed the scene as well.
//!
//! What is drawn ([`SceneModel::entities`]):
//! - `anchors`: a sphere and a text label (`A<id>`) per anchor, at its height (static: see
//!   [`SceneModel::static_entities`]);
//! - `goal`: a flat disc of the goal tolerance's radius, and a label (static);
//! - `ranges`: the range circles of the last complete sweep, in the plane of the tag
//!   (`robot.tag_height`), each of the radius the estimator uses: the range projected onto
//!   that plane, `sqrt(ρ² - (z_anchor - h_tag)²)` (the range itself when the anchor is at
//!   the tag's height); NLOS-flagged ranges of the simulation are drawn in orange;
//! - `estimate`: the estimated position (a sphere), its heading (a line), and the 1σ and 2σ
//!   ellipses of the position block of Γ (x, y rows and columns);
//! - `truth` (simulation only): the true position and heading;
//! - `path/estimate`, `path/truth`: the paths so far, each at most [`SceneModel::path_len`]
//!   points (the oldest dropped), a point kept only once the robot moved [`PATH_STEP`] from
//!   the last one (the 200 Hz truth would otherwise fill it with standing still).

use std::collections::VecDeque;

use uwbnav_types::LaunchFile;
use uwbnav_types::samples::{GroundTruth, PoseEstimate, UwbRange, range_quality};

#[cfg(any(test, feature = "testing"))]
pub mod testing;

/// The frame every entity is in.
pub const FRAME_MAP: &str = "map";
/// The robot's frame (the child of `map` in the transforms).
pub const FRAME_BASE: &str = "base_link";
/// A path keeps a new point only this far from its last one, m.
pub const PATH_STEP: f64 = 0.02;
/// The default bound of a path, points (at [`PATH_STEP`]: 40 m of travel at least).
pub const DEFAULT_PATH_LEN: usize = 2000;
/// Points of a drawn circle or ellipse.
pub const CIRCLE_POINTS: usize = 64;

/// A colour, RGBA in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgba(pub [f64; 4]);

/// The colours of the scene (one place, so both encodings agree).
pub mod colours {
    use super::Rgba;
    /// Anchors.
    pub const ANCHOR: Rgba = Rgba([0.10, 0.45, 0.95, 1.0]);
    /// Range circles.
    pub const RANGE: Rgba = Rgba([0.10, 0.45, 0.95, 0.5]);
    /// Range circles of simulated NLOS outliers.
    pub const RANGE_NLOS: Rgba = Rgba([1.0, 0.55, 0.0, 0.8]);
    /// The estimate, its heading and path.
    pub const ESTIMATE: Rgba = Rgba([0.85, 0.10, 0.10, 1.0]);
    /// Its 1σ ellipse.
    pub const SIGMA1: Rgba = Rgba([0.85, 0.10, 0.10, 0.9]);
    /// Its 2σ ellipse.
    pub const SIGMA2: Rgba = Rgba([0.85, 0.10, 0.10, 0.45]);
    /// The truth and its path.
    pub const TRUTH: Rgba = Rgba([0.15, 0.65, 0.15, 1.0]);
    /// The goal's tolerance disc.
    pub const GOAL: Rgba = Rgba([0.95, 0.80, 0.10, 0.45]);
    /// Labels.
    pub const LABEL: Rgba = Rgba([1.0, 1.0, 1.0, 1.0]);
}

/// A sphere: centre and diameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Sphere {
    /// Centre (x, y, z), m.
    pub center: [f64; 3],
    /// Diameter, m.
    pub diameter: f64,
    /// Colour.
    pub color: Rgba,
}

/// A text label that faces the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Text {
    /// Where, m.
    pub position: [f64; 3],
    /// What.
    pub text: String,
    /// Font size, px (scale invariant).
    pub font_size: f64,
    /// Colour.
    pub color: Rgba,
}

/// How a line's points connect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    /// 0-1, 1-2, ..., (n-2)-(n-1).
    Strip,
    /// A strip closed back to its first point.
    Loop,
}

/// A polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// How the points connect.
    pub kind: LineKind,
    /// The points (x, y, z), m.
    pub points: Vec<[f64; 3]>,
    /// Thickness, m.
    pub thickness: f64,
    /// Colour.
    pub color: Rgba,
}

/// An upright cylinder (a disc when flat).
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    /// Centre (x, y, z), m.
    pub center: [f64; 3],
    /// Diameter, m.
    pub diameter: f64,
    /// Height, m.
    pub height: f64,
    /// Colour.
    pub color: Rgba,
}

/// One entity of the scene: what a viewer replaces as a whole when an update with its id
/// arrives.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Entity {
    /// Its id (`anchors`, `estimate`, ...).
    pub id: String,
    /// Spheres.
    pub spheres: Vec<Sphere>,
    /// Labels.
    pub texts: Vec<Text>,
    /// Lines.
    pub lines: Vec<Line>,
    /// Cylinders.
    pub cylinders: Vec<Cylinder>,
}

impl Entity {
    /// An entity with nothing in it yet.
    pub fn new(id: impl Into<String>) -> Self {
        Self {
            id: id.into(),
            ..Self::default()
        }
    }
}

/// An encoding of the scene in Foxglove's schema: defines `scene_entity(e, stamp)` (an
/// [`Entity`] as a `SceneEntity` in the frame `map`) and `scene_update(entities, stamp)` (a
/// `SceneUpdate` replacing them), the one mapping of the scene's primitives onto Foxglove's
/// schema for both encodings of it: the live view's protobuf `foxglove.SceneUpdate` and the
/// recording's CDR `foxglove_msgs/msg/SceneUpdate`.
///
/// Why a macro: the two encodings' messages have the same fields of different types
/// (protobuf wraps each message field in an `Option`, and its line type is an `i32`), so
/// one function cannot build both; the mapping (which primitive, the sizes, what faces the
/// viewer, what is in pixels) is written here once and cannot differ between them. The
/// caller names its stamp type and how a stamp is written in an entity, its message types,
/// and how it writes a pose at a point (not rotated), a size `[x, y, z]`, a colour, a
/// point and a [`LineKind`] (Foxglove's numbers: `LINE_STRIP` 0, `LINE_LOOP` 1). What the
/// scene does not draw (arrows, cubes, triangles, models, metadata, deletions) is the
/// message's default, as is the lifetime (until replaced).
#[macro_export]
macro_rules! scene_encoding {
    (
        stamp: $Stamp:ty => $timestamp:expr;
        $Update:ident { $Entity:ident { $Sphere:ident, $Cylinder:ident, $Line:ident, $Text:ident } };
        pose: $pose:expr, size: $size:expr, color: $color:expr, point: $point:expr,
        line_type: $line_type:expr $(,)?
    ) => {
        /// One entity of the scene in this encoding, in the frame `map`.
        pub fn scene_entity(e: &$crate::Entity, stamp: $Stamp) -> $Entity {
            let sphere = |s: &$crate::Sphere| $Sphere {
                pose: ($pose)(s.center),
                size: ($size)([s.diameter; 3]),
                color: ($color)(s.color),
            };
            let cylinder = |c: &$crate::Cylinder| $Cylinder {
                pose: ($pose)(c.center),
                size: ($size)([c.diameter, c.diameter, c.height]),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: ($color)(c.color),
            };
            let line = |l: &$crate::Line| $Line {
                r#type: ($line_type)(l.kind),
                pose: ($pose)([0.0; 3]),
                thickness: l.thickness,
                scale_invariant: false,
                points: l.points.iter().map(|p| ($point)(*p)).collect(),
                color: ($color)(l.color),
                colors: Vec::new(),
                indices: Vec::new(),
            };
            let text = |t: &$crate::Text| $Text {
                pose: ($pose)(t.position),
                billboard: true,
                font_size: t.font_size,
                scale_invariant: true,
                color: ($color)(t.color),
                text: t.text.clone(),
            };
            $Entity {
                timestamp: ($timestamp)(stamp),
                frame_id: $crate::FRAME_MAP.into(),
                id: e.id.clone(),
                spheres: e.spheres.iter().map(sphere).collect(),
                cylinders: e.cylinders.iter().map(cylinder).collect(),
                lines: e.lines.iter().map(line).collect(),
                texts: e.texts.iter().map(text).collect(),
                ..$Entity::default()
            }
        }

        /// A scene update replacing `entities` (and deleting nothing).
        pub fn scene_update(entities: &[$crate::Entity], stamp: $Stamp) -> $Update {
            $Update {
                deletions: Vec::new(),
                entities: entities.iter().map(|e| scene_entity(e, stamp)).collect(),
            }
        }
    };
}

/// The axes of a covariance ellipse at 1σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipse {
    /// The semi-major axis, m (√ of the larger eigenvalue).
    pub major: f64,
    /// The semi-minor axis, m (√ of the smaller eigenvalue).
    pub minor: f64,
    /// Angle of the major axis from x, rad.
    pub angle: f64,
}

/// The 1σ ellipse of the 2×2 covariance `[[xx, xy], [xy, yy]]`. Negative eigenvalues (a
/// covariance rounding made slightly indefinite) and non-finite entries give zero axes,
/// never NaN.
pub fn covariance_ellipse(xx: f64, xy: f64, yy: f64) -> Ellipse {
    if !(xx.is_finite() && xy.is_finite() && yy.is_finite()) {
        return Ellipse {
            major: 0.0,
            minor: 0.0,
            angle: 0.0,
        };
    }
    let mean = 0.5 * (xx + yy);
    let d = (0.5 * (xx - yy)).hypot(xy);
    Ellipse {
        major: (mean + d).max(0.0).sqrt(),
        minor: (mean - d).max(0.0).sqrt(),
        angle: 0.5 * (2.0 * xy).atan2(xx - yy),
    }
}

/// `n` points of the ellipse `e` scaled by `k` (σ) around `(cx, cy)` at height `z`.
pub fn ellipse_points(cx: f64, cy: f64, z: f64, e: &Ellipse, k: f64, n: usize) -> Vec<[f64; 3]> {
    let (s, c) = e.angle.sin_cos();
    (0..n)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            let (a, b) = (k * e.major * t.cos(), k * e.minor * t.sin());
            [cx + c * a - s * b, cy + s * a + c * b, z]
        })
        .collect()
}

/// `n` points of the circle of radius `r` around `(cx, cy)` at height `z`.
pub fn circle_points(cx: f64, cy: f64, z: f64, r: f64, n: usize) -> Vec<[f64; 3]> {
    let e = Ellipse {
        major: r,
        minor: r,
        angle: 0.0,
    };
    ellipse_points(cx, cy, z, &e, 1.0, n)
}

/// A path bounded in length: the newest `cap` points, each at least [`PATH_STEP`] from the
/// one before.
#[derive(Debug, Clone)]
pub struct BoundedPath {
    points: VecDeque<[f64; 2]>,
    cap: usize,
    step: f64,
}

impl BoundedPath {
    /// An empty path of at most `cap` points (at least 2), a point every [`PATH_STEP`].
    pub fn new(cap: usize) -> Self {
        Self::with_step(cap, PATH_STEP)
    }

    /// An empty path of at most `cap` points (at least 2), a point every `step` m.
    pub fn with_step(cap: usize, step: f64) -> Self {
        Self {
            points: VecDeque::new(),
            cap: cap.max(2),
            step: if step.is_finite() {
                step.max(0.0)
            } else {
                PATH_STEP
            },
        }
    }

    /// Add a position (kept when it moved the path's step from the last one; non-finite
    /// ones are not drawn).
    pub fn push(&mut self, x: f64, y: f64) {
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        if let Some(last) = self.points.back()
            && (last[0] - x).hypot(last[1] - y) < self.step
        {
            return;
        }
        if self.points.len() == self.cap {
            self.points.pop_front();
        }
        self.points.push_back([x, y]);
    }

    /// Its points, oldest first.
    pub fn points(&self) -> impl ExactSizeIterator<Item = &[f64; 2]> {
        self.points.iter()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// No point yet.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// One range of a sweep, as drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeCircle {
    /// The anchor's id.
    pub anchor_id: u32,
    /// Its centre (the anchor's x, y), m.
    pub center: [f64; 2],
    /// The measured range ρ, m.
    pub range: f64,
    /// The radius drawn: ρ projected onto the tag's plane, m (0 when ρ is below the
    /// height difference: the estimator rejects such a range).
    pub radius: f64,
    /// A simulated NLOS outlier.
    pub nlos: bool,
}

/// A pose as drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseView {
    /// Pipeline time, ns.
    pub stamp_ns: i64,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub theta: f64,
}

/// The scene's state: the launch file's fixed part and the latest samples.
#[derive(Debug, Clone)]
pub struct SceneModel {
    anchors: Vec<(u32, [f64; 3])>,
    goal: [f64; 2],
    tolerance: f64,
    tag_height: f64,
    /// The sweep being received: its epoch and its ranges.
    sweep: Option<(u64, Vec<RangeCircle>)>,
    /// The last complete (or last superseded) sweep.
    last_sweep: Vec<RangeCircle>,
    estimate: Option<(PoseView, [f64; 3])>,
    truth: Option<PoseView>,
    est_path: BoundedPath,
    truth_path: BoundedPath,
}

impl SceneModel {
    /// The scene of a launch file, paths of at most `path_len` points.
    pub fn new(lf: &LaunchFile, path_len: usize) -> Self {
        Self::with_path_step(lf, path_len, PATH_STEP)
    }

    /// The scene of a launch file, paths of at most `path_len` points a `step` m apart (a
    /// recording keeps a coarser path than the live view: it writes the scene many times).
    pub fn with_path_step(lf: &LaunchFile, path_len: usize, step: f64) -> Self {
        Self {
            anchors: lf.anchors.iter().map(|a| (a.id, [a.x, a.y, a.z])).collect(),
            goal: [lf.goal.x, lf.goal.y],
            tolerance: lf.goal.tolerance,
            tag_height: lf.robot.tag_height,
            sweep: None,
            last_sweep: Vec::new(),
            estimate: None,
            truth: None,
            est_path: BoundedPath::with_step(path_len, step),
            truth_path: BoundedPath::with_step(path_len, step),
        }
    }

    /// The bound of each path, points.
    pub fn path_len(&self) -> usize {
        self.est_path.cap
    }

    /// A range: it joins its sweep; the sweep is drawn once its last slot arrived (or the
    /// next sweep began).
    pub fn on_range(&mut self, r: &UwbRange) {
        let dz = r.anchor[2] - self.tag_height;
        let h2 = r.range * r.range - dz * dz;
        let circle = RangeCircle {
            anchor_id: r.anchor_id,
            center: [r.anchor[0], r.anchor[1]],
            range: r.range,
            radius: if h2.is_finite() && h2 > 0.0 {
                h2.sqrt()
            } else {
                0.0
            },
            nlos: r.quality & range_quality::SIM_NLOS != 0,
        };
        match &mut self.sweep {
            Some((epoch, v)) if *epoch == r.epoch => v.push(circle),
            other => {
                if let Some((_, v)) = other.take() {
                    self.last_sweep = v;
                }
                *other = Some((r.epoch, vec![circle]));
            }
        }
        if r.slot + 1 >= r.sweep_len
            && let Some((_, v)) = self.sweep.take()
        {
            self.last_sweep = v;
        }
    }

    /// An estimate: the pose, its position covariance and the path.
    pub fn on_estimate(&mut self, e: &PoseEstimate) {
        let view = PoseView {
            stamp_ns: e.header.stamp_ns,
            x: e.x,
            y: e.y,
            theta: e.theta,
        };
        self.estimate = Some((view, [e.cov[0], 0.5 * (e.cov[1] + e.cov[3]), e.cov[4]]));
        self.est_path.push(e.x, e.y);
    }

    /// The ground truth (simulation): the true pose and its path.
    pub fn on_truth(&mut self, t: &GroundTruth) {
        self.truth = Some(PoseView {
            stamp_ns: t.header.stamp_ns,
            x: t.x,
            y: t.y,
            theta: t.theta,
        });
        self.truth_path.push(t.x, t.y);
    }

    /// The last estimate.
    pub fn estimate(&self) -> Option<PoseView> {
        self.estimate.map(|(p, _)| p)
    }

    /// The 1σ ellipse of the last estimate.
    pub fn estimate_ellipse(&self) -> Option<Ellipse> {
        self.estimate
            .map(|(_, [xx, xy, yy])| covariance_ellipse(xx, xy, yy))
    }

    /// The last truth.
    pub fn truth(&self) -> Option<PoseView> {
        self.truth
    }

    /// The circles of the last sweep.
    pub fn last_sweep(&self) -> &[RangeCircle] {
        &self.last_sweep
    }

    /// The truth's path.
    pub fn truth_path(&self) -> &BoundedPath {
        &self.truth_path
    }

    /// The entities that never change during a run: the anchors and the goal. A viewer that
    /// connects late needs them at once (the live view republishes them to it).
    pub fn static_entities(&self) -> Vec<Entity> {
        let mut anchors = Entity::new("anchors");
        for (id, p) in &self.anchors {
            anchors.spheres.push(Sphere {
                center: *p,
                diameter: 0.3,
                color: colours::ANCHOR,
            });
            anchors.texts.push(Text {
                position: [p[0], p[1], p[2] + 0.4],
                text: format!("A{id}"),
                font_size: 14.0,
                color: colours::LABEL,
            });
        }
        let mut goal = Entity::new("goal");
        goal.cylinders.push(Cylinder {
            center: [self.goal[0], self.goal[1], 0.005],
            diameter: 2.0 * self.tolerance,
            height: 0.01,
            color: colours::GOAL,
        });
        goal.lines.push(Line {
            kind: LineKind::Loop,
            points: circle_points(
                self.goal[0],
                self.goal[1],
                0.01,
                self.tolerance,
                CIRCLE_POINTS,
            ),
            thickness: 0.02,
            color: colours::GOAL,
        });
        goal.texts.push(Text {
            position: [self.goal[0], self.goal[1], 0.3],
            text: format!("goal ±{:.2} m", self.tolerance),
            font_size: 14.0,
            color: colours::LABEL,
        });
        vec![anchors, goal]
    }

    /// The entities that follow the samples: the range circles, the estimate with its
    /// ellipses, the truth and the paths. An entity without data yet is left out.
    pub fn dynamic_entities(&self) -> Vec<Entity> {
        let mut out = Vec::new();
        let z = self.tag_height;
        if !self.last_sweep.is_empty() {
            let mut e = Entity::new("ranges");
            for c in &self.last_sweep {
                e.lines.push(Line {
                    kind: LineKind::Loop,
                    points: circle_points(c.center[0], c.center[1], z, c.radius, CIRCLE_POINTS),
                    thickness: 0.02,
                    color: if c.nlos {
                        colours::RANGE_NLOS
                    } else {
                        colours::RANGE
                    },
                });
            }
            out.push(e);
        }
        if let (Some(p), Some(ell)) = (self.estimate(), self.estimate_ellipse()) {
            let mut e = pose_entity("estimate", &p, z, 0.15, colours::ESTIMATE);
            for (k, color) in [(1.0, colours::SIGMA1), (2.0, colours::SIGMA2)] {
                e.lines.push(Line {
                    kind: LineKind::Loop,
                    points: ellipse_points(p.x, p.y, z, &ell, k, CIRCLE_POINTS),
                    thickness: 0.02,
                    color,
                });
            }
            out.push(e);
        }
        if let Some(t) = self.truth {
            out.push(pose_entity("truth", &t, z, 0.12, colours::TRUTH));
        }
        for (id, path, color) in [
            ("path/estimate", &self.est_path, colours::ESTIMATE),
            ("path/truth", &self.truth_path, colours::TRUTH),
        ] {
            if path.len() >= 2 {
                let mut e = Entity::new(id);
                e.lines.push(Line {
                    kind: LineKind::Strip,
                    points: path.points().map(|p| [p[0], p[1], z]).collect(),
                    thickness: 0.015,
                    color,
                });
                out.push(e);
            }
        }
        out
    }

    /// Every entity: the static ones, then the dynamic ones.
    pub fn entities(&self) -> Vec<Entity> {
        let mut v = self.static_entities();
        v.extend(self.dynamic_entities());
        v
    }
}

/// A pose at height `z`: a sphere of `diameter` and a 0.4 m line along its heading.
fn pose_entity(id: &str, p: &PoseView, z: f64, diameter: f64, color: Rgba) -> Entity {
    let (s, c) = p.theta.sin_cos();
    Entity {
        spheres: vec![Sphere {
            center: [p.x, p.y, z],
            diameter,
            color,
        }],
        lines: vec![Line {
            kind: LineKind::Strip,
            points: vec![[p.x, p.y, z], [p.x + 0.4 * c, p.y + 0.4 * s, z]],
            thickness: 0.03,
            color,
        }],
        ..Entity::new(id)
    }
}

/// The quaternion (x, y, z, w) of a rotation by `yaw` about z.
pub fn yaw_quaternion(yaw: f64) -> [f64; 4] {
    let (s, c) = (0.5 * yaw).sin_cos();
    [0.0, 0.0, s, c]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{estimate, launch_file, range, truth};

    fn dist(p: &[f64; 3], c: [f64; 2]) -> f64 {
        (p[0] - c[0]).hypot(p[1] - c[1])
    }

    #[test]
    fn ellipse_axes_of_a_known_covariance() {
        // diagonal: the axes are the standard deviations, the major one along y
        let e = covariance_ellipse(0.04, 0.0, 0.09);
        assert!((e.major - 0.3).abs() < 1e-12 && (e.minor - 0.2).abs() < 1e-12);
        assert!((e.angle.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // [[2, 1], [1, 2]]: eigenvalues 3 and 1, the major axis at 45°
        let e = covariance_ellipse(2.0, 1.0, 2.0);
        assert!((e.major - 3f64.sqrt()).abs() < 1e-12);
        assert!((e.minor - 1.0).abs() < 1e-12);
        assert!((e.angle - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // the drawn 2σ ellipse reaches 2√3 along 45°
        let pts = ellipse_points(1.0, 2.0, 0.0, &e, 2.0, 8);
        assert!((dist(&pts[0], [1.0, 2.0]) - 2.0 * 3f64.sqrt()).abs() < 1e-12);
        assert!((pts[0][0] - 1.0 - pts[0][1] + 2.0).abs() < 1e-12);
        // indefinite or NaN: zero axes, no NaN
        let e = covariance_ellipse(-1.0, 0.0, -1.0);
        assert_eq!((e.major, e.minor), (0.0, 0.0));
        let e = covariance_ellipse(f64::NAN, 0.0, 1.0);
        assert_eq!((e.major, e.minor), (0.0, 0.0));
    }

    #[test]
    fn the_estimate_entity_carries_its_1_and_2_sigma_ellipses() {
        let mut s = SceneModel::new(&launch_file(), 10);
        let mut cov = [0.0; 9];
        cov[0] = 0.04;
        cov[4] = 0.01;
        cov[8] = 0.001;
        s.on_estimate(&estimate(3.0, 4.0, cov));
        let ents = s.dynamic_entities();
        let e = ents
            .iter()
            .find(|e| e.id == "estimate")
            .expect("an estimate");
        let loops: Vec<_> = e
            .lines
            .iter()
            .filter(|l| l.kind == LineKind::Loop)
            .collect();
        assert_eq!(loops.len(), 2);
        let far = |l: &Line| {
            l.points
                .iter()
                .map(|p| dist(p, [3.0, 4.0]))
                .fold(0.0, f64::max)
        };
        assert!((far(loops[0]) - 0.2).abs() < 1e-9, "{}", far(loops[0]));
        assert!((far(loops[1]) - 0.4).abs() < 1e-9, "{}", far(loops[1]));
    }

    #[test]
    fn circle_radii_equal_the_ranges_projected_onto_the_tag_plane() {
        let mut s = SceneModel::new(&launch_file(), 10);
        s.on_range(&range(1, [0.0, 0.0, 0.0], 5.0, 0, 0));
        s.on_range(&range(2, [10.0, 0.0, 0.0], 6.5, 0, 1));
        assert!(s.last_sweep().is_empty(), "the sweep is not complete yet");
        // anchor 3 is 2 m above the tag: its circle is the range projected, √(ρ² - 2²)
        s.on_range(&range(3, [0.0, 10.0, 2.0], 2.5, 0, 2));
        let sweep = s.last_sweep();
        assert_eq!(sweep.len(), 3);
        assert_eq!(sweep[0].radius, 5.0);
        assert_eq!(sweep[1].radius, 6.5);
        assert!((sweep[2].radius - 1.5).abs() < 1e-12);
        let ents = s.dynamic_entities();
        let r = ents.iter().find(|e| e.id == "ranges").expect("ranges");
        for (line, c) in r.lines.iter().zip(sweep) {
            for p in &line.points {
                assert!((dist(p, c.center) - c.radius).abs() < 1e-9);
            }
        }
        // a next sweep replaces the circles once it is complete
        s.on_range(&range(1, [0.0, 0.0, 0.0], 4.0, 1, 0));
        assert_eq!(s.last_sweep().len(), 3);
        assert_eq!(s.last_sweep()[0].range, 5.0);
        // a sweep cut short (its last slot lost) is shown when the next one begins
        s.on_range(&range(1, [0.0, 0.0, 0.0], 3.0, 2, 0));
        assert_eq!(s.last_sweep().len(), 1);
        assert_eq!(s.last_sweep()[0].range, 4.0);
    }

    #[test]
    fn paths_are_bounded_and_skip_standing_still() {
        let mut p = BoundedPath::new(5);
        for i in 0..100 {
            p.push(i as f64 * 0.1, 0.0);
            p.push(i as f64 * 0.1 + 0.001, 0.0); // standing still: not kept
        }
        p.push(f64::NAN, 0.0);
        assert_eq!(p.len(), 5);
        let xs: Vec<f64> = p.points().map(|q| q[0]).collect();
        assert!(
            (xs[0] - 9.5).abs() < 1e-9 && (xs[4] - 9.9).abs() < 1e-9,
            "{xs:?}"
        );

        let mut s = SceneModel::new(&launch_file(), 50);
        for i in 0..1000 {
            s.on_truth(&truth(i, i as f64 * 0.05, 0.0));
        }
        assert_eq!(s.truth_path().len(), 50);
        let ents = s.dynamic_entities();
        let path = ents.iter().find(|e| e.id == "path/truth").expect("a path");
        assert_eq!(path.lines[0].points.len(), 50);
        assert!(ents.iter().all(|e| e.id != "path/estimate"));
    }

    #[test]
    fn static_entities_are_the_anchors_and_the_goal_disc() {
        let s = SceneModel::new(&launch_file(), 10);
        let st = s.static_entities();
        assert_eq!(st[0].id, "anchors");
        assert_eq!(st[0].spheres.len(), 3);
        assert_eq!(st[0].texts[2].text, "A3");
        assert_eq!(st[0].spheres[2].center, [0.0, 10.0, 2.0]);
        assert_eq!(st[1].id, "goal");
        assert_eq!(st[1].cylinders[0].diameter, 1.0);
        assert!(s.dynamic_entities().is_empty());
    }

    #[test]
    fn yaw_quaternion_is_unit_and_about_z() {
        let q = yaw_quaternion(std::f64::consts::FRAC_PI_2);
        assert!((q[2] - 0.5f64.sqrt()).abs() < 1e-12 && (q[3] - 0.5f64.sqrt()).abs() < 1e-12);
    }
}
