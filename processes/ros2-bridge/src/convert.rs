//! The pipeline's samples as ROS 2 messages, and back.

use ros2_msgs::{
    Header, Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Time,
    Transform, Twist, Vector3,
};

/// The variance given to what the planar estimate does not estimate (z, roll, pitch), m² and
/// rad²: large, so that a 3-D consumer (robot_localization) ignores them (REP-103's "unknown"
/// would be -1 on the diagonal's first element, which means "ignore the whole message").
pub const UNKNOWN_VARIANCE: f64 = 1e6;

/// The estimate `(x, y, θ)` with its row-major 3×3 covariance of (x, y, θ) as
/// `geometry_msgs/PoseWithCovarianceStamped` in `frame` at `stamp`: the covariance of (x, y,
/// yaw) at the indices of ROS's 6×6 (x, y, z, roll, pitch, yaw) matrix, 0 1 5 / 6 7 11 /
/// 30 31 35; z, roll and pitch get [`UNKNOWN_VARIANCE`].
pub fn pose_message(
    (x, y, theta): (f64, f64, f64),
    cov: &[f64; 9],
    stamp: Time,
    frame: &str,
) -> PoseWithCovarianceStamped {
    let mut c = [0.0; 36];
    const AT: [usize; 3] = [0, 1, 5];
    for (i, &r) in AT.iter().enumerate() {
        for (j, &k) in AT.iter().enumerate() {
            c[6 * r + k] = cov[3 * i + j];
        }
    }
    for d in [2, 3, 4] {
        c[6 * d + d] = UNKNOWN_VARIANCE;
    }
    PoseWithCovarianceStamped {
        header: Header {
            stamp,
            frame_id: frame.to_string(),
        },
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point { x, y, z: 0.0 },
                orientation: Quaternion::from_yaw(theta),
            },
            covariance: c,
        },
    }
}

/// A quaternion's yaw.
pub fn yaw_of(q: &Quaternion) -> f64 {
    q.yaw()
}

/// REP-105's `map -> odom`: the transform that puts the robot's odometry frame where the
/// estimate says the robot is. With the estimate `map_base` = (x, y, θ) of the robot in `map`
/// and the robot's own odometry `odom_base` in `odom` at the same time, `map_odom = map_base
/// ∘ odom_base⁻¹`.
pub fn map_to_odom(map_base: (f64, f64, f64), odom_base: (f64, f64, f64)) -> Transform {
    let (x, y, th) = map_base;
    let (ox, oy, oth) = odom_base;
    let dth = th - oth;
    let (s, c) = dth.sin_cos();
    Transform {
        translation: Vector3 {
            x: x - (c * ox - s * oy),
            y: y - (s * ox + c * oy),
            z: 0.0,
        },
        rotation: Quaternion::from_yaw(dth),
    }
}

/// A unicycle command as `geometry_msgs/Twist`: v along x, ω about z.
pub fn twist_of(v: f64, omega: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: omega,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_covariance_of_x_y_yaw_lands_at_ros_s_indices() {
        let cov = [1.0, 2.0, 3.0, 2.0, 5.0, 6.0, 3.0, 6.0, 9.0];
        let m = pose_message((1.0, 2.0, 0.5), &cov, Time::from_ns(7), "map");
        let c = m.pose.covariance;
        let want = [
            (0, 1.0),
            (1, 2.0),
            (5, 3.0),
            (6, 2.0),
            (7, 5.0),
            (11, 6.0),
            (30, 3.0),
            (31, 6.0),
            (35, 9.0),
            (14, UNKNOWN_VARIANCE),
            (21, UNKNOWN_VARIANCE),
            (28, UNKNOWN_VARIANCE),
        ];
        for (i, v) in want {
            assert_eq!(c[i], v, "index {i}");
        }
        assert_eq!(c.iter().filter(|&&v| v != 0.0).count(), want.len());
        assert_eq!(m.header.frame_id, "map");
        assert!((yaw_of(&m.pose.pose.orientation) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn map_to_odom_composed_with_the_odometry_is_the_estimate() {
        let est = (2.0, -1.0, 2.5);
        let odo = (0.7, 0.3, -0.4);
        let t = map_to_odom(est, odo);
        // map_odom ∘ odom_base
        let a = yaw_of(&t.rotation);
        let (s, c) = a.sin_cos();
        let x = t.translation.x + c * odo.0 - s * odo.1;
        let y = t.translation.y + s * odo.0 + c * odo.1;
        let th = a + odo.2;
        assert!((x - est.0).abs() < 1e-12 && (y - est.1).abs() < 1e-12);
        assert!((th - est.2).abs() < 1e-12);
        // no odometry motion yet: map_odom is the estimate itself
        let t = map_to_odom(est, (0.0, 0.0, 0.0));
        assert!((t.translation.x - 2.0).abs() < 1e-15 && (t.translation.y + 1.0).abs() < 1e-15);
    }
}
