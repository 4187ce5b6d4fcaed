//! The `[ros2]` section: a ROS 2 robot behind the ros2-bridge (its distribution, node, topics,
//! frames and QoS depths), and ROS 2's rules for the names it holds ([`RosName`]).

use serde::{Deserialize, Serialize};

/// The type of the wheel commands on ROS 2 (`[ros2] cmd_vel_type`). A subscriber of the other
/// type silently never connects: nav2 on Jazzy takes `twist`, ros2_control's
/// diff_drive_controller on Jazzy takes `twist-stamped`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CmdVelType {
    /// `geometry_msgs/Twist`.
    #[default]
    Twist,
    /// `geometry_msgs/TwistStamped` (stamped in ROS time, frame `base_frame`).
    TwistStamped,
}

/// The ROS 2 distribution of the robot (`[ros2] distro`), as far as the wire tells them apart:
/// the length of the GIDs in the graph's `ros_discovery_info`, 16 bytes since Iron, 24 in
/// Humble. A node of the other length is missing from `ros2 node list` (its entry does not
/// decode); the topics flow either way. ros2-client fixes the length when it is compiled, so
/// each distribution has its own binary: `ros2-bridge` (Jazzy, also Iron and Kilted) and
/// `ros2-bridge-humble`, built apart (`processes/ros2-bridge/README.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", try_from = "String")]
pub enum RosDistro {
    /// Jazzy, and Iron, Kilted and Rolling (their names are taken for it): 16-byte GIDs.
    #[default]
    Jazzy,
    /// Humble (and Galactic, by name): 24-byte GIDs.
    Humble,
}

impl TryFrom<String> for RosDistro {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        Self::from_name(&name).ok_or_else(|| {
            format!(
                "unknown ROS 2 distribution {name:?}: jazzy (iron, kilted and rolling are taken \
                 for it) or humble (galactic too)"
            )
        })
    }
}

impl RosDistro {
    /// The distribution a ROS 2 distribution's name (as `ROS_DISTRO` spells it) stands for
    /// on the wire; none for a name of neither length.
    pub fn from_name(name: &str) -> Option<Self> {
        match name.trim() {
            "jazzy" | "iron" | "kilted" | "rolling" => Some(Self::Jazzy),
            "humble" | "galactic" => Some(Self::Humble),
            _ => None,
        }
    }

    /// The length of a GID in `ros_discovery_info`, bytes.
    pub fn gid_length(self) -> usize {
        match self {
            Self::Jazzy => 16,
            Self::Humble => 24,
        }
    }

    /// The ros2-bridge binary that speaks this distribution's graph.
    pub fn bridge_binary(self) -> &'static str {
        match self {
            Self::Jazzy => "ros2-bridge",
            Self::Humble => "ros2-bridge-humble",
        }
    }

    /// Its name as ROS 2 spells it (`ROS_DISTRO`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Jazzy => "jazzy",
            Self::Humble => "humble",
        }
    }
}

/// A ROS 2 robot (`[ros2]`): the ros2-bridge process, the only one that speaks DDS, publishes
/// the estimate, `map -> odom` and the wheel commands on ROS 2 and brings the robot's
/// odometry (and, from a simulator, the ground truth) into the pipeline. Topic names are
/// ROS 2 names (absolute, or relative to `namespace`); the QoS is rclcpp's default
/// (reliable, volatile, keep last `depth`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Config {
    /// The robot's ROS 2 distribution: `jazzy` (`iron`, `kilted` and `rolling` are taken for
    /// it) or `humble` (`galactic` too).
    pub distro: RosDistro,
    /// The bridge's node name.
    pub node: String,
    /// Its namespace.
    pub namespace: String,
    /// The estimate (`geometry_msgs/PoseWithCovarianceStamped`, in `map_frame`).
    pub pose_topic: String,
    /// The transforms (`tf2_msgs/TFMessage`): `map_frame -> odom_frame`.
    pub tf_topic: String,
    /// The wheel commands.
    pub cmd_vel_topic: String,
    /// The robot's odometry (`nav_msgs/Odometry`, `odom_frame -> base_frame`).
    pub odom_topic: String,
    /// A simulator's ground truth (`nav_msgs/Odometry`, `map_frame -> base_frame`).
    pub ground_truth_topic: String,
    /// Take the simulator's ground truth as the pipeline's `sim/truth` (simulation only: the
    /// simulated tag ranges from it, the summary scores against it).
    pub ground_truth: bool,
    /// The map frame.
    pub map_frame: String,
    /// The odometry frame.
    pub odom_frame: String,
    /// The robot's base frame.
    pub base_frame: String,
    /// `twist` or `twist-stamped`.
    pub cmd_vel_type: CmdVelType,
    /// Publish `map -> odom` on `tf_topic` (off: robot_localization owns it).
    pub publish_tf: bool,
    /// The history depth of every topic but `/tf`.
    pub depth: u32,
    /// The history depth of `/tf`.
    pub tf_depth: u32,
    /// Refuse odometry and truth stamped farther than this from ROS time now, s (0: any stamp,
    /// for a simulator on its own clock).
    pub max_stamp_skew: f64,
}

/// The kinds of name `[ros2]` holds, and ROS 2's rules for each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum RosName {
    /// An absolute topic: `/` then tokens joined by `/` (the bridge's namespace would
    /// otherwise be put before a relative one).
    Topic,
    /// `/`, or an absolute name as a topic.
    Namespace,
    /// One token.
    Node,
    /// A tf2 frame id: no whitespace, no leading `/` (tf2 refuses it).
    Frame,
}

impl RosName {
    /// Letters, digits and `_`, not starting with a digit: ROS 2's token.
    fn token(t: &str) -> Result<(), String> {
        match t.chars().next() {
            None => Err("an empty part (two '/' in a row, or one at the end)".into()),
            Some(c) if c.is_ascii_digit() => Err(format!("the part {t:?} starts with a digit")),
            _ if !t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') => Err(format!(
                "the part {t:?} has a character other than letters, digits and '_'"
            )),
            _ => Ok(()),
        }
    }

    pub(super) fn check(self, name: &str) -> Result<(), String> {
        match self {
            Self::Node => Self::token(name),
            Self::Namespace if name == "/" => Ok(()),
            Self::Topic | Self::Namespace => match name.strip_prefix('/') {
                None => Err("not an absolute name: it must start with '/'".into()),
                Some(rest) => rest.split('/').try_for_each(Self::token),
            },
            Self::Frame if name.is_empty() => Err("empty".into()),
            Self::Frame if name.starts_with('/') => {
                Err("a frame id starts without '/' (tf2 refuses it)".into())
            }
            Self::Frame if name.chars().any(char::is_whitespace) => {
                Err("a frame id has no whitespace".into())
            }
            Self::Frame => Ok(()),
        }
    }
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            distro: RosDistro::Jazzy,
            node: "ros2_bridge".into(),
            namespace: "/uwbnav".into(),
            pose_topic: "/uwbnav/pose".into(),
            tf_topic: "/tf".into(),
            cmd_vel_topic: "/cmd_vel".into(),
            odom_topic: "/odom".into(),
            ground_truth_topic: "/ground_truth".into(),
            ground_truth: false,
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            cmd_vel_type: CmdVelType::Twist,
            publish_tf: true,
            depth: 10,
            tf_depth: 100,
            max_stamp_skew: 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn a_ros2_distribution_is_taken_by_its_wire() {
        for (name, d) in [
            ("jazzy", RosDistro::Jazzy),
            ("iron", RosDistro::Jazzy),
            ("kilted", RosDistro::Jazzy),
            ("rolling", RosDistro::Jazzy),
            ("humble", RosDistro::Humble),
            ("galactic", RosDistro::Humble),
        ] {
            assert_eq!(RosDistro::from_name(name), Some(d), "{name}");
            assert_eq!(RosDistro::try_from(name.to_string()), Ok(d), "{name}");
        }
        assert_eq!(RosDistro::from_name("noetic"), None);
        // written back by its own name
        assert_eq!(
            RosDistro::from_name(RosDistro::Humble.name()),
            Some(RosDistro::Humble)
        );
    }

    #[test]
    fn a_ros2_robot_is_checked_naming_the_key() {
        let path = shipped("launch")
            .into_iter()
            .find(|p| p.ends_with("ros2-sim.toml"))
            .expect("launch/ros2-sim.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let lf = LaunchFile::from_toml_str(&text, "ros2-sim.toml").unwrap();
        let r = lf.ros2.as_ref().unwrap();
        assert_eq!(
            (r.node.as_str(), r.namespace.as_str(), r.cmd_vel_type),
            ("ros2_bridge", "/uwbnav", CmdVelType::Twist)
        );
        assert_eq!((r.depth, r.tf_depth, r.publish_tf), (10, 100, true));
        let key = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            err(&text.replacen(from, to, 1)).key().map(str::to_string)
        };
        let no_truth = "ground_truth = false ";
        let cases = [
            // the odometry of a ROS 2 robot comes through the bridge
            ("source = \"ros2\"", "source = \"sim\"", "encoder.source"),
            // the safety layer needs the wheels
            ("wheel_base = 0.3 ", "", "robot.wheel_base"),
            // a simulated tag needs the simulator's truth
            ("ground_truth = true ", no_truth, "ros2.ground_truth"),
            (
                "[ros2]\n",
                "[ros2]\ncmd_vel_type = \"twist_stamped\"\n",
                "ros2.cmd_vel_type",
            ),
            ("[ros2]\n", "[ros2]\ndepth = 0\n", "ros2.depth"),
            // ROS 1 is not ROS 2
            ("[ros2]\n", "[ros2]\ndistro = \"noetic\"\n", "ros2.distro"),
            ("[ros2]\n", "[ros2]\ntf_depth = 100000\n", "ros2.tf_depth"),
            (
                "max_stamp_skew = 1.0",
                "max_stamp_skew = -1.0",
                "ros2.max_stamp_skew",
            ),
            ("[ros2]\n", "[ros2]\ntopic = \"/x\"\n", "ros2.topic"),
            (
                "[ros2]\n",
                "[ros2]\ncmd_vel_topic = \"cmd_vel\"\n",
                "ros2.cmd_vel_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nodom_topic = \"/base//odom\"\n",
                "ros2.odom_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\npose_topic = \"/uwbnav/pose/\"\n",
                "ros2.pose_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\ntf_topic = \"/tf-static\"\n",
                "ros2.tf_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nground_truth_topic = \"/2d/truth\"\n",
                "ros2.ground_truth_topic",
            ),
            (
                "[ros2]\n",
                "[ros2]\nnamespace = \"uwbnav\"\n",
                "ros2.namespace",
            ),
            ("[ros2]\n", "[ros2]\nnode = \"ros2 bridge\"\n", "ros2.node"),
            (
                "[ros2]\n",
                "[ros2]\nmap_frame = \"/map\"\n",
                "ros2.map_frame",
            ),
            ("[ros2]\n", "[ros2]\nbase_frame = \"\"\n", "ros2.base_frame"),
        ];
        for (from, to, want) in cases {
            assert_eq!(key(from, to).as_deref(), Some(want), "{from} -> {to}");
        }
        // names ROS 2 takes
        for (kind, name) in [
            (RosName::Topic, "/a/b_2/c"),
            (RosName::Namespace, "/"),
            (RosName::Namespace, "/robot1"),
            (RosName::Node, "_bridge2"),
            (RosName::Frame, "robot1/base_link"),
        ] {
            assert_eq!(kind.check(name), Ok(()), "{kind:?} {name}");
        }
        let e = key("[ros2]\n", "[ros2]\nnode = \"2bridge\"\n");
        assert_eq!(e.as_deref(), Some("ros2.node"));
        // "ros2" odometry without a ROS 2 robot
        let e = err(&format!(
            "{GOOD}[robot]\nwheel_base = 0.3\n[encoder]\nsource = \"ros2\"\n"
        ));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        // a ROS 2 robot has no motor board of uwbnav's own
        let e = err(&text.replace(
            "[ros2]\n",
            "[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/x\"\n[ros2]\n",
        ));
        assert_eq!(e.key(), Some("robot.base"), "{e}");
    }
}
