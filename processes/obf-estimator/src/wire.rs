//! The [`PoseEstimate`] sample and the library's [`Estimate`], both ways.
//!
//! Why here: the estimator process publishes what [`Estimator::update`](crate::Estimator)
//! returns, and the planner, the resumed estimator and the tools read it back; one pair of
//! functions keeps the covariance's layout (row-major) and the flags' split (the estimator's
//! bits under [`pose_flags::ESTIMATOR_MASK`], the pipeline's above) in one place.

use nalgebra::Matrix3;
use unicycle::Pose;
use uwbnav_types::samples::{Header, PoseEstimate, pose_flags};

use crate::{Estimate, EstimateFlags};

/// A covariance as the sample carries it: row-major.
pub fn cov_to_wire(c: &Matrix3<f64>) -> [f64; 9] {
    [
        c[(0, 0)],
        c[(0, 1)],
        c[(0, 2)],
        c[(1, 0)],
        c[(1, 1)],
        c[(1, 2)],
        c[(2, 0)],
        c[(2, 1)],
        c[(2, 2)],
    ]
}

/// The library's estimate that a sample describes: pose, covariance, the estimator's own
/// flags (the pipeline's bits dropped) and the range counts.
pub fn estimate_of(s: &PoseEstimate) -> Estimate {
    Estimate {
        pose: Pose::new(s.x, s.y, s.theta),
        cov: Matrix3::from_row_slice(&s.cov),
        flags: EstimateFlags(s.flags & pose_flags::ESTIMATOR_MASK),
        ranges_used: s.ranges_used,
        ranges_rejected: s.ranges_rejected,
    }
}

/// The sample of an estimate: its pose, covariance, flags and range counts under `header`.
/// The pipeline's fields (its flags above the estimator's, the epoch, the trigger, the
/// input seqs and the oldest origin) are zero, for the caller to fill.
pub fn sample_of(e: &Estimate, header: Header) -> PoseEstimate {
    PoseEstimate {
        header,
        x: e.pose.x,
        y: e.pose.y,
        theta: e.pose.theta,
        cov: cov_to_wire(&e.cov),
        oldest_origin_mono_ns: 0,
        flags: e.flags.0 & pose_flags::ESTIMATOR_MASK,
        ranges_used: e.ranges_used,
        ranges_rejected: e.ranges_rejected,
        epoch: 0,
        trigger: 0,
        reserved: 0,
        last_range_seq: 0,
        last_odometry_seq: 0,
    }
}

/// Every number of the sample is finite: a sample never carries a NaN.
pub fn is_finite(s: &PoseEstimate) -> bool {
    s.x.is_finite() && s.y.is_finite() && s.theta.is_finite() && s.cov.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate() -> Estimate {
        Estimate {
            pose: Pose::new(1.25, -3.5, 0.75),
            cov: Matrix3::new(0.04, 0.001, 0.002, 0.001, 0.05, 0.003, 0.002, 0.003, 0.09),
            flags: EstimateFlags(EstimateFlags::POSITION_FIX.0 | EstimateFlags::RANGES_GATED.0),
            ranges_used: 4,
            ranges_rejected: 1,
        }
    }

    #[test]
    fn an_estimate_survives_the_round_trip_bit_for_bit() {
        let e = estimate();
        assert_eq!(estimate_of(&sample_of(&e, Header::default())), e);
    }

    #[test]
    fn the_covariance_travels_row_major() {
        let mut c = Matrix3::zeros();
        c[(0, 1)] = 1.0;
        c[(2, 0)] = 2.0;
        let w = cov_to_wire(&c);
        assert_eq!((w[1], w[6]), (1.0, 2.0));
        assert_eq!(Matrix3::from_row_slice(&w), c);
    }

    #[test]
    fn the_pipelines_flags_are_not_the_estimators() {
        let mut s = sample_of(&estimate(), Header::default());
        s.flags |= pose_flags::DEGRADED | pose_flags::IMPLAUSIBLE;
        assert_eq!(estimate_of(&s).flags, estimate().flags);
    }

    #[test]
    fn a_nan_anywhere_is_not_finite() {
        let s = sample_of(&estimate(), Header::default());
        assert!(is_finite(&s));
        for i in 0..12 {
            let mut t = s;
            match i {
                0 => t.x = f64::NAN,
                1 => t.y = f64::INFINITY,
                2 => t.theta = f64::NAN,
                k => t.cov[k - 3] = f64::NAN,
            }
            assert!(!is_finite(&t), "field {i}");
        }
    }
}
