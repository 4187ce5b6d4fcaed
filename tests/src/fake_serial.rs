//! Scripted fake serial devices on pseudo-terminals, for the tests of the real-sensor readers.
//!
//! A [`FakePort`] is a pty pair in raw mode whose slave is reachable through a symlink (the
//! path a launch file names); the test writes what the device would print on the master and
//! reads what the reader sends. [`FakePort::unplug`] closes both ends (the reader's next read
//! fails: the device is gone) and [`FakePort::plug`] creates a new pty and points the same
//! symlink at its slave, as a USB device that comes back under its `/dev/serial/by-id/` link.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nix::poll::{PollFd, PollFlags, PollTimeout, poll};

/// CLOCK_MONOTONIC now, ns: the pipeline time of the real-sensor readers.
pub fn mono_ns() -> i64 {
    let ts =
        nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC");
    ts.tv_sec() * 1_000_000_000 + ts.tv_nsec()
}

struct Pair {
    master: File,
    _slave: OwnedFd,
}

/// A fake device behind a symlink.
pub struct FakePort {
    link: PathBuf,
    pair: Option<Pair>,
    /// Bytes the reader sent, not yet consumed by [`FakePort::wait_for`].
    received: Vec<u8>,
}

fn new_pair(link: &Path) -> Pair {
    // not inherited by the processes the test starts: closing them here hangs up the pty
    let (master, slave) = uwbnav_node::serial::pty_at(link).expect("a pty behind the link");
    Pair {
        master: File::from(master),
        _slave: slave,
    }
}

impl FakePort {
    /// A device reachable at `link`.
    pub fn new(link: &Path) -> Self {
        Self {
            link: link.to_path_buf(),
            pair: Some(new_pair(link)),
            received: Vec::new(),
        }
    }

    /// The path the launch file names.
    pub fn link(&self) -> &Path {
        &self.link
    }

    /// Print `bytes` as the device (nothing while unplugged).
    pub fn write(&mut self, bytes: &[u8]) {
        if let Some(p) = self.pair.as_mut() {
            p.master.write_all(bytes).expect("write to the pty master");
        }
        self.drain(Duration::ZERO);
    }

    /// Read what the reader sent, waiting up to `timeout` for the first bytes.
    fn drain(&mut self, timeout: Duration) {
        let Some(p) = self.pair.as_mut() else {
            return;
        };
        let ms = u16::try_from(timeout.as_millis()).unwrap_or(u16::MAX);
        let mut fds = [PollFd::new(p.master.as_fd(), PollFlags::POLLIN)];
        if poll(&mut fds, PollTimeout::from(ms)).unwrap_or(0) > 0
            && fds[0]
                .revents()
                .is_some_and(|r| r.contains(PollFlags::POLLIN))
        {
            let mut buf = [0u8; 256];
            if let Ok(n) = p.master.read(&mut buf) {
                self.received.extend_from_slice(&buf[..n]);
            }
        }
    }

    /// Wait until the reader has sent `pattern` (consuming what came before it); false after
    /// `timeout`.
    pub fn wait_for(&mut self, pattern: &[u8], timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            if let Some(i) = self
                .received
                .windows(pattern.len())
                .position(|w| w == pattern)
            {
                self.received.drain(..i + pattern.len());
                return true;
            }
            if t0.elapsed() > timeout {
                return false;
            }
            self.drain(Duration::from_millis(20));
        }
    }

    /// The next command the reader sent: its bytes up to and including the CR that ends it;
    /// none within `timeout` (or while unplugged).
    pub fn next_command(&mut self, timeout: Duration) -> Option<Vec<u8>> {
        let t0 = Instant::now();
        loop {
            if let Some(i) = self.received.iter().position(|&b| b == b'\r') {
                return Some(self.received.drain(..=i).collect());
            }
            if t0.elapsed() > timeout || self.pair.is_none() {
                return None;
            }
            self.drain(Duration::from_millis(5));
        }
    }

    /// The device disappears: its link goes (as udev removes a `/dev/serial/by-id/` link),
    /// then both ends of the pty close. (The link must not keep pointing at the freed
    /// `/dev/pts/N`: the next pty the system makes may get that number.)
    pub fn unplug(&mut self) {
        let tmp = self.link.with_extension("tmp-link");
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink("/nonexistent/unplugged", &tmp).expect("symlink");
        std::fs::rename(&tmp, &self.link).expect("rename the symlink");
        self.pair = None;
        self.received.clear();
    }

    /// The device comes back: a new pty behind the same link.
    pub fn plug(&mut self) {
        self.pair = Some(new_pair(&self.link));
    }
}

impl Drop for FakePort {
    /// The link goes with the device: a process still trying to reopen it must not find the
    /// next pty the system makes under the same `/dev/pts/N`.
    fn drop(&mut self) {
        // (the directory may be gone already: nothing to do then)
        if self.pair.take().is_some() && self.link.exists() {
            let tmp = self.link.with_extension("tmp-link");
            let _ = std::fs::remove_file(&tmp);
            if std::os::unix::fs::symlink("/nonexistent/unplugged", &tmp).is_ok() {
                let _ = std::fs::rename(&tmp, &self.link);
            }
        }
    }
}

/// The fake robot both fake devices measure: it drives along x at `V` m/s from `X0` at the
/// monotonic time `t0_ns`.
#[derive(Debug, Clone, Copy)]
pub struct FakeRobot {
    /// When it started, CLOCK_MONOTONIC ns.
    pub t0_ns: i64,
}

impl FakeRobot {
    /// Forward speed, m/s.
    pub const V: f64 = 0.2;
    /// Start x, m.
    pub const X0: f64 = -1.0;
    /// y, m.
    pub const Y: f64 = 0.5;

    /// Position at `t_ns` (CLOCK_MONOTONIC).
    pub fn at(&self, t_ns: i64) -> (f64, f64) {
        let t = ((t_ns - self.t0_ns) as f64 * 1e-9).max(0.0);
        (Self::X0 + Self::V * t, Self::Y)
    }
}

/// The anchors of the fake tag: `(short id, x, y)`; the last is not in the test's launch file.
pub const FAKE_ANCHORS: [(u32, f64, f64); 5] = [
    (0x1C2B, -3.0, -3.0),
    (0x9A04, 3.0, -3.0),
    (0x0A3F, 3.0, 3.0),
    (0xD2E1, -3.0, 3.0),
    (0xBEEF, 9.0, 9.0),
];

/// A `lec` line of the fake tag with the robot at `(x, y)`.
pub fn lec_line(x: f64, y: f64) -> String {
    let mut s = format!("DIST,{}", FAKE_ANCHORS.len());
    for (i, (id, ax, ay)) in FAKE_ANCHORS.iter().enumerate() {
        let d = (x - ax).hypot(y - ay);
        s.push_str(&format!(",AN{i},{id:04X},{ax:.2},{ay:.2},0.00,{d:.3}"));
    }
    s.push_str(&format!(",POS,{x:.2},{y:.2},0.00,80\r\n"));
    s
}

/// The fake encoder board's geometry (the test's launch file has the same).
pub const TICKS_PER_REV: f64 = 1440.0;
/// Wheel radius, m.
pub const WHEEL_RADIUS: f64 = 0.035;

/// An `ENC` line of the fake board at `t_ns` (monotonic), with 16-bit counters and a 32-bit
/// microsecond clock that both start close to their wrap-around.
pub fn enc_line(robot: &FakeRobot, t_ns: i64, checksum: bool) -> String {
    let t = (t_ns - robot.t0_ns) as f64 * 1e-9;
    let ticks = (65_000.0
        + FakeRobot::V * t / (2.0 * std::f64::consts::PI * WHEEL_RADIUS) * TICKS_PER_REV)
        .round() as u64
        % 65_536;
    let time_us = (u32::MAX - 500_000).wrapping_add((t * 1e6).round() as u32);
    let body = format!("ENC,{time_us},{ticks},{ticks}");
    if checksum {
        let sum = body.bytes().fold(0u8, |a, b| a ^ b);
        format!("{body}*{sum:02X}\r\n")
    } else {
        format!("{body}\r\n")
    }
}
