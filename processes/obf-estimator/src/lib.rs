//! Pose estimation from UWB ranges and wheel odometry: the observability-based filter (ObF)
//! of the paper, an extended Kalman filter baseline, and plain least-squares multilateration.
//!
//! Why this crate: the estimators are the mathematics the whole project stands on, so they
//! live apart from any process, clock or I/O, work on stack-sized data only (no heap
//! allocation per update) and are tested hard here: Monte Carlo consistency of their
//! covariances, invariance properties, and degenerate input.
//!
//! - [`wls`]: the position fix of eqs. (5)-(10) with its covariance Ξ of eq. (9), the plain
//!   least-squares baseline, and Ξ evaluated at a hypothetical position (used by the planner).
//! - [`motion`]: propagation of a pose and its covariance Γ through the unicycle (EKF-style
//!   first-order propagation of eqs. 2-3).
//! - [`obf`]: the ObF: WLS position, heading from the chord of two fixes (eqs. 11-12, 19),
//!   covariance Γ (eq. 13); dead reckoning when fewer than three ranges are valid.
//! - [`ekf`]: the EKF baseline with range-only updates: the unicycle driven by odometry, or
//!   constant velocity without odometry.
//! - [`wls`] also has unweighted least squares by Gauss-Newton ([`wls::gn_fix`]), the
//!   baseline a user computes.
//! - [`ranges`]: the fixed-capacity set of ranges one update consumes, and its validation.
//! - [`epochs`]: the cutting of the range and odometry sample streams into epochs, shared by
//!   the estimator process and `uwbnav evaluate`.
//!
//! Both filters implement [`Estimator`], so every comparison can run either.
#![forbid(unsafe_code)]

pub mod ekf;
pub mod epochs;
pub mod estimate;
pub mod motion;
pub mod obf;
pub mod ranges;
pub mod wls;

pub use ekf::Ekf;
pub use estimate::{Estimate, EstimateFlags, Estimator, EstimatorParams, Odometry};
pub use obf::Obf;
pub use ranges::{Range, RangeSet};
pub use uwbnav_types::MAX_ANCHORS;
pub use wls::{FixError, PositionFix};

/// Build the estimator a launch file asks for.
pub fn from_config(lf: &uwbnav_types::LaunchFile) -> Box<dyn Estimator + Send> {
    let params = EstimatorParams::from_config(lf);
    match lf.estimator.kind {
        uwbnav_types::EstimatorKind::Obf => Box::new(Obf::new(params)),
        uwbnav_types::EstimatorKind::Ekf => Box::new(Ekf::new(params)),
    }
}

/// Helpers shared by the statistical tests.
#[cfg(test)]
pub(crate) mod testutil {
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};
    use unicycle::Pose;

    use crate::{Range, RangeSet};

    /// One simultaneous sweep from `p` to every anchor at `(x, y, 0)`, each range with
    /// Gaussian noise of σ `sigma` and that variance.
    pub fn sweep(p: Pose, anchors: &[(f64, f64)], sigma: f64, rng: &mut ChaCha8Rng) -> RangeSet {
        let n = Normal::new(0.0, sigma).unwrap();
        let mut s = RangeSet::new();
        for &(x, y) in anchors {
            let d = (p.x - x).hypot(p.y - y) + n.sample(rng);
            s.push(Range::new(
                nalgebra::Vector3::new(x, y, 0.0),
                d,
                sigma * sigma,
            ));
        }
        s
    }

    /// The anchor layouts of the consistency tests: 3, 4 and 8 anchors.
    pub const LAYOUTS: [&[(f64, f64)]; 3] = [
        &[(0.0, 0.0), (10.0, 2.0), (3.0, 9.0)],
        &[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)],
        &[
            (0.0, 0.0),
            (5.0, -1.0),
            (10.0, 0.0),
            (11.0, 5.0),
            (10.0, 10.0),
            (5.0, 11.0),
            (0.0, 10.0),
            (-1.0, 5.0),
        ],
    ];

    /// Two-sided 95 % interval of the mean of `n` independent χ²(`dof`) values, i.e. of
    /// χ²(n·dof)/n (Wilson–Hilferty approximation, accurate to 1e-4 here).
    pub fn chi2_mean_interval(dof: usize, n: usize) -> (f64, f64) {
        let k = (dof * n) as f64;
        let q = |z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
        (q(-1.959964) / n as f64, q(1.959964) / n as f64)
    }
}
