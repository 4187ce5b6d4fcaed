//! The `[uwb]` and `[encoder]` sections: where the ranges and the wheel odometry come from
//! (simulated from the ground truth, or real devices on serial ports) and the settings of
//! their ports.

use serde::{Deserialize, Serialize};

/// Where the UWB ranges come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UwbSource {
    /// Simulated from robot-sim's ground truth with the launch file's noise.
    #[default]
    Sim,
    /// A Decawave/Qorvo DWM1001 tag on a serial port, in UART shell mode, `lec` stream.
    Dwm1001,
}

/// What to do with a range from an anchor the launch file does not list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UnknownAnchors {
    /// Count it (health, `rejected`) and drop it.
    #[default]
    Ignore,
    /// Use it, at the coordinates the device reports for that anchor.
    Device,
}

/// The UWB source of the pipeline's uwb-reader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UwbConfig {
    /// `sim` or `dwm1001`.
    pub source: UwbSource,
    /// The DWM1001's serial device (required with `dwm1001`), e.g. `/dev/ttyACM0` or a
    /// `/dev/serial/by-id/...` link. Reopened by this path after an unplug.
    pub device: Option<String>,
    /// Baud rate of the serial port (the DWM1001's UART: 115200).
    pub baud: u32,
    /// The tag's position update period, s: one `lec` line per period is expected; silence
    /// for this times `pipeline.deadline_tolerance` is a missed deadline. Default `rates.ts`.
    pub update_period: Option<f64>,
    /// Ranges of anchors the launch file does not list: `ignore` (counted) or `device`.
    pub unknown_anchors: UnknownAnchors,
    /// After every (re)open, wake the UART shell (`\r\r`) and start the stream (`lec\r`
    /// one second later). Off for a tag that already streams `lec` lines on its own.
    pub start_shell: bool,
    /// Seconds between attempts to reopen a lost device.
    pub reopen_interval: f64,
}

pub(super) fn default_reopen_interval() -> f64 {
    0.5
}

impl Default for UwbConfig {
    fn default() -> Self {
        Self {
            source: UwbSource::default(),
            device: None,
            baud: 115_200,
            update_period: None,
            unknown_anchors: UnknownAnchors::default(),
            start_shell: true,
            reopen_interval: default_reopen_interval(),
        }
    }
}

/// Where the wheel odometry comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderSource {
    /// Simulated from robot-sim's ground truth with the launch file's noise.
    #[default]
    Sim,
    /// An encoder board on a serial port printing uwbnav's `ENC` lines.
    Serial,
    /// The motor board's own encoder counters (`[robot.base]`): the motor-driver, which owns
    /// that port, publishes the odometry; no encoder-reader runs.
    Base,
    /// A ROS 2 robot's own odometry (`[ros2]`, its `/odom`): the ros2-bridge publishes it; no
    /// encoder-reader runs.
    Ros2,
}

/// The odometry source of the pipeline's encoder-reader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EncoderConfig {
    /// `sim`, `serial` or `base`.
    pub source: EncoderSource,
    /// The encoder board's serial device (required with `serial`), e.g. `/dev/ttyUSB0`.
    pub device: Option<String>,
    /// Baud rate.
    pub baud: u32,
    /// Width of the board's tick counters, bits (1-64): they wrap at `2^counter_bits`.
    pub counter_bits: u32,
    /// Seconds between attempts to reopen a lost device.
    pub reopen_interval: f64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            source: EncoderSource::default(),
            device: None,
            baud: 115_200,
            counter_bits: 32,
            reopen_interval: default_reopen_interval(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn sources_default_to_sim() {
        let lf = LaunchFile::from_toml_str(GOOD, "x.toml").unwrap();
        assert!(lf.is_simulated());
        assert_eq!(lf.uwb, UwbConfig::default());
        assert_eq!(lf.encoder, EncoderConfig::default());
        assert!(lf.serial_devices().is_empty());
        // the round robin of 3 anchors in 25 ms slots leaves a 50 ms gap in every 100 ms
        assert!((lf.uwb_gap() - 0.05).abs() < 1e-12);
    }

    #[test]
    fn real_sources_parse_with_their_devices_and_geometry() {
        let lf = LaunchFile::from_toml_str(&format!("{GOOD}{ROBOT}"), "x.toml").unwrap();
        assert!(!lf.is_simulated());
        assert_eq!(lf.uwb.source, UwbSource::Dwm1001);
        assert_eq!(lf.uwb.baud, 115_200);
        assert_eq!(lf.uwb.unknown_anchors, UnknownAnchors::Ignore);
        assert_eq!(lf.encoder.counter_bits, 16);
        assert_eq!(lf.robot.wheel_base, Some(0.3));
        assert_eq!(
            lf.serial_devices(),
            vec![
                ("uwb.device", "/dev/ttyACM0"),
                ("encoder.device", "/dev/ttyUSB0")
            ]
        );
        // a whole sweep per line: the gap is the update period (default Ts)
        assert_eq!(lf.uwb_gap(), 0.1);
        let lf = LaunchFile::from_toml_str(
            &format!(
                "{GOOD}{}",
                ROBOT.replace(
                    "source = \"dwm1001\"",
                    "source = \"dwm1001\"\nupdate_period = 0.2\nunknown_anchors = \"device\""
                )
            ),
            "x.toml",
        )
        .unwrap();
        assert_eq!(lf.uwb_gap(), 0.2);
        assert_eq!(lf.uwb.unknown_anchors, UnknownAnchors::Device);
    }

    #[test]
    fn real_sources_are_checked_naming_the_key() {
        let robot = format!("{GOOD}{ROBOT}");
        let e = err(&robot.replace("device = \"/dev/ttyACM0\"", ""));
        assert_eq!(e.key(), Some("uwb.device"), "{e}");
        assert!(
            e.to_string().contains("x.toml: key `uwb.device`: required"),
            "{e}"
        );
        let e = err(&robot.replace("device = \"/dev/ttyUSB0\"", "device = \" \""));
        assert_eq!(e.key(), Some("encoder.device"), "{e}");
        let e = err(&robot.replace("wheel_base = 0.3", ""));
        assert_eq!(e.key(), Some("robot.wheel_base"), "{e}");
        assert!(e.to_string().contains("encoder.source"), "{e}");
        let e = err(&robot.replace("ticks_per_rev = 1024", "ticks_per_rev = -5"));
        assert_eq!(e.key(), Some("robot.ticks_per_rev"), "{e}");
        let e = err(&robot.replace("counter_bits = 16", "counter_bits = 65"));
        assert_eq!(e.key(), Some("encoder.counter_bits"), "{e}");
        let e = err(&robot.replace("source = \"serial\"", "source = \"sim\""));
        assert_eq!(e.key(), Some("encoder.source"), "{e}");
        assert!(e.to_string().contains("simulated robot"), "{e}");
        let e = err(&robot.replace("source = \"dwm1001\"", "source = \"dw1000\""));
        assert_eq!(e.key(), Some("uwb.source"), "{e}");
        assert!(
            e.to_string().contains("dwm1001"),
            "lists the known sources: {e}"
        );
        let e = err(&format!("{robot}\n[uwb.extra]\n"));
        assert!(e.key().unwrap_or("").starts_with("uwb"), "{e}");
        let e = err(&format!("{GOOD}\n[uwb]\nreopen_interval = 0\n"));
        assert_eq!(e.key(), Some("uwb.reopen_interval"), "{e}");
        let e = err(&format!("{GOOD}\n[uwb]\nbaud = 0\n"));
        assert_eq!(e.key(), Some("uwb.baud"), "{e}");
        let e = err(&format!("{GOOD}\n[robot]\nmax_wheel_speed = 0\n"));
        assert_eq!(e.key(), Some("robot.max_wheel_speed"), "{e}");
    }
}
