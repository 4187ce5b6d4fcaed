//! The holds on the estimate itself: outside the operating area (the fence), or flagged
//! implausible by the estimator (its ranges cannot explain it). The planner process asks
//! [`Guard::check`] about every estimate before planning on it and holds the robot (a zero
//! command with the returned reason) instead of planning when it names one.
//!
//! - **Implausible** (`pose_flags::IMPLAUSIBLE`): held while the estimate is flagged; planning
//!   resumes at the first estimate that is not (the estimator's window has passed again).
//! - **Fence**: held from the first estimate outside the area ([`Fence::clearance`] below
//!   zero) until an estimate is inside again by three of its position standard deviations
//!   (`3 √Tr Ξ`). The hysteresis is what keeps a robot that stopped just beyond the edge from
//!   creeping on: its estimates scatter about where it stands, a few centimetres, and each one
//!   that fell just inside would otherwise plan one more step towards the goal, past the edge.
//!   A robot held outside stays held (an operator moves it, or ends the run); an estimate
//!   that jumped out and back (an outlier) releases the hold at once. While an estimate is
//!   implausible its position says nothing, so it neither sets nor releases the fence hold.
//!
//! Estimates with no position yet (`NO_ESTIMATE`) are not tested (the planner holds on them by
//! itself). With `[fence] enabled = false` nothing holds. Pure: no clock, no I/O, nothing
//! allocated per estimate.

use obf_estimator::{Estimate, EstimateFlags};
use uwbnav_types::LaunchFile;
use uwbnav_types::geometry::Fence;
use uwbnav_types::samples::hold_reason;

/// A fence hold is released by an estimate inside the area by this many of its position
/// standard deviations `√Tr Ξ`.
pub const RESUME_SIGMAS: f64 = 3.0;

/// The fence and the plausibility holds of one run (see the module documentation).
#[derive(Debug, Clone)]
pub struct Guard {
    fence: Fence,
    enabled: bool,
    /// Holding for the fence until an estimate is inside by [`RESUME_SIGMAS`].
    outside: bool,
}

impl Guard {
    /// A guard of `fence`; `enabled = false` holds nothing.
    pub fn new(fence: Fence, enabled: bool) -> Self {
        Self {
            fence,
            enabled,
            outside: false,
        }
    }

    /// The guard of a launch file's `[fence]`.
    pub fn from_config(lf: &LaunchFile) -> Self {
        Self::new(lf.fence(), lf.fence.enabled)
    }

    /// The guard holds at all (`[fence] enabled`).
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// The operating area.
    pub fn fence(&self) -> &Fence {
        &self.fence
    }

    /// The hold reason for `est` ([`hold_reason::FENCE`], [`hold_reason::IMPLAUSIBLE`]), or
    /// [`hold_reason::NONE`] to plan on it; `implausible` is its `IMPLAUSIBLE` flag.
    pub fn check(&mut self, est: &Estimate, implausible: bool) -> u8 {
        if !self.enabled {
            return hold_reason::NONE;
        }
        if implausible {
            return hold_reason::IMPLAUSIBLE;
        }
        if est.flags.contains(EstimateFlags::NO_ESTIMATE) {
            return if self.outside {
                hold_reason::FENCE
            } else {
                hold_reason::NONE
            };
        }
        let clearance = self.fence.clearance([est.pose.x, est.pose.y]);
        // NaN (not max(0): that would make a NaN zero) for a trace that is not a variance
        let tr = est.xi().trace();
        let std = if tr >= 0.0 { tr.sqrt() } else { f64::NAN };
        if self.outside {
            // a NaN in Ξ or the position never releases it
            if clearance >= 0.0 && clearance >= RESUME_SIGMAS * std {
                self.outside = false;
            }
        } else if clearance.is_nan() || clearance < 0.0 {
            self.outside = true;
        }
        if self.outside {
            hold_reason::FENCE
        } else {
            hold_reason::NONE
        }
    }

    /// Holding for the fence.
    pub fn outside(&self) -> bool {
        self.outside
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use unicycle::Pose;

    fn est(x: f64, y: f64, std: f64) -> Estimate {
        Estimate {
            pose: Pose::new(x, y, 0.0),
            cov: Matrix3::from_diagonal(&nalgebra::Vector3::new(
                std * std / 2.0,
                std * std / 2.0,
                0.01,
            )),
            flags: EstimateFlags::POSITION_FIX,
            ranges_used: 4,
            ranges_rejected: 0,
        }
    }

    fn square() -> Guard {
        Guard::new(
            Fence::Polygon(vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]),
            true,
        )
    }

    #[test]
    fn an_estimate_outside_holds_until_one_is_well_inside() {
        let mut g = square();
        assert_eq!(g.check(&est(2.0, 2.0, 0.05), false), hold_reason::NONE);
        assert_eq!(g.check(&est(3.9, 2.0, 0.05), false), hold_reason::NONE);
        assert_eq!(g.check(&est(4.02, 2.0, 0.05), false), hold_reason::FENCE);
        // scatter about where it stopped, just inside: still held
        assert_eq!(g.check(&est(3.99, 2.0, 0.05), false), hold_reason::FENCE);
        assert_eq!(g.check(&est(3.9, 2.0, 0.05), false), hold_reason::FENCE);
        assert!(g.outside());
        // three standard deviations inside: released
        assert_eq!(g.check(&est(3.84, 2.0, 0.05), false), hold_reason::NONE);
        assert!(!g.outside());
        // an uncertain estimate needs to be further in
        assert_eq!(g.check(&est(-1.0, 2.0, 0.5), false), hold_reason::FENCE);
        assert_eq!(g.check(&est(1.0, 2.0, 0.5), false), hold_reason::FENCE);
        assert_eq!(g.check(&est(2.0, 2.0, 0.5), false), hold_reason::NONE);
        // a NaN covariance never releases it
        assert_eq!(g.check(&est(5.0, 2.0, 0.05), false), hold_reason::FENCE);
        assert_eq!(g.check(&est(2.0, 2.0, f64::NAN), false), hold_reason::FENCE);
        assert_eq!(
            g.check(&est(f64::NAN, 2.0, 0.05), false),
            hold_reason::FENCE
        );
    }

    #[test]
    fn implausible_estimates_hold_and_leave_the_fence_as_it_was() {
        let mut g = square();
        assert_eq!(
            g.check(&est(9.0, 9.0, 0.05), true),
            hold_reason::IMPLAUSIBLE
        );
        assert!(!g.outside(), "an implausible position sets nothing");
        assert_eq!(g.check(&est(2.0, 2.0, 0.05), false), hold_reason::NONE);
        assert_eq!(g.check(&est(5.0, 2.0, 0.05), false), hold_reason::FENCE);
        assert_eq!(
            g.check(&est(2.0, 2.0, 0.05), true),
            hold_reason::IMPLAUSIBLE
        );
        assert!(g.outside(), "nor releases anything");
        // no estimate yet: not tested, but a fence hold stays
        let none = Estimate::none();
        assert_eq!(g.check(&none, false), hold_reason::FENCE);
        assert_eq!(square().check(&none, false), hold_reason::NONE);
    }

    #[test]
    fn a_disabled_guard_holds_nothing() {
        let mut g = Guard::new(Fence::Off, false);
        assert_eq!(g.check(&est(1e6, 1e6, 0.05), true), hold_reason::NONE);
        // the default fence of a launch file: the hull of anchors, start and goal + 3 m
        let lf = uwbnav_types::LaunchFile::from_toml_str(
            "anchors = [{ id = 1, x = 0, y = 0 }, { id = 2, x = 6, y = 0 }, { id = 3, x = 0, y = 6 }]\n\
             start = { x = 1, y = 1 }\ngoal = { x = 2, y = 2 }\n",
            "t.toml",
        )
        .unwrap();
        let mut g = Guard::from_config(&lf);
        assert_eq!(g.fence().kind(), "hull+margin");
        assert_eq!(g.check(&est(-2.9, 3.0, 0.05), false), hold_reason::NONE);
        assert_eq!(g.check(&est(-3.1, 3.0, 0.05), false), hold_reason::FENCE);
    }
}
