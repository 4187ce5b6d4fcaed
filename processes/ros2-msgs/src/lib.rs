//! The ROS 2 messages uwbnav speaks, as serde structs in the field order of their `.msg`
//! definitions, and their CDR encoding.
//!
//! Why a crate of its own: two parts of uwbnav write ROS 2 messages, and they must agree
//! byte for byte with every ROS 2 node. The recorder writes them into MCAP (`ros2msg`
//! channels that Foxglove decodes), and a ROS 2 bridge exchanges them with DDS. The types
//! carry no I/O and no DDS; a serde serializer for CDR (the recorder's `cdr` crate here, a
//! DDS library's own elsewhere) lays them out. What they must equal is Cyclone DDS's own
//! serializer: `golden/` holds the bytes it produced for each message, with the script that
//! made them (`golden/make_golden.py`), and the tests compare.
//!
//! CDR as ROS 2 uses it: little endian, the 4-byte encapsulation header `00 01 00 00`
//! (XCDR1), each primitive aligned to its size from the payload's start, a `string` as a
//! `u32` length counting its NUL, the bytes and the NUL, a `sequence` as a `u32` count and
//! the elements, a fixed array (`float64[36]`) as its elements alone. serde stops at arrays
//! of 32, so the 36 doubles of a covariance go through `serde_big_array`, which serializes
//! them as a tuple: no length, as CDR wants.

use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// Why a CDR payload could not be decoded, or a message encoded.
#[derive(Debug, thiserror::Error)]
#[error("cannot decode CDR message: {0}")]
pub struct CdrError(String);

/// Encode a message as CDR little endian with its encapsulation header.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).map_err(|e| CdrError(e.to_string()))
}

/// Decode a CDR message (with encapsulation header).
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    cdr::deserialize::<T>(bytes).map_err(|e| CdrError(e.to_string()))
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `[0, 1e9)`.
    pub nanosec: u32,
}

impl Time {
    /// A time from nanoseconds (negative times are clamped to zero).
    pub fn from_ns(ns: i64) -> Self {
        let ns = ns.max(0);
        Self {
            sec: (ns / 1_000_000_000).min(i32::MAX as i64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// The time in nanoseconds.
    pub fn as_ns(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion` (the default is the identity rotation, as in ROS).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::from_yaw(0.0)
    }
}

impl Quaternion {
    /// A rotation of `yaw` about z.
    pub fn from_yaw(yaw: f64) -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: (0.5 * yaw).sin(),
            w: (0.5 * yaw).cos(),
        }
    }

    /// Its yaw (the rotation about z of any unit quaternion: ZYX Euler angles' first).
    pub fn yaw(&self) -> f64 {
        (2.0 * (self.w * self.z + self.x * self.y))
            .atan2(1.0 - 2.0 * (self.y * self.y + self.z * self.z))
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// `geometry_msgs/PoseWithCovariance`: row-major 6×6 covariance of (x, y, z, roll, pitch, yaw).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance (a fixed CDR array: 36 doubles, no length prefix).
    #[serde(with = "serde_big_array::BigArray")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/PoseWithCovarianceStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity.
    pub linear: Vector3,
    /// Angular velocity.
    pub angular: Vector3,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// Twist.
    pub twist: Twist,
}

/// `geometry_msgs/TwistWithCovariance`: row-major 6×6 covariance of (vx, vy, vz, wx, wy, wz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Twist.
    pub twist: Twist,
    /// Covariance (36 doubles, no length prefix).
    #[serde(with = "serde_big_array::BigArray")]
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `nav_msgs/Odometry`: the pose of `child_frame_id` in `header.frame_id`, and its twist in
/// `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Odometry {
    /// Header (the pose's frame).
    pub header: Header,
    /// The moving frame (the twist's frame).
    pub child_frame_id: String,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
    /// Twist and covariance.
    pub twist: TwistWithCovariance,
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child frame's pose in the parent's.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage` (`/tf`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// A message's ROS 2 type: its package and name, and the DDS type name it has on the wire.
pub trait RosMessage {
    /// The package, e.g. `geometry_msgs`.
    const PACKAGE: &'static str;
    /// The type, e.g. `Twist`.
    const NAME: &'static str;

    /// The DDS type name, `<package>::msg::dds_::<Name>_`.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_message {
    ($($t:ty => $pkg:literal, $name:literal;)*) => {
        $(impl RosMessage for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        })*
    };
}

ros_message! {
    Time => "builtin_interfaces", "Time";
    Header => "std_msgs", "Header";
    Point => "geometry_msgs", "Point";
    Quaternion => "geometry_msgs", "Quaternion";
    Pose => "geometry_msgs", "Pose";
    PoseStamped => "geometry_msgs", "PoseStamped";
    PoseWithCovariance => "geometry_msgs", "PoseWithCovariance";
    PoseWithCovarianceStamped => "geometry_msgs", "PoseWithCovarianceStamped";
    Vector3 => "geometry_msgs", "Vector3";
    Twist => "geometry_msgs", "Twist";
    TwistStamped => "geometry_msgs", "TwistStamped";
    TwistWithCovariance => "geometry_msgs", "TwistWithCovariance";
    Odometry => "nav_msgs", "Odometry";
    Transform => "geometry_msgs", "Transform";
    TransformStamped => "geometry_msgs", "TransformStamped";
    TfMessage => "tf2_msgs", "TFMessage";
}

#[cfg(test)]
mod golden;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_has_the_encapsulation_header_and_round_trips() {
        let m = PoseWithCovarianceStamped {
            header: Header {
                stamp: Time::from_ns(1_500_000_123),
                frame_id: "map".into(),
            },
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: 1.0,
                        y: -2.5,
                        z: 0.0,
                    },
                    orientation: Quaternion::from_yaw(0.7),
                },
                covariance: [0.125; 36],
            },
        };
        let b = encode(&m).unwrap();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        let back: PoseWithCovarianceStamped = decode(&b).unwrap();
        assert_eq!(back, m);
        assert!((back.pose.pose.orientation.yaw() - 0.7).abs() < 1e-15);
        assert_eq!(
            back.header.stamp,
            Time {
                sec: 1,
                nanosec: 500_000_123
            }
        );
        assert_eq!(back.header.stamp.as_ns(), 1_500_000_123);
    }

    #[test]
    fn the_default_orientation_is_the_identity_and_any_unit_quaternion_has_its_yaw() {
        assert_eq!(Pose::default().orientation.w, 1.0);
        assert_eq!(Quaternion::default().yaw(), 0.0);
        for yaw in [-3.1, -1.0, 0.0, 0.5, 2.0, 3.1] {
            assert!(
                (Quaternion::from_yaw(yaw).yaw() - yaw).abs() < 1e-12,
                "{yaw}"
            );
            // the same rotation with the opposite sign
            let q = Quaternion::from_yaw(yaw);
            let minus = Quaternion {
                x: -q.x,
                y: -q.y,
                z: -q.z,
                w: -q.w,
            };
            assert!((minus.yaw() - yaw).abs() < 1e-12, "{yaw}");
        }
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode::<PoseStamped>(&[0, 1, 0, 0, 9]).is_err());
        assert!(decode::<PoseStamped>(&[]).is_err());
        assert!(decode::<Odometry>(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f]).is_err());
    }

    #[test]
    fn the_dds_type_names_are_ros_2_s() {
        assert_eq!(
            PoseWithCovarianceStamped::dds_type_name(),
            "geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"
        );
        assert_eq!(Odometry::dds_type_name(), "nav_msgs::msg::dds_::Odometry_");
        assert_eq!(
            TfMessage::dds_type_name(),
            "tf2_msgs::msg::dds_::TFMessage_"
        );
    }
}
