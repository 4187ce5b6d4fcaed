//! A serial device that a reader process owns: opened by path, read with a short timeout,
//! reopened by the same path after it was lost.
//!
//! Why here, in the process shell: both serial readers (the DWM1001 tag, the encoder board)
//! must survive what a robot's USB does to them (a cable pulled and plugged back, a device
//! that resets and comes back as the same `/dev/serial/by-id/...` link) without ever blocking
//! past their deadline. So every read waits at most the timeout it is given, a lost device is
//! noticed on the read that fails (an error, or end of file: the other end hung up), and while
//! it is gone a reopen is tried every `reopen_interval`, each attempt non-blocking. The bytes
//! go to the pure line framers of `sensor-protocols`; nothing here parses.
//!
//! The port is opened raw (no echo, no line editing) at the configured baud rate through the
//! `serialport` crate (without libudev: only enumeration needs it).

use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// What a [`SerialDevice::read`] brought.
#[derive(Debug)]
pub enum ReadEvent {
    /// This many bytes, now at the front of the buffer.
    Data(usize),
    /// Nothing within the timeout.
    Idle,
    /// The device was lost (unplugged, the other end hung up): why. It is reopened by path.
    Lost(String),
    /// The device was reopened after it was lost.
    Reopened,
}

/// A serial device, reopened by path when lost.
pub struct SerialDevice {
    path: String,
    baud: u32,
    reopen_interval: Duration,
    port: Option<Box<dyn serialport::SerialPort>>,
    next_attempt: Instant,
    /// Times the device was lost.
    pub losses: u64,
    /// Times it was reopened.
    pub reopens: u64,
}

fn open_port(path: &str, baud: u32) -> serialport::Result<Box<dyn serialport::SerialPort>> {
    serialport::new(path, baud)
        .timeout(Duration::from_millis(10))
        .open()
}

/// Where a reader's launch-file section says its real device is: the section's name and
/// source (`uwb`, `dwm1001`) for the errors, and its `device`, `baud`, `reopen_interval` keys.
#[derive(Debug, Clone, Copy)]
pub struct DeviceKeys<'a> {
    /// The launch-file section (`uwb`, `encoder`).
    pub section: &'a str,
    /// Its `source` (`dwm1001`, `serial`).
    pub source: &'a str,
    /// `<section>.device`.
    pub device: Option<&'a str>,
    /// `<section>.baud`.
    pub baud: u32,
    /// `<section>.reopen_interval`, s.
    pub reopen_interval: f64,
}

impl DeviceKeys<'_> {
    /// Open the device for `role`: refused at a time scale other than 1 (a real device runs in
    /// real time) and without `<section>.device`; an error naming the key and the device when
    /// it cannot be opened.
    pub fn open(&self, role: &str, time_scale: f64) -> Result<SerialDevice> {
        let Self {
            section, source, ..
        } = *self;
        if time_scale != 1.0 {
            anyhow::bail!(
                "{section}.source = \"{source}\" is a real device: it runs in real time, not at \
                 --time-scale {time_scale}"
            );
        }
        let path = self
            .device
            .ok_or_else(|| anyhow::anyhow!("{section}.device is not set"))?;
        SerialDevice::open(
            path,
            self.baud,
            Duration::from_secs_f64(self.reopen_interval),
        )
        .with_context(|| format!("{role}: {section}.device = {path:?}"))
    }
}

impl SerialDevice {
    /// Open the device at `path`; an error naming it when it cannot be opened.
    pub fn open(path: &str, baud: u32, reopen_interval: Duration) -> Result<Self> {
        let port = open_port(path, baud)
            .with_context(|| format!("cannot open the serial device {path}"))?;
        Ok(Self {
            path: path.to_string(),
            baud,
            reopen_interval,
            port: Some(port),
            next_attempt: Instant::now(),
            losses: 0,
            reopens: 0,
        })
    }

    /// The device's path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Log that the device was lost, as every reader says it: `<role>: <path> lost (<why>);
    /// reopening it every 0.5 s`.
    pub fn log_lost(&self, role: &str, why: &str) {
        tracing::warn!(
            "{role}: {} lost ({why}); reopening it every {:.1} s",
            self.path,
            self.reopen_interval.as_secs_f64()
        );
    }

    /// Log that the device was reopened.
    pub fn log_reopened(&self, role: &str) {
        tracing::warn!("{role}: {} reopened", self.path);
    }

    /// Log how often the device was lost and reopened (at the end of a run).
    pub fn log_account(&self, role: &str) {
        tracing::info!(
            "{role}: {}: lost {} times, reopened {} times",
            self.path,
            self.losses,
            self.reopens
        );
    }

    /// The device is open now.
    pub fn is_open(&self) -> bool {
        self.port.is_some()
    }

    fn lose(&mut self, why: String) -> ReadEvent {
        self.port = None;
        self.losses += 1;
        self.next_attempt = Instant::now() + self.reopen_interval;
        ReadEvent::Lost(why)
    }

    /// Read what arrives within `timeout` into `buf`. While the device is lost, try to reopen
    /// it when an attempt is due, otherwise wait out the timeout. Never blocks much longer
    /// than `timeout`.
    pub fn read(&mut self, buf: &mut [u8], timeout: Duration) -> ReadEvent {
        let Some(port) = self.port.as_mut() else {
            let now = Instant::now();
            if now >= self.next_attempt {
                match open_port(&self.path, self.baud) {
                    Ok(p) => {
                        self.port = Some(p);
                        self.reopens += 1;
                        return ReadEvent::Reopened;
                    }
                    Err(e) => {
                        tracing::debug!("cannot reopen {}: {e}", self.path);
                        self.next_attempt = now + self.reopen_interval;
                    }
                }
            }
            std::thread::sleep(timeout.min(self.next_attempt.saturating_duration_since(now)));
            return ReadEvent::Idle;
        };
        if let Err(e) = port.set_timeout(timeout.max(Duration::from_millis(1))) {
            return self.lose(format!("cannot set its timeout: {e}"));
        }
        match port.read(buf) {
            Ok(0) => self.lose("end of file (the other end hung up)".into()),
            Ok(n) => ReadEvent::Data(n),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                ReadEvent::Idle
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => ReadEvent::Idle,
            Err(e) => self.lose(e.to_string()),
        }
    }

    /// Write `bytes` (a command to the device); a failure loses the device.
    pub fn write(&mut self, bytes: &[u8]) -> Option<ReadEvent> {
        let port = self.port.as_mut()?;
        match port.write_all(bytes).and_then(|()| port.flush()) {
            Ok(()) => None,
            Err(e) => Some(self.lose(format!("write failed: {e}"))),
        }
    }

    /// Close the port as if the device had been lost (it stopped answering): it is reopened by
    /// its path from the next read on, every `reopen_interval`.
    pub fn drop_port(&mut self, why: &str) {
        if self.port.is_some() {
            let _ = self.lose(why.to_string());
        }
    }

    /// Drop whatever the device sent and nobody read yet.
    pub fn discard_input(&mut self) {
        if let Some(p) = self.port.as_mut() {
            let _ = p.clear(serialport::ClearBuffer::Input);
        }
    }
}

/// A pseudo-terminal in raw mode whose slave is reachable at `link` (a symlink, replaced
/// atomically: a reader never finds the path missing or half made), both ends close-on-exec:
/// `(master, slave)`. The fake devices of hardware-in-the-loop runs and of the tests stand
/// behind such links; keeping the slave open spares the master a hang-up while a reader
/// reopens.
pub fn pty_at(link: &std::path::Path) -> Result<(std::os::fd::OwnedFd, std::os::fd::OwnedFd)> {
    use nix::fcntl::{FcntlArg, FdFlag, fcntl};
    use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
    use std::os::fd::AsRawFd;
    let pty = nix::pty::openpty(None, None).context("openpty")?;
    for fd in [&pty.master, &pty.slave] {
        fcntl(fd, FcntlArg::F_SETFD(FdFlag::FD_CLOEXEC)).context("FD_CLOEXEC")?;
    }
    let mut t = tcgetattr(&pty.slave).context("tcgetattr")?;
    cfmakeraw(&mut t);
    tcsetattr(&pty.slave, SetArg::TCSANOW, &t).context("tcsetattr")?;
    let slave = std::fs::read_link(format!("/proc/self/fd/{}", pty.slave.as_raw_fd()))
        .context("the pty slave's path")?;
    let tmp = link.with_extension("tmp-link");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(&slave, &tmp)
        .with_context(|| format!("cannot link {}", tmp.display()))?;
    std::fs::rename(&tmp, link).with_context(|| format!("cannot link {}", link.display()))?;
    Ok((pty.master, pty.slave))
}
