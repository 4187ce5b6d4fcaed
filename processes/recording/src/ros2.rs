//! ROS 2 wire format: the messages and their CDR (the `ros2-msgs` crate, re-exported), and
//! `ros2msg` schema texts.
//!
//! A `ros2msg` schema in MCAP is the message's definition followed by the definitions of the
//! types it uses, each introduced by a line of 80 `=` and `MSG: package/Type`, as ROS 2's
//! rosbag2 writes them; Foxglove and `mcap-ros2-support` decode messages with it.
//! Messages are CDR little endian with the 4-byte encapsulation header `00 01 00 00`.
//!
//! uwbnav's own messages (`uwbnav_msgs`) are not written here: [`described_schema_text`]
//! derives their text from the field description that `uwbnav_types::message!` generates
//! with the struct, the same struct whose serde derive writes the CDR.

use uwbnav_types::message::{FieldType, MessageDesc};

pub use ros2_msgs::{CdrError, decode, encode};
pub use ros2_msgs::{
    Header, Point, Pose, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion,
    Time, Twist, TwistStamped, Vector3,
};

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
    fn schema_text_lists_dependencies() {
        let (name, text) = twist_stamped_schema();
        assert_eq!(name, "geometry_msgs/msg/TwistStamped");
        assert!(text.starts_with("std_msgs/Header header\nTwist twist\n"));
        assert_eq!(text.matches("\nMSG: ").count(), 4);
        assert!(text.contains("MSG: geometry_msgs/Vector3\nfloat64 x"));
    }
}
