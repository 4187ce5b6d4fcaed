//! Simulated sensors.
//!
//! - UWB: `z = |p_tag - a| + bias_a + n`, `n ~ N(0, σρ²)`, the tag at `robot.tag_height`;
//!   with probability `nlos_probability` a non-line-of-sight outlier adds `U(0, nlos_max)`.
//!   A range is never negative (clamped at 0, as a device would report).
//! - Encoders: `v̂ = v + N(0, σv²)`, `ω̂ = ω + N(0, σω²)`; over no time, zero.

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use unicycle::{Pose, Twist};
use uwbnav_types::{LaunchFile, MAX_ANCHORS};

use crate::rng::Noise;

/// One anchor as the simulator sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimAnchor {
    /// Device id.
    pub id: u32,
    /// Position, m.
    pub position: Vector3<f64>,
    /// Constant range bias, m.
    pub bias: f64,
}

/// The sensor models of a launch file.
#[derive(Debug, Clone, Copy)]
pub struct Sensors {
    anchors: [SimAnchor; MAX_ANCHORS],
    m: usize,
    /// σρ, m.
    pub range_std: f64,
    /// σv, m/s.
    pub v_std: f64,
    /// σω, rad/s.
    pub omega_std: f64,
    /// Outlier probability.
    pub nlos_probability: f64,
    /// Largest outlier, m.
    pub nlos_max: f64,
    /// Tag height, m.
    pub tag_height: f64,
}

impl Sensors {
    /// The sensors a launch file describes.
    pub fn from_config(lf: &LaunchFile) -> Self {
        let mut anchors = [SimAnchor {
            id: 0,
            position: Vector3::zeros(),
            bias: 0.0,
        }; MAX_ANCHORS];
        let m = lf.anchors.len().min(MAX_ANCHORS);
        for (i, a) in lf.anchors.iter().take(m).enumerate() {
            anchors[i] = SimAnchor {
                id: a.id,
                position: Vector3::new(a.x, a.y, a.z),
                bias: a.bias,
            };
        }
        Self {
            anchors,
            m,
            range_std: lf.noise.range_std,
            v_std: lf.noise.v_std,
            omega_std: lf.noise.omega_std,
            nlos_probability: lf.noise.nlos_probability,
            nlos_max: lf.noise.nlos_max,
            tag_height: lf.robot.tag_height,
        }
    }

    /// The anchors.
    pub fn anchors(&self) -> &[SimAnchor] {
        &self.anchors[..self.m]
    }

    /// The true distance from the tag at `pose` to anchor `i`.
    #[inline]
    pub fn true_range(&self, i: usize, pose: &Pose) -> f64 {
        let a = &self.anchors[i].position;
        let dz = a.z - self.tag_height;
        ((pose.x - a.x).powi(2) + (pose.y - a.y).powi(2) + dz * dz).sqrt()
    }

    /// A noisy range to anchor `i` from `pose`.
    #[inline]
    pub fn range<R: Rng + ?Sized>(&self, i: usize, pose: &Pose, rng: &mut R) -> f64 {
        let n: f64 = rng.sample(StandardNormal);
        let mut z = self.true_range(i, pose) + self.anchors[i].bias + self.range_std * n;
        if self.nlos_probability > 0.0 && rng.random::<f64>() < self.nlos_probability {
            z += self.nlos_max * rng.random::<f64>();
        }
        z.max(0.0)
    }

    /// [`Sensors::range`] with the random numbers of `noise` (the same draws in the same
    /// order).
    #[inline]
    pub fn range_with<N: Noise + ?Sized>(&self, i: usize, pose: &Pose, noise: &mut N) -> f64 {
        let n = noise.normal();
        let mut z = self.true_range(i, pose) + self.anchors[i].bias + self.range_std * n;
        if self.nlos_probability > 0.0 && noise.uniform() < self.nlos_probability {
            z += self.nlos_max * noise.uniform();
        }
        z.max(0.0)
    }

    /// Noisy odometry of the true twist.
    #[inline]
    pub fn odometry<R: Rng + ?Sized>(&self, twist: Twist, rng: &mut R) -> Twist {
        let nv: f64 = rng.sample(StandardNormal);
        let nw: f64 = rng.sample(StandardNormal);
        Twist::new(twist.v + self.v_std * nv, twist.omega + self.omega_std * nw)
    }

    /// The measured odometry of the mean twist `twist` over `dt` s: [`Sensors::odometry`]
    /// when time passed; over no time (the first sample, at time 0) nothing was driven, so
    /// zero, with nothing drawn, as in the closed loop's first update.
    #[inline]
    pub fn odometry_over<R: Rng + ?Sized>(&self, twist: Twist, dt: f64, rng: &mut R) -> Twist {
        if dt > 0.0 {
            self.odometry(twist, rng)
        } else {
            Twist::ZERO
        }
    }

    /// [`Sensors::odometry`] with the random numbers of `noise`.
    #[inline]
    pub fn odometry_with<N: Noise + ?Sized>(&self, twist: Twist, noise: &mut N) -> Twist {
        let nv = noise.normal();
        let nw = noise.normal();
        Twist::new(twist.v + self.v_std * nv, twist.omega + self.omega_std * nw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::run_rng;

    #[test]
    fn odometry_over_no_time_is_zero_and_draws_nothing() {
        let lf = LaunchFile::from_toml_str(
            r#"
            anchors = [ { id = 1, x = 0.0, y = 0.0 }, { id = 2, x = 10.0, y = 0.0 },
                        { id = 3, x = 10.0, y = 10.0 } ]
            start = { x = 1.0, y = 1.0 }
            goal = { x = 9.0, y = 8.0 }
            "#,
            "t.toml",
        )
        .expect("a valid launch file");
        let s = Sensors::from_config(&lf);
        let twist = Twist::new(0.5, 0.2);
        let (mut a, mut b) = (run_rng(3, 2), run_rng(3, 2));
        assert_eq!(s.odometry_over(twist, 0.0, &mut a), Twist::ZERO);
        // the stream is where it was: the next draw is the first
        assert_eq!(
            s.odometry_over(twist, 0.1, &mut a),
            s.odometry(twist, &mut b)
        );
    }
}
