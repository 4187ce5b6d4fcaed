//! The `[robot]` section: the robot's physical description (tag height, wheel geometry, the
//! fastest plausible wheel speed) and its motor board (`[robot.base]`).

use serde::{Deserialize, Serialize};

use super::sources::default_reopen_interval;

/// The robot's physical description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// Height of the UWB tag above the floor, m (the anchors' `z` share this reference).
    pub tag_height: f64,
    /// Wheel radius, m (needed by `encoder.source = "serial"`).
    pub wheel_radius: Option<f64>,
    /// Distance between the two drive wheels, m (needed by `encoder.source = "serial"`).
    pub wheel_base: Option<f64>,
    /// Encoder ticks per wheel revolution (needed by `encoder.source = "serial"`).
    pub ticks_per_rev: Option<f64>,
    /// Fastest plausible wheel speed, m/s: an encoder sample implying more is a spike and is
    /// rejected.
    pub max_wheel_speed: f64,
    /// The motor board (`[robot.base]`): with it, `uwbnav launch` runs the motor-driver
    /// process, which owns the board's serial port and turns the planner's commands into
    /// wheel speeds.
    pub base: Option<BaseConfig>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            tag_height: 0.0,
            wheel_radius: None,
            wheel_base: None,
            ticks_per_rev: None,
            max_wheel_speed: 2.0,
            base: None,
        }
    }
}

/// The serial protocol of a motor board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseProtocol {
    /// The ROSArduinoBridge firmware (`m <left> <right>` in ticks per PID frame, `e`, `r`;
    /// 57 600 Bd): the Arduino bases of the Pi Robot / HBRC lineage and of ROS 2's
    /// `diffdrive_arduino`.
    #[serde(rename = "rosarduinobridge")]
    RosArduinoBridge,
}

/// The motor board (`[robot.base]`), owned by the motor-driver process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseConfig {
    /// The board's protocol.
    pub protocol: BaseProtocol,
    /// Its serial device, e.g. `/dev/ttyUSB0` or a `/dev/serial/by-id/...` link; reopened by
    /// this path after an unplug. `{run_dir}` stands for the run's private directory.
    pub device: String,
    /// Baud rate (the firmware's `BAUDRATE`: 57 600).
    #[serde(default = "default_base_baud")]
    pub baud: u32,
    /// Seconds between attempts to reopen a lost device (or one that stopped answering).
    #[serde(default = "default_reopen_interval")]
    pub reopen_interval: f64,
    /// Longest wait for the board's reply to one command, s; a command unanswered so long is
    /// counted lost.
    #[serde(default = "default_reply_timeout")]
    pub reply_timeout: f64,
    /// How long a board that has just been opened may stay silent, s: an Arduino resets when
    /// its port is opened (DTR) and its bootloader answers nothing for 1-2 s. Until the board
    /// first answers, the motor-driver only probes it (`e`), never sends it a wheel command,
    /// and does not yet take its silence for a lost board.
    #[serde(default = "default_boot_timeout")]
    pub boot_timeout: f64,
}

fn default_base_baud() -> u32 {
    57_600
}
fn default_reply_timeout() -> f64 {
    0.05
}
fn default_boot_timeout() -> f64 {
    3.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn a_motor_board_owns_its_port_and_drives_real_wheels_only() {
        let lf = LaunchFile::from_toml_str(&with_base(""), "x.toml").unwrap();
        let b = lf.robot.base.as_ref().unwrap();
        assert_eq!(
            (b.protocol, b.baud),
            (BaseProtocol::RosArduinoBridge, 57_600)
        );
        assert_eq!(lf.encoder.source, EncoderSource::Base);
        // 2 Ts by default
        assert!((lf.command_timeout() - 0.2).abs() < 1e-12);
        assert_eq!(
            lf.device_owners(),
            vec![
                ("uwb.device", "/dev/ttyACM0", "uwb-reader"),
                ("robot.base.device", "/dev/ttyUSB1", "motor-driver"),
            ]
        );
        // in simulation robot-sim applies the commands
        let e = err(&format!(
            "{GOOD}[robot]\nwheel_radius = 0.05\nwheel_base = 0.3\nticks_per_rev = 1024\n\
             [robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/x\"\n"
        ));
        assert_eq!(e.key(), Some("robot.base"), "{e}");
        // one port, two owners
        let e = err(&format!(
            "{GOOD}{ROBOT}\n[robot.base]\nprotocol = \"rosarduinobridge\"\ndevice = \"/dev/ttyUSB0\"\n"
        ));
        assert_eq!(e.key(), Some("encoder.device"), "{e}");
        assert!(e.to_string().contains("one owner"), "{e}");
        // the encoders on a board that is not there
        let e = err(&format!(
            "{GOOD}{}",
            ROBOT.replace("source = \"serial\"", "source = \"base\"")
        ));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        // a driver allowed faster than the odometry believes
        let e = err(&with_base("[motor]\nmax_wheel_speed = 3.0\n"));
        assert_eq!(e.key(), Some("motor.max_wheel_speed"), "{e}");
        assert!(e.to_string().contains("spike"), "{e}");
        let e = err(&with_base("protocol2 = 1\n"));
        assert!(e.to_string().contains("protocol2"), "{e}");
    }
}
