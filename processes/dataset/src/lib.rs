//! Recorded sensor streams, in memory, and what can be done with them offline.
//!
//! Why a crate of its own: real data arrives in many formats (a robot's MCAP recordings, the
//! TU Chemnitz dataset, a user's CSV files), but the estimators only ever need the same
//! three streams: timestamped anchor ranges, wheel odometry and, for evaluation, ground
//! truth. [`Dataset`] is that neutral form. Importers parse into it; `uwbnav import` writes
//! it as a recording; `uwbnav evaluate` runs the estimators over it.
//!
//! - [`tuc`]: the TU Chemnitz indoor UWB format (`range2`, `odom2diff`, `point2` lines).
//! - [`csv`]: uwbnav's generic CSV format (documented in launch/README.md, `uwbnav import`).
//! - [`sweep`]: assembling one-anchor-per-slot ranges into sweeps, as the estimator does.
//! - [`evaluate`]: ObF, EKF and plain least squares over a dataset, RMSE against truth
//!   interpolated to the estimate stamps, and coverage; bias calibration from a static start.
//! - [`import`]: a dataset as the samples and launch file of a recording (`uwbnav import`).
//! - [`recorded`]: a recording's inputs through the three estimators in lockstep, epoch for
//!   epoch as the estimator process cuts them (`uwbnav evaluate`).
#![forbid(unsafe_code)]

pub mod csv;
pub mod evaluate;
pub mod import;
pub mod recorded;
pub mod sweep;
pub mod tuc;

use serde::Serialize;

/// An anchor of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Anchor {
    /// Device id.
    pub id: u32,
    /// Position, m.
    pub position: [f64; 3],
}

impl From<&uwbnav_types::AnchorConfig> for Anchor {
    fn from(a: &uwbnav_types::AnchorConfig) -> Self {
        Self {
            id: a.id,
            position: a.position(),
        }
    }
}

/// One anchor range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimedRange {
    /// Time of the measurement, s.
    pub t: f64,
    /// Anchor id.
    pub anchor: u32,
    /// Range, m.
    pub range: f64,
    /// Its variance, m² (`None`: the consumer's default).
    pub variance: Option<f64>,
}

/// One odometry sample: the robot's twist at `t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimedOdometry {
    /// Time, s.
    pub t: f64,
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub omega: f64,
}

/// One ground-truth pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimedPose {
    /// Time, s.
    pub t: f64,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad, when known.
    pub theta: Option<f64>,
}

/// Recorded sensor streams, each sorted by time.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Dataset {
    /// The anchors.
    pub anchors: Vec<Anchor>,
    /// Ranges in time order.
    pub ranges: Vec<TimedRange>,
    /// Odometry in time order.
    pub odometry: Vec<TimedOdometry>,
    /// Ground truth in time order (may be empty).
    pub truth: Vec<TimedPose>,
}

/// A problem in an input file: which file, which line, what.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ParseError {
    /// The file.
    pub file: String,
    /// Line number, from 1 (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl ParseError {
    /// A problem at `line` of `file`.
    pub fn new(file: &str, line: usize, message: impl Into<String>) -> Self {
        Self {
            file: file.to_string(),
            line,
            message: message.into(),
        }
    }
}

impl Dataset {
    /// The anchor with this id.
    pub fn anchor(&self, id: u32) -> Option<&Anchor> {
        self.anchors.iter().find(|a| a.id == id)
    }

    /// The place in `anchors` of the anchor with this id.
    pub fn anchor_index(&self, id: u32) -> Option<usize> {
        self.anchors.iter().position(|a| a.id == id)
    }

    /// Sort every stream by time (stable), so importers may read in any order.
    pub fn sort(&mut self) {
        self.ranges.sort_by(|a, b| a.t.total_cmp(&b.t));
        self.odometry.sort_by(|a, b| a.t.total_cmp(&b.t));
        self.truth.sort_by(|a, b| a.t.total_cmp(&b.t));
    }

    /// Ground truth position at `t`, linearly interpolated; `None` outside its span.
    pub fn truth_at(&self, t: f64) -> Option<(f64, f64)> {
        let tr = &self.truth;
        let i = tr.partition_point(|p| p.t < t);
        if i < tr.len() && tr[i].t == t {
            return Some((tr[i].x, tr[i].y));
        }
        if i == 0 || i >= tr.len() {
            return None;
        }
        let (a, b) = (&tr[i - 1], &tr[i]);
        let w = (t - a.t) / (b.t - a.t);
        Some((a.x + w * (b.x - a.x), a.y + w * (b.y - a.y)))
    }

    /// Check the streams: at least three anchors with distinct ids, ranges of known anchors,
    /// finite values. Returns the first problem.
    pub fn check(&self, file: &str) -> Result<(), ParseError> {
        let err = |message: String| ParseError::new(file, 0, message);
        if self.anchors.len() < 3 {
            return Err(err(format!(
                "{} anchors: at least 3 are needed",
                self.anchors.len()
            )));
        }
        for (i, a) in self.anchors.iter().enumerate() {
            if self.anchors[..i].iter().any(|b| b.id == a.id) {
                return Err(err(format!("anchor {} is defined twice", a.id)));
            }
        }
        if self.ranges.is_empty() {
            return Err(err("no ranges".into()));
        }
        Ok(())
    }
}
