//! The ROS 2 bridge's decisions, pure: what a ROS 2 message becomes in the pipeline and what
//! the pipeline's samples become on ROS 2 (the process shell, `ros2-bridge-process`, owns DDS, iceoryx2
//! and the clocks).
//!
//! Why a pure core: the bridge is where a foreign system's data enters a real-time pipeline
//! that turns wheels. Everything it decides must be testable without DDS: that a covariance
//! lands at the right indices, that `map -> odom` composes the estimate with the robot's own
//! odometry correctly, that a NaN, an impossible speed, a wrong frame, a stamp going back or
//! a burst never becomes odometry. [`OdomInput`] takes `nav_msgs/Odometry` samples and gives
//! the pipeline's wheel odometry, cut at the tag's epochs by [`EpochCuts`]; [`TruthAtSlots`] gives a simulator's ground truth at the
//! simulated tag's slots; [`pose_message`] and [`map_to_odom`] build what ROS 2 receives.

pub mod convert;
pub mod odom;
pub mod truth;

pub use convert::{map_to_odom, pose_message, twist_of, yaw_of};
pub use odom::{EpochCuts, OdomInput, OdomRefused, OdomSample};
pub use truth::{TruthAt, TruthAtSlots, slot_at_or_before};
