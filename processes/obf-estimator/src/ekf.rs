//! The extended Kalman filter baseline: unicycle motion model (eqs. 2-3) driven by odometry,
//! range-only measurement updates (eq. 1).
//!
//! State `s = (x, y, θ)`, covariance `P`. Prediction: `s' = f(s, v̂, ω̂)`,
//! `P' = F P Fᵀ + G Q Gᵀ` ([`crate::motion`]). Update: one scalar update per valid range,
//! `h(s) = |p - a|`, `H = [(x - X)/h, (y - Y)/h, 0]`, Joseph form. Sequential scalar updates
//! equal one batch update for independent ranges, up to the relinearisation between them.
//!
//! With `gate_sigma` a range whose normalised innovation exceeds the gate is skipped, but
//! only when at least three ranges (and half of them) pass: otherwise the prediction is the
//! likelier culprit and every range is taken, so the filter can never lock itself out.
//!
//! Unlike the ObF, an EKF needs an initial state. It is initialised from the first WLS fix
//! ([`crate::wls`]) with heading 0 and the uniform heading variance π²/3, so the comparison
//! with the ObF is fair: neither is told the start pose.

use nalgebra::{Matrix3, RowVector3, Vector3};
use unicycle::{Pose, wrap_angle};

use crate::estimate::{
    Estimate, EstimateFlags, Estimator, EstimatorParams, Odometry, UNKNOWN_HEADING_VAR,
    sweep_for_update,
};
use crate::motion::propagate;
use crate::ranges::{PlanarSet, RangeSet, planar_into};
use crate::wls::{FixError, wls_fix};

/// The EKF baseline.
#[derive(Debug, Clone)]
pub struct Ekf {
    params: EstimatorParams,
    last: Estimate,
    /// The epoch's valid ranges, in a set kept from epoch to epoch (see [`crate::Obf`]).
    valid: PlanarSet,
}

impl Ekf {
    /// An uninitialised filter.
    pub fn new(params: EstimatorParams) -> Self {
        Self {
            params,
            last: Estimate::none(),
            valid: PlanarSet::new(),
        }
    }
}

impl Estimator for Ekf {
    fn update(&mut self, ranges: &RangeSet, odometry: Odometry) -> Estimate {
        let aligned = sweep_for_update(&self.params, &self.last, ranges, odometry);
        let sweep = aligned.as_ref().unwrap_or(ranges);
        planar_into(
            sweep,
            self.params.tag_height,
            self.params.max_range,
            &mut self.valid,
        );
        let valid = &self.valid;
        let mut flags = EstimateFlags::default();
        if valid.rejected > 0 {
            flags.insert(EstimateFlags::RANGES_REJECTED);
        }
        if !self.last.is_valid() {
            // initialise from a WLS fix
            let est = match wls_fix(valid.as_slice()) {
                Ok(fix) => {
                    let mut cov = Matrix3::zeros();
                    cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&fix.xi);
                    cov[(2, 2)] = UNKNOWN_HEADING_VAR;
                    flags.insert(EstimateFlags::POSITION_FIX);
                    flags.insert(self.params.heading_flag(cov[(2, 2)]));
                    Estimate {
                        pose: Pose::new(fix.p.x, fix.p.y, 0.0),
                        cov,
                        flags,
                        ranges_used: valid.len() as u32,
                        ranges_rejected: valid.rejected,
                    }
                }
                Err(e) => {
                    let mut none = Estimate::none();
                    if e == FixError::Degenerate {
                        none.flags.insert(EstimateFlags::DEGENERATE_GEOMETRY);
                    }
                    none.flags.insert(flags);
                    none.ranges_rejected = valid.rejected;
                    none
                }
            };
            self.last = est;
            return est;
        }
        let (pose, mut p) = propagate(
            self.last.pose,
            self.last.cov,
            odometry.twist,
            odometry.dt,
            self.params.v_std,
            self.params.omega_std,
        );
        let mut s = Vector3::new(pose.x, pose.y, pose.theta);
        let mut used = 0u32;
        let mut gated = 0u32;
        // Gate only when most ranges agree with the prediction: when fewer than three (or
        // than half) would pass, the prediction is the likelier culprit, and gating would lock
        // the filter out of every measurement for good. Then every range is taken.
        let gate = self.params.gate_sigma.filter(|g| {
            let pass = valid
                .as_slice()
                .iter()
                .filter(|r| {
                    let (dx, dy) = (s.x - r.anchor.x, s.y - r.anchor.y);
                    let h = dx.hypot(dy);
                    if h < 1e-9 {
                        return true;
                    }
                    let hrow = RowVector3::new(dx / h, dy / h, 0.0);
                    let iv = (hrow * p * hrow.transpose())[0] + r.variance;
                    (r.range - h).powi(2) <= g * g * iv
                })
                .count();
            pass >= 3 && 2 * pass >= valid.len()
        });
        for r in valid.as_slice() {
            let dx = s.x - r.anchor.x;
            let dy = s.y - r.anchor.y;
            let h = dx.hypot(dy);
            if h < 1e-9 {
                continue; // on the anchor: the Jacobian is undefined
            }
            let hrow = RowVector3::new(dx / h, dy / h, 0.0);
            let ph = p * hrow.transpose();
            let innov_var = (hrow * ph)[0] + r.variance;
            if !(innov_var.is_finite() && innov_var > 0.0) {
                continue;
            }
            let innov = r.range - h;
            if let Some(gate) = gate
                && innov * innov > gate * gate * innov_var
            {
                gated += 1;
                continue;
            }
            let k = ph / innov_var;
            s += k * innov;
            let ikh = Matrix3::identity() - k * hrow;
            p = ikh * p * ikh.transpose() + k * r.variance * k.transpose();
            used += 1;
        }
        p = 0.5 * (p + p.transpose());
        if used >= 3 || (used > 0 && valid.len() >= 3) {
            flags.insert(EstimateFlags::POSITION_FIX);
        } else {
            flags.insert(EstimateFlags::DEAD_RECKONING);
            if valid.len() >= 3 && wls_fix(valid.as_slice()) == Err(FixError::Degenerate) {
                flags.insert(EstimateFlags::DEGENERATE_GEOMETRY);
            }
        }
        flags.insert(self.params.heading_flag(p[(2, 2)]));
        if gated > 0 {
            flags.insert(EstimateFlags::RANGES_GATED);
        }
        let est = Estimate {
            pose: Pose::new(s.x, s.y, wrap_angle(s.z)),
            cov: p,
            flags,
            ranges_used: used,
            ranges_rejected: valid.rejected + gated,
        };
        self.last = est;
        est
    }

    fn reset(&mut self) {
        self.last = Estimate::none();
    }

    fn name(&self) -> &'static str {
        "ekf"
    }

    fn last(&self) -> Estimate {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ranges::Range;
    use nalgebra::Vector2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};
    use unicycle::Twist;

    const TS: f64 = 0.1;

    fn sweep(p: Pose, anchors: &[(f64, f64)], sigma: f64, rng: &mut ChaCha8Rng) -> RangeSet {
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

    /// Position NEES of the EKF after convergence, over 2000 trials, on layouts of 3, 4 and 8
    /// anchors: the mean lies in the two-sided 95 % interval of χ²(2n)/n and the sample
    /// covariance trace is within 10 % of the mean predicted trace.
    #[test]
    fn monte_carlo_consistency_after_convergence() {
        let layouts = crate::testutil::LAYOUTS;
        let n = 2000;
        let (lo, hi) = crate::testutil::chi2_mean_interval(2, n);
        let (sigma, v_std, omega_std) = (0.05, 0.02, 0.02);
        let params = EstimatorParams::new(v_std, omega_std);
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let nv = Normal::new(0.0, v_std).unwrap();
        let nw = Normal::new(0.0, omega_std).unwrap();
        for (li, layout) in layouts.iter().enumerate() {
            let mut nees = 0.0;
            let mut pred = 0.0;
            let mut errs = Vec::with_capacity(n);
            for _ in 0..n {
                let mut f = Ekf::new(params);
                let mut truth = Pose::new(2.0, 2.0, 0.5);
                let tw = Twist::new(0.6, 0.3);
                f.update(&sweep(truth, layout, sigma, &mut rng), Odometry::default());
                for _ in 0..40 {
                    truth = unicycle::step(truth, tw, TS);
                    let meas =
                        Twist::new(tw.v + nv.sample(&mut rng), tw.omega + nw.sample(&mut rng));
                    f.update(
                        &sweep(truth, layout, sigma, &mut rng),
                        Odometry::new(meas, TS),
                    );
                }
                let e = f.last();
                let err = e.position() - Vector2::new(truth.x, truth.y);
                nees += (err.transpose() * e.xi().try_inverse().unwrap() * err)[0];
                pred += e.xi().trace();
                errs.push(err);
            }
            let mean_nees = nees / n as f64;
            let mean = errs.iter().sum::<Vector2<f64>>() / n as f64;
            let sample_tr =
                errs.iter().map(|e| (e - mean).norm_squared()).sum::<f64>() / (n as f64 - 1.0);
            let pred = pred / n as f64;
            assert!(
                mean_nees > lo && mean_nees < hi,
                "layout {li}: NEES {mean_nees:.3} not in [{lo:.3}, {hi:.3}]"
            );
            assert!(
                (sample_tr / pred - 1.0).abs() < 0.1,
                "layout {li}: trace {sample_tr} vs {pred}"
            );
        }
    }

    #[test]
    fn converges_from_an_unknown_heading() {
        let anchors = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let params = EstimatorParams::new(0.01, 0.01);
        let mut f = Ekf::new(params);
        let mut truth = Pose::new(2.0, 5.0, 2.5);
        let tw = Twist::new(0.5, 0.0);
        let e0 = f.update(&sweep(truth, &anchors, 0.02, &mut rng), Odometry::default());
        assert!(e0.flags.contains(EstimateFlags::HEADING_UNKNOWN));
        for _ in 0..60 {
            truth = unicycle::step(truth, tw, TS);
            f.update(
                &sweep(truth, &anchors, 0.02, &mut rng),
                Odometry::new(tw, TS),
            );
        }
        let e = f.last();
        assert!(
            wrap_angle(e.pose.theta - truth.theta).abs() < 0.1,
            "{} vs {}",
            e.pose.theta,
            truth.theta
        );
        assert!(!e.flags.contains(EstimateFlags::HEADING_UNKNOWN));
    }
}
