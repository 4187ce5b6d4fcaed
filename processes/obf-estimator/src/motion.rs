//! First-order propagation of a pose and its covariance Γ through the unicycle (eqs. 2-3):
//! `Γ' = F Γ Fᵀ + G Q Gᵀ` with `F = ∂s'/∂s`, `G = ∂s'/∂(v, ω)` and
//! `Q = diag(σv², σω²)`. Used by the EKF's prediction and by the ObF when it dead-reckons.

use nalgebra::{Matrix2, Matrix3, Matrix3x2};
use unicycle::{Pose, Twist, sinc};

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

/// The covariance of the motion no odometry saw over `unobserved` seconds: the robot may
/// have driven at any speed up to `max_speed` in any direction and turned at any rate up to
/// `max_turn_rate`, each bound taken as one standard deviation. A wide prior on purpose:
/// after a gap of the odometry the filter must not trust a heading it could not follow, or
/// the fixes' chords (weak next to odometry) take tens of seconds to correct it, and the
/// planner steers by a wrong heading meanwhile. After a second's gap at 3 rad/s the heading
/// is unknown, and the next chords decide it.
pub fn unobserved_motion(unobserved: f64, max_speed: f64, max_turn_rate: f64) -> Matrix3<f64> {
    let u = unobserved.max(0.0);
    let pos = (max_speed * u).powi(2);
    Matrix3::from_diagonal(&nalgebra::Vector3::new(
        pos,
        pos,
        (max_turn_rate * u).powi(2),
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
