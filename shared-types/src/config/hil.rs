//! The `[hil]` section: hardware in the loop, the fake robot that plays the devices of a real
//! robot behind pseudo-terminals, and how unkind those devices are.

use serde::{Deserialize, Serialize};

/// Hardware in the loop (`[hil]`): `uwbnav launch` starts the fake-robot process first; it
/// owns the physics and creates pseudo-terminals at the devices of `[uwb]` and
/// `[robot.base]`, behind which it plays the DWM1001 tag and the ROSArduinoBridge board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HilConfig {
    /// The fake board's encoder counters at power-on (a board that has run a while; near
    /// `i32::MAX` they wrap during the run, as the firmware's `long` counters do).
    pub counter_start: i64,
    /// The fake devices' bytes take their time on the wire, both ways, at their baud rates
    /// (8N1), as a UART's do (off: a pseudo-terminal carries them at once).
    pub baud_pacing: bool,
    /// The USB-serial adapters' latency timer, ms (0: none): what a device sends reaches the
    /// host this long after the first byte its adapter holds (an FTDI chip's default: 16 ms).
    pub usb_latency_ms: f64,
    /// The wheels' time constant behind the firmware's PID, s (0: the ideal PID, each wheel
    /// exactly at its target): first-order dynamics up to the full-PWM speed
    /// (`robot.max_wheel_speed`), coasting down when stopped.
    pub motor_time_constant: f64,
    /// The wheels slip (0: never): the ground moves `1 - slip` of what the encoders count,
    /// with noise of `slip` times each frame's motion.
    pub slip: f64,
    /// The probability that an `e` reply is torn (0: never): one byte of one counter is the
    /// previous read's, as when the encoder interrupt updates it while it is copied.
    pub torn_reads: f64,
    /// The board resets when its port is opened (off: it keeps running), as an Arduino does
    /// on DTR: for `reset_s` its bootloader answers nothing and drops what it receives, the
    /// wheels are unpowered, and then the firmware starts anew, its counters at 0.
    pub reset_on_open: bool,
    /// How long the reset board answers nothing, s (an Arduino bootloader's 1-2 s).
    pub reset_s: f64,
}

impl Default for HilConfig {
    fn default() -> Self {
        Self {
            counter_start: i64::from(i32::MAX) - 20_000,
            baud_pacing: false,
            usb_latency_ms: 0.0,
            motor_time_constant: 0.0,
            slip: 0.0,
            torn_reads: 0.0,
            reset_on_open: false,
            reset_s: 1.6,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::fixtures::*;
    use crate::config::*;

    #[test]
    fn hardware_in_the_loop_needs_the_devices_the_fake_robot_plays() {
        let lf = LaunchFile::from_toml_str(&with_base("[hil]\n"), "x.toml").unwrap();
        assert_eq!(lf.hil.unwrap().counter_start, i64::from(i32::MAX) - 20_000);
        let e = err(&format!("{GOOD}{ROBOT}[hil]\n"));
        assert_eq!(e.key(), Some("hil"), "{e}");
        let e = err(&with_base("[hil]\ncounter_start = 2147483648\n"));
        assert_eq!(e.key(), Some("hil.counter_start"), "{e}");
        // the unkind devices: off by default
        let h = lf.hil.unwrap();
        assert_eq!((h.baud_pacing, h.usb_latency_ms), (false, 0.0));
        assert_eq!((h.motor_time_constant, h.slip), (0.0, 0.0));
        assert_eq!((h.reset_on_open, h.reset_s), (false, 1.6));
        let e = err(&with_base("[hil]\nreset_s = 11\n"));
        assert_eq!(e.key(), Some("hil.reset_s"), "{e}");
        let base = lf.robot.base.as_ref().unwrap();
        assert_eq!(base.boot_timeout, 3.0);
        let e = err(&with_base("boot_timeout = -1\n[hil]\n"));
        assert_eq!(e.key(), Some("robot.base.boot_timeout"), "{e}");
        let e = err(&with_base("[hil]\nslip = 0.6\n"));
        assert_eq!(e.key(), Some("hil.slip"), "{e}");
        let e = err(&with_base("[hil]\nusb_latency_ms = 300\n"));
        assert_eq!(e.key(), Some("hil.usb_latency_ms"), "{e}");
        // {run_dir} stands for the run's private directory
        let mut lf = LaunchFile::from_toml_str(
            &with_base("[hil]\n").replace("/dev/ttyUSB1", "{run_dir}/base"),
            "x.toml",
        )
        .unwrap();
        assert!(lf.uses_run_dir());
        lf.resolve_run_dir("/run/u/d");
        assert_eq!(lf.robot.base.unwrap().device, "/run/u/d/base");
    }
}
