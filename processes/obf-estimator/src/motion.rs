//! First-order propagation of a pose and its covariance Γ through the unicycle (eqs. 2-3):
//! `Γ' = F Γ Fᵀ + G Q Gᵀ` with `F = ∂s'/∂s`, `G = ∂s'/∂(v, ω)` and
//! `Q = diag(σv², σω²)`. Used by the EKF's prediction and by the ObF when it dead-reckons.

use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use unicycle::{Pose, Twist, sinc};

use crate::odometry::Odometry;

/// Odometry travel below which the robot is taken to stand still while a filter waits for a
/// chord long enough to tell its heading (the chord then starts at the newest fix), m.
pub const STANDING_STILL: f64 = 1e-3;

/// The odometry summed over several epochs: `∫v dt`, `∫ω dt` and the time. What a filter
/// that waits for a long chord (the EKF's initialisation, the ObF's re-acquisition after lost
/// odometry) knows of the motion since the chord's first fix.
#[derive(Debug, Clone, Copy, Default)]
pub struct Travel {
    /// `∫v dt`, m (negative driving backwards).
    pub v_dt: f64,
    /// `∫ω dt`, rad.
    pub w_dt: f64,
    /// The time, s.
    pub dt: f64,
}

impl Travel {
    /// Add one epoch's odometry.
    pub fn add(&mut self, o: Odometry) {
        self.v_dt += o.twist.v * o.dt;
        self.w_dt += o.twist.omega * o.dt;
        self.dt += o.dt;
    }

    /// The mean twist over the whole interval.
    pub fn odometry(&self) -> Odometry {
        let dt = self.dt.max(f64::MIN_POSITIVE);
        Odometry::new(Twist::new(self.v_dt / dt, self.w_dt / dt), self.dt)
    }
}

/// Derivative of `sinc` (series below 1e-3).
#[inline]
pub fn dsinc(x: f64) -> f64 {
    if x.abs() < 1e-3 {
        let x2 = x * x;
        -x / 3.0 + x * x2 / 30.0 - x * x2 * x2 / 840.0
    } else {
        (x * x.cos() - x.sin()) / (x * x)
    }
}

/// Jacobians `(F, G)` of one exact step at `pose` under `twist` over `dt`.
#[inline]
pub fn jacobians(pose: Pose, twist: Twist, dt: f64) -> (Matrix3<f64>, Matrix3x2<f64>) {
    let phi = 0.5 * twist.omega * dt;
    let sc = sinc(phi);
    let chord = twist.v * dt * sc;
    let dir = pose.theta + phi;
    let (s, c) = unicycle::sin_cos(dir);
    let (dx, dy) = (chord * c, chord * s);
    let f = Matrix3::new(1.0, 0.0, -dy, 0.0, 1.0, dx, 0.0, 0.0, 1.0);
    // ∂chord/∂v = dt sinc φ; ∂chord/∂ω = v dt sinc'(φ) dt/2; ∂dir/∂ω = dt/2
    let dcv = dt * sc;
    let dcw = twist.v * dt * dsinc(phi) * 0.5 * dt;
    let g = Matrix3x2::new(
        dcv * c,
        dcw * c - dy * 0.5 * dt,
        dcv * s,
        dcw * s + dx * 0.5 * dt,
        0.0,
        dt,
    );
    (f, g)
}

/// The covariance of the motion no odometry saw over `unobserved` seconds, the end of a lost
/// stretch of which `before` seconds were taken earlier: the robot may have driven at any
/// speed up to `max_speed` in any direction and turned at any rate up to `max_turn_rate`, each
/// bound taken as one standard deviation over the whole stretch (a drift held for the whole
/// stretch, not noise that averages out), so this piece adds `bound² ((before + unobserved)² -
/// before²)`. A wide prior on purpose: after a gap of the odometry the filter must not trust a
/// heading it could not follow, or the fixes' chords (weak next to odometry) take tens of
/// seconds to correct it, and the planner steers by a wrong heading meanwhile. After a
/// third of a second's gap at 3 rad/s the heading is unknown.
pub fn unobserved_motion(
    unobserved: f64,
    before: f64,
    max_speed: f64,
    max_turn_rate: f64,
) -> Matrix3<f64> {
    let u = unobserved.max(0.0);
    let b = before.max(0.0);
    // (b + u)² - b², exactly 0 for u = 0
    let grown = u * (2.0 * b + u);
    let pos = max_speed * max_speed * grown;
    Matrix3::from_diagonal(&nalgebra::Vector3::new(
        pos,
        pos,
        max_turn_rate * max_turn_rate * grown,
    ))
}

/// Propagate pose and covariance one step with odometry noise `(v_std, omega_std)`.
#[inline]
pub fn propagate(
    pose: Pose,
    cov: Matrix3<f64>,
    twist: Twist,
    dt: f64,
    v_std: f64,
    omega_std: f64,
) -> (Pose, Matrix3<f64>) {
    let (f, g) = jacobians(pose, twist, dt);
    let q = Matrix2::new(v_std * v_std, 0.0, 0.0, omega_std * omega_std);
    let next = unicycle::step(pose, twist, dt);
    let cov = f * cov * f.transpose() + g * q * g.transpose();
    (next, 0.5 * (cov + cov.transpose()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_central_differences() {
        let dt = 0.1;
        for &(th, v, w) in &[
            (0.3, 0.8, 1.2),
            (-2.0, 0.5, 1e-6),
            (1.0, 0.0, 0.5),
            (3.0, 1.0, -2.5),
        ] {
            let pose = Pose::new(1.0, 2.0, th);
            let tw = Twist::new(v, w);
            let (f, g) = jacobians(pose, tw, dt);
            let h = 1e-6;
            let f_of = |p: Pose, t: Twist| {
                let n = unicycle::step(p, t, dt);
                [n.x, n.y, n.theta]
            };
            let num_col = |a: [f64; 3], b: [f64; 3]| {
                [
                    (a[0] - b[0]) / (2.0 * h),
                    (a[1] - b[1]) / (2.0 * h),
                    (a[2] - b[2]) / (2.0 * h),
                ]
            };
            let cols = [
                num_col(
                    f_of(Pose::new(1.0 + h, 2.0, th), tw),
                    f_of(Pose::new(1.0 - h, 2.0, th), tw),
                ),
                num_col(
                    f_of(Pose::new(1.0, 2.0 + h, th), tw),
                    f_of(Pose::new(1.0, 2.0 - h, th), tw),
                ),
                num_col(
                    f_of(Pose::new(1.0, 2.0, th + h), tw),
                    f_of(Pose::new(1.0, 2.0, th - h), tw),
                ),
            ];
            for (j, col) in cols.iter().enumerate() {
                for i in 0..3 {
                    assert!(
                        (f[(i, j)] - col[i]).abs() < 1e-7,
                        "F[{i},{j}] at {th},{v},{w}"
                    );
                }
            }
            let gcols = [
                num_col(
                    f_of(pose, Twist::new(v + h, w)),
                    f_of(pose, Twist::new(v - h, w)),
                ),
                num_col(
                    f_of(pose, Twist::new(v, w + h)),
                    f_of(pose, Twist::new(v, w - h)),
                ),
            ];
            for (j, col) in gcols.iter().enumerate() {
                for i in 0..3 {
                    assert!(
                        (g[(i, j)] - col[i]).abs() < 1e-7,
                        "G[{i},{j}] at {th},{v},{w}: {} vs {}",
                        g[(i, j)],
                        col[i]
                    );
                }
            }
        }
    }

    #[test]
    fn dsinc_is_continuous() {
        // both branches agree with the series' value at the switch
        let x = 1e-3;
        let series = -x / 3.0 + x * x * x / 30.0;
        assert!((dsinc(x * (1.0 - 1e-9)) - series).abs() < 1e-12);
        assert!((dsinc(x * (1.0 + 1e-9)) - series).abs() < 1e-12);
        assert_eq!(dsinc(0.0), 0.0);
    }
}
