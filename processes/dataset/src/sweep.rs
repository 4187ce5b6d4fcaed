//! Assembling ranges taken one anchor per slot into sweeps, and odometry into intervals.
//!
//! The UWB devices range one anchor per slot, round robin. A *sweep* is complete when every
//! anchor has a range newer than the previous epoch; its epoch is the time of the range that
//! completed it, and every range carries its age (epoch minus its own time), which the
//! estimator uses to align it ([`obf_estimator::ranges::align_to_epoch`]). When an anchor
//! goes silent the sweep is closed anyway once `timeout` has passed since the previous epoch
//! and at least three anchors are fresh, so one dead anchor does not stop the estimator.

use nalgebra::Vector3;
use obf_estimator::{Range, RangeSet};
use unicycle::Twist;
use uwbnav_types::MAX_ANCHORS;

use crate::{Dataset, TimedOdometry};

/// One completed sweep.
#[derive(Debug, Clone, Copy)]
pub struct Sweep {
    /// Epoch time, s.
    pub t: f64,
    /// The ranges, with their ages.
    pub ranges: RangeSet,
    /// Every anchor contributed (false: closed by the timeout).
    pub complete: bool,
}

/// Builds sweeps from ranges arriving one at a time.
#[derive(Debug, Clone)]
pub struct SweepAssembler {
    anchors: [Vector3<f64>; MAX_ANCHORS],
    latest: [Option<(f64, f64, f64)>; MAX_ANCHORS],
    m: usize,
    last_epoch: Option<f64>,
    timeout: f64,
}

impl SweepAssembler {
    /// An assembler for these anchor positions (index = anchor index), closing incomplete
    /// sweeps after `timeout` seconds.
    pub fn new(anchors: &[Vector3<f64>], timeout: f64) -> Self {
        let mut a = [Vector3::zeros(); MAX_ANCHORS];
        let m = anchors.len().min(MAX_ANCHORS);
        a[..m].copy_from_slice(&anchors[..m]);
        Self {
            anchors: a,
            latest: [None; MAX_ANCHORS],
            m,
            last_epoch: None,
            timeout,
        }
    }

    /// An assembler for the anchors of `ds` (an anchor's index is its place in
    /// `ds.anchors`, [`Dataset::anchor_index`]).
    pub fn of_dataset(ds: &Dataset, timeout: f64) -> Self {
        let positions: Vec<Vector3<f64>> = ds
            .anchors
            .iter()
            .map(|a| Vector3::from(a.position))
            .collect();
        Self::new(&positions, timeout)
    }

    fn fresh(&self) -> usize {
        self.latest[..self.m].iter().filter(|l| l.is_some()).count()
    }

    /// Add the range of anchor `index` taken at `t`; returns a sweep when one completes.
    pub fn push(&mut self, index: usize, t: f64, range: f64, variance: f64) -> Option<Sweep> {
        if index >= self.m {
            return None;
        }
        self.latest[index] = Some((t, range, variance));
        let fresh = self.fresh();
        let timed_out = self.last_epoch.is_some_and(|e| t - e >= self.timeout);
        if fresh == self.m || (timed_out && fresh >= 3) {
            Some(self.close(t, fresh == self.m))
        } else {
            None
        }
    }

    fn close(&mut self, t: f64, complete: bool) -> Sweep {
        let mut set = RangeSet::new();
        for i in 0..self.m {
            if let Some((ti, r, v)) = self.latest[i].take() {
                let mut range = Range::new(self.anchors[i], r, v);
                range.age = (t - ti).max(0.0);
                set.push(range);
            }
        }
        self.last_epoch = Some(t);
        Sweep {
            t,
            ranges: set,
            complete,
        }
    }
}

/// Mean twist over `[t0, t1]` from odometry samples held until the next one (zero-order
/// hold); zero before the first sample.
pub fn mean_twist(odometry: &[TimedOdometry], t0: f64, t1: f64) -> Twist {
    if t1 <= t0 || odometry.is_empty() {
        return Twist::ZERO;
    }
    let (mut sv, mut sw) = (0.0, 0.0);
    let start = odometry.partition_point(|o| o.t <= t0).saturating_sub(1);
    for (k, o) in odometry.iter().enumerate().skip(start) {
        if o.t >= t1 {
            break;
        }
        let a = o.t.max(t0);
        let b = odometry.get(k + 1).map_or(t1, |n| n.t.min(t1));
        if b > a && o.t <= a {
            sv += o.v * (b - a);
            sw += o.omega * (b - a);
        }
    }
    Twist::new(sv / (t1 - t0), sw / (t1 - t0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The corners of a unit square.
    const SQUARE: [Vector3<f64>; 4] = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 1.0, 0.0),
    ];

    #[test]
    fn round_robin_makes_complete_sweeps_with_ages() {
        let mut s = SweepAssembler::new(&SQUARE[..3], 1.0);
        assert!(s.push(0, 0.0, 1.0, 0.01).is_none());
        assert!(s.push(1, 0.1, 1.0, 0.01).is_none());
        let w = s.push(2, 0.2, 1.0, 0.01).unwrap();
        assert!(w.complete && w.t == 0.2 && w.ranges.len() == 3);
        let ages: Vec<f64> = w.ranges.as_slice().iter().map(|r| r.age).collect();
        assert!((ages[0] - 0.2).abs() < 1e-12 && (ages[1] - 0.1).abs() < 1e-12 && ages[2] == 0.0);
    }

    #[test]
    fn a_silent_anchor_times_out_with_three_fresh() {
        let mut s = SweepAssembler::new(&SQUARE, 0.5);
        for (i, t) in [(0, 0.0), (1, 0.1), (2, 0.2)] {
            assert!(s.push(i, t, 1.0, 0.01).is_none());
        }
        assert!(s.push(3, 0.3, 1.0, 0.01).is_some());
        // anchor 3 dies
        assert!(s.push(0, 0.4, 1.0, 0.01).is_none());
        assert!(s.push(1, 0.5, 1.0, 0.01).is_none());
        let w = s.push(2, 0.8, 1.0, 0.01).unwrap();
        assert!(!w.complete && w.ranges.len() == 3);
    }

    #[test]
    fn mean_twist_holds_samples() {
        let o = [
            TimedOdometry {
                t: 0.0,
                v: 1.0,
                omega: 0.0,
            },
            TimedOdometry {
                t: 0.5,
                v: 3.0,
                omega: 1.0,
            },
        ];
        let tw = mean_twist(&o, 0.0, 1.0);
        assert!((tw.v - 2.0).abs() < 1e-12 && (tw.omega - 0.5).abs() < 1e-12);
        let tw = mean_twist(&o, 0.25, 0.5);
        assert!((tw.v - 1.0).abs() < 1e-12);
        assert_eq!(mean_twist(&o, 1.0, 1.0), Twist::ZERO);
        assert_eq!(mean_twist(&[], 0.0, 1.0), Twist::ZERO);
    }
}
