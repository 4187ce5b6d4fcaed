//! `ros2-bridge-humble`: the ros2-bridge for a ROS 2 Humble robot, whose graph
//! (`ros_discovery_info`) carries 24-byte GIDs where Jazzy's carries 16. The same source as
//! `ros2-bridge`, built with the `humble` feature; the launcher runs it for
//! `[ros2] distro = "humble"`.
//!
//! Build it apart from the workspace (one build unifies ros2-client's features, and Jazzy's
//! length would win):
//! `cargo build --release -p ros2-bridge-process --no-default-features --features humble`.

#[path = "../main.rs"]
mod bridge;

fn main() -> std::process::ExitCode {
    bridge::main()
}
