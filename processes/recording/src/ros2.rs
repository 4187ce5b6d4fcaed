//! ROS 2 wire format: CDR through serde, and `ros2msg` schema texts.
//!
//! A `ros2msg` schema in MCAP is the message's definition followed by the definitions of the
//! types it uses, each introduced by a line of 80 `=` and `MSG: package/Type`, as ROS 2's
//! rosbag2 writes them; Foxglove and `mcap-ros2-support` decode messages with it.
//! Messages are CDR little endian with the 4-byte encapsulation header `00 01 00 00`.
//!
//! uwbnav's own messages (`uwbnav_msgs`) are not written here: [`described_schema_text`]
//! derives their text from the field description that `uwbnav_types::message!` generates
//! with the struct, the same struct whose serde derive writes the CDR.

use serde::{Deserialize, Serialize, de::DeserializeOwned};
use uwbnav_types::message::{FieldType, MessageDesc};

/// Why a CDR payload could not be decoded.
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

/// Separator between the definitions of a `ros2msg` schema.
const SEP: &str =
    "================================================================================";

/// Build a `ros2msg` schema text: the main definition, then each dependency `(name, text)`.
pub fn schema_text(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.trim_end().to_string();
    s.push('\n');
    for (name, text) in deps {
        s.push_str(SEP);
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(text.trim_end());
        s.push('\n');
    }
    s
}

/// Package of uwbnav's own messages.
pub const UWBNAV_PACKAGE: &str = "uwbnav_msgs";

/// The `ros2msg` type of a described field: the primitive's ROS name, `T[N]` for an array,
/// `uwbnav_msgs/Name` for a nested message.
fn ros2_type(t: &FieldType) -> String {
    match t {
        FieldType::U8 => "uint8".into(),
        FieldType::U32 => "uint32".into(),
        FieldType::U64 => "uint64".into(),
        FieldType::I64 => "int64".into(),
        FieldType::F64 => "float64".into(),
        FieldType::Array(elem, n) => format!("{}[{n}]", ros2_type(elem)),
        FieldType::Message(m) => format!("{UWBNAV_PACKAGE}/{}", m.name),
    }
}

/// One definition: a `# comment` line and a `type name` line per field.
fn definition(m: &MessageDesc) -> String {
    let mut s = String::new();
    for f in m.fields {
        s.push_str("# ");
        s.push_str(f.comment);
        s.push('\n');
        s.push_str(&ros2_type(&f.ty));
        s.push(' ');
        s.push_str(f.name);
        s.push('\n');
    }
    s
}

/// The nested messages of `m`, each once, in the order a depth-first walk meets them.
fn nested(m: &MessageDesc, out: &mut Vec<&'static MessageDesc>) {
    for f in m.fields {
        let mut t = &f.ty;
        while let FieldType::Array(elem, _) = t {
            t = elem;
        }
        if let FieldType::Message(n) = t
            && !out.iter().any(|o| o.name == n.name)
        {
            out.push(n);
            nested(n, out);
        }
    }
}

/// The full `ros2msg` schema text of a described message: its definition, then that of
/// every message it nests.
pub fn described_schema_text(m: &MessageDesc) -> String {
    let mut deps = Vec::new();
    nested(m, &mut deps);
    let deps: Vec<(String, String)> = deps
        .iter()
        .map(|d| (format!("{UWBNAV_PACKAGE}/{}", d.name), definition(d)))
        .collect();
    let deps: Vec<(&str, &str)> = deps.iter().map(|(n, t)| (n.as_str(), t.as_str())).collect();
    schema_text(&definition(m), &deps)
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
    /// Its yaw.
    pub fn yaw(&self) -> f64 {
        2.0 * self.z.atan2(self.w)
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

// The definitions of the messages above, also the dependencies of the scene's (`scene`).
pub(crate) const TIME: &str = "int32 sec\nuint32 nanosec";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id";
pub(crate) const POINT: &str = "float64 x\nfloat64 y\nfloat64 z";
pub(crate) const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1";
pub(crate) const POSE: &str = "Point position\nQuaternion orientation";
pub(crate) const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z";
const TWIST: &str = "Vector3  linear\nVector3  angular";

/// Schema name and text of `geometry_msgs/msg/PoseWithCovarianceStamped`.
pub fn pose_with_covariance_stamped_schema() -> (&'static str, String) {
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        schema_text(
            "std_msgs/Header header\nPoseWithCovariance pose",
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                (
                    "geometry_msgs/PoseWithCovariance",
                    "Pose pose\nfloat64[36] covariance",
                ),
                ("geometry_msgs/Pose", POSE),
                ("geometry_msgs/Point", POINT),
                ("geometry_msgs/Quaternion", QUATERNION),
            ],
        ),
    )
}

/// Schema name and text of `geometry_msgs/msg/PoseStamped`.
pub fn pose_stamped_schema() -> (&'static str, String) {
    (
        "geometry_msgs/msg/PoseStamped",
        schema_text(
            "std_msgs/Header header\nPose pose",
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("geometry_msgs/Pose", POSE),
                ("geometry_msgs/Point", POINT),
                ("geometry_msgs/Quaternion", QUATERNION),
            ],
        ),
    )
}

/// Schema name and text of `geometry_msgs/msg/TwistStamped`.
pub fn twist_stamped_schema() -> (&'static str, String) {
    (
        "geometry_msgs/msg/TwistStamped",
        schema_text(
            "std_msgs/Header header\nTwist twist",
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("geometry_msgs/Twist", TWIST),
                ("geometry_msgs/Vector3", VECTOR3),
            ],
        ),
    )
}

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
    }

    #[test]
    fn the_default_orientation_is_the_identity() {
        assert_eq!(Pose::default().orientation.w, 1.0);
        assert_eq!(Quaternion::default().yaw(), 0.0);
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode::<PoseStamped>(&[0, 1, 0, 0, 9]).is_err());
        assert!(decode::<PoseStamped>(&[]).is_err());
    }

    #[test]
    fn schema_text_lists_dependencies() {
        let (name, text) = twist_stamped_schema();
        assert_eq!(name, "geometry_msgs/msg/TwistStamped");
        assert!(text.starts_with("std_msgs/Header header\nTwist twist\n"));
        assert_eq!(text.matches("\nMSG: ").count(), 4);
        assert!(text.contains("MSG: geometry_msgs/Vector3\nfloat64 x"));
    }
}
