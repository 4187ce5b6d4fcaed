//! The link to the motor board: one command, one reply, in order, never waiting past the
//! reply timeout.
//!
//! Every transaction drops whatever the board sent unasked (as both ROSArduinoBridge hosts
//! flush before each command), writes the command's exact bytes, and takes the first complete
//! line that arrives within `reply_timeout` as its reply, parsed strictly for that command
//! ([`Command::parse_reply`]): garbage, a cut line or a reply to another command is an error
//! counted as rejected, never a value. A command unanswered within the timeout is counted
//! lost; after [`UNANSWERED_LIMIT`] in a row the board is taken for gone and the port is
//! closed and reopened by its path every `reopen_interval`, as an unplugged one is. After
//! every (re)open the link is resynchronised ([`RESYNC`]: a bare CR ends whatever partial
//! command the firmware holds; its reply is discarded).
//!
//! **A silent board is probed, never commanded.** An Arduino resets when its port is opened
//! (DTR) and answers nothing while its bootloader runs (1-2 s); a board may also reset on its
//! own (a brown-out) and come back with its counters at 0. So a board that has not answered
//! since the port was opened, or since a command went unanswered, is *silent*:
//! [`Board::answering`] probes it with `e` (at most every [`PROBE_INTERVAL`], so that a
//! booting board does not hold the driver up every frame), and the driver sends it no wheel
//! command until it has answered. While a freshly opened board is silent for less than
//! `boot_timeout`, its silence is its boot, not a loss: unanswered probes are not counted
//! lost and do not close the port (which would reset it again). Each time the board may have
//! reset (a (re)open, an answer after a silence) [`Board::epoch`] moves on: the driver then
//! forgets what it sent and restarts its odometry from the board's counters.

use std::time::{Duration, Instant};

use sensor_protocols::framer::LineFramer;
use sensor_protocols::rosarduino::{Command, INVALID_COMMAND, RESYNC, Reply, ReplyError};
use uwbnav_node::serial::{ReadEvent, SerialDevice};
use uwbnav_types::samples::{StreamHealth, fixed_name};

use crate::ROLE;

/// Unanswered commands in a row after which the board is taken for gone and reopened.
pub const UNANSWERED_LIMIT: u32 = 3;

/// How often a silent board is probed.
pub const PROBE_INTERVAL: Duration = Duration::from_millis(100);

/// Why a transaction brought no reply.
#[derive(Debug, Clone, PartialEq)]
pub enum Failed {
    /// The port is closed (lost; a reopen is tried every `reopen_interval`).
    NotOpen,
    /// No complete line within the reply timeout.
    Timeout,
    /// A line that is not the reply to this command.
    Bad(ReplyError, String),
}

/// The motor board's serial link, with its counters.
pub struct Board {
    dev: SerialDevice,
    reply_timeout: Duration,
    boot_timeout: Duration,
    unanswered_in_row: u32,
    /// When the port was last (re)opened.
    opened_at: Instant,
    /// The board has not answered since the port was (re)opened.
    booting: bool,
    /// The board has not answered since the port was (re)opened or a command went
    /// unanswered, and since when.
    silent_since: Option<Instant>,
    next_probe: Instant,
    epoch: u64,
    /// The `base` health stream: `received` good replies, `rejected` bad lines, `lost`
    /// unanswered commands, `missed_deadlines` times the board was lost or gone silent.
    pub stream: StreamHealth,
}

impl Board {
    /// The board behind an opened device: a board that may be booting for `boot_timeout`.
    pub fn new(dev: SerialDevice, reply_timeout: Duration, boot_timeout: Duration) -> Self {
        let now = Instant::now();
        let mut b = Self {
            dev,
            reply_timeout,
            boot_timeout,
            unanswered_in_row: 0,
            opened_at: now,
            booting: true,
            silent_since: Some(now),
            next_probe: now,
            epoch: 0,
            stream: StreamHealth {
                name: fixed_name("base"),
                ..StreamHealth::default()
            },
        };
        b.resync();
        b
    }

    /// Moves on each time the board may have reset (a (re)open of the port, an answer after
    /// a silence): what was sent to it and read from it before is not what it holds.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Whether the board answers. A silent one (see the module documentation) is probed with
    /// `e` when a probe is due, and answers when that probe brought a line back.
    pub fn answering(&mut self) -> bool {
        if self.silent_since.is_none() {
            return true;
        }
        let now = Instant::now();
        if !self.dev.is_open() || now < self.next_probe {
            return false;
        }
        self.next_probe = now + PROBE_INTERVAL;
        // any line is an answer (`transact` keeps the account)
        let _ = self.transact(&Command::ReadEncoders);
        self.silent_since.is_none()
    }

    /// The port was (re)opened: a board that may be booting.
    fn opened(&mut self) {
        let now = Instant::now();
        self.opened_at = now;
        self.booting = true;
        self.silent_since = Some(now);
        self.next_probe = now;
        self.epoch += 1;
        self.unanswered_in_row = 0;
    }

    /// A line came back: the board answers.
    fn answered(&mut self) {
        self.unanswered_in_row = 0;
        let Some(since) = self.silent_since.take() else {
            return;
        };
        let silent = since.elapsed().as_secs_f64();
        if self.booting {
            self.booting = false;
            if silent > 2.0 * self.reply_timeout.as_secs_f64() {
                tracing::info!(
                    "{ROLE}: motor board {} answered {silent:.2} s after its port was opened \
                     (it reset on the open, as an Arduino does on DTR)",
                    self.dev.path()
                );
            }
        } else {
            self.epoch += 1;
            tracing::warn!(
                "{ROLE}: motor board {} answers again after {silent:.2} s of silence: it may \
                 have reset; its commands are sent anew and the odometry restarts from its \
                 counters",
                self.dev.path()
            );
        }
    }

    /// A command went unanswered: the board is silent (from now, unless it already was).
    fn unanswered(&mut self) {
        if self.silent_since.is_none() {
            self.silent_since = Some(Instant::now());
            self.next_probe = Instant::now();
        }
    }

    /// Booting: silent since the port was opened, for less than `boot_timeout`.
    fn in_boot(&self) -> bool {
        self.booting && self.opened_at.elapsed() < self.boot_timeout
    }

    /// The device's path.
    pub fn path(&self) -> &str {
        self.dev.path()
    }

    /// Times the port was lost and reopened.
    pub fn losses_and_reopens(&self) -> (u64, u64) {
        (self.dev.losses, self.dev.reopens)
    }

    /// The port is open.
    pub fn is_open(&self) -> bool {
        self.dev.is_open()
    }

    fn lost(&mut self, why: &str) {
        tracing::warn!(
            "{ROLE}: motor board {} lost ({why}); reopening it every reopen interval",
            self.dev.path()
        );
        self.stream.missed_deadlines += 1;
    }

    /// End any partial command the firmware holds and drop its answer (which, when it
    /// comes, says the board answers: the firmware's `Invalid Command` to a bare CR; a stale
    /// line from before the open is not an answer).
    fn resync(&mut self) {
        self.dev.discard_input();
        if let Some(ReadEvent::Lost(why)) = self.dev.write(RESYNC) {
            self.lost(&why);
            return;
        }
        let until = Instant::now() + self.reply_timeout;
        let mut buf = [0u8; 128];
        let mut framer = LineFramer::new();
        let mut line = false;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.dev.read(&mut buf, left) {
                ReadEvent::Data(n) => framer.push(&buf[..n], |l| line |= l == INVALID_COMMAND),
                ReadEvent::Idle => break,
                ReadEvent::Lost(why) => {
                    self.lost(&why);
                    return;
                }
                ReadEvent::Reopened => {}
            }
        }
        self.dev.discard_input();
        if line {
            self.answered();
        }
    }

    /// While the port is closed: try to reopen it (when an attempt is due, waiting at most
    /// `wait`). True when it is open.
    pub fn reconnect(&mut self, wait: Duration) -> bool {
        if self.dev.is_open() {
            return true;
        }
        let mut buf = [0u8; 1];
        if let ReadEvent::Reopened = self.dev.read(&mut buf, wait) {
            tracing::warn!("{ROLE}: motor board {} reopened", self.dev.path());
            self.opened();
            self.resync();
        }
        self.dev.is_open()
    }

    /// Send `cmd` and wait for its reply.
    pub fn transact(&mut self, cmd: &Command) -> Result<Reply, Failed> {
        if !self.dev.is_open() {
            return Err(Failed::NotOpen);
        }
        self.dev.discard_input();
        // a fresh framer: the reply is the first line after the command
        let mut framer = LineFramer::new();
        let mut got_bytes = false;
        if let Some(ReadEvent::Lost(why)) = self.dev.write(cmd.encode().as_bytes()) {
            self.lost(&why);
            return Err(Failed::NotOpen);
        }
        let until = Instant::now() + self.reply_timeout;
        let mut buf = [0u8; 64];
        let mut line: Option<Result<Reply, (ReplyError, String)>> = None;
        while line.is_none() {
            let Some(left) = until.checked_duration_since(Instant::now()) else {
                break;
            };
            match self.dev.read(&mut buf, left) {
                ReadEvent::Data(n) => {
                    got_bytes = true;
                    framer.push(&buf[..n], |l| {
                        if line.is_none() {
                            line = Some(cmd.parse_reply(l).map_err(|e| (e, l.to_string())));
                        }
                    })
                }
                ReadEvent::Idle => {}
                ReadEvent::Lost(why) => {
                    self.lost(&why);
                    return Err(Failed::NotOpen);
                }
                ReadEvent::Reopened => {}
            }
        }
        let f = framer.stats();
        let thrown = f.overlong + f.not_utf8;
        if line.is_none() && (got_bytes || thrown > 0) {
            // bytes but no line: a cut or overlong line, garbage without a line end
            self.stream.rejected += 1;
            // bytes came back: not an unanswered command
            self.unanswered_in_row = 0;
            return Err(Failed::Bad(
                ReplyError::Malformed,
                "(no complete line)".into(),
            ));
        }
        self.stream.rejected += thrown;
        match line {
            Some(Ok(reply)) => {
                self.stream.received += 1;
                self.answered();
                Ok(reply)
            }
            Some(Err((e, text))) => {
                // a line, but not the reply: bytes come back (not unanswered), yet a silent
                // board has not answered (it may be a stale line from before a reset)
                self.stream.rejected += 1;
                self.unanswered_in_row = 0;
                Err(Failed::Bad(e, text))
            }
            None if self.in_boot() => Err(Failed::Timeout),
            None => {
                if self.booting {
                    // the boot is over: from now on a silent board, whose silence counts
                    self.booting = false;
                    tracing::warn!(
                        "{ROLE}: the motor board {} has not answered within boot_timeout = \
                         {:.1} s; it is probed until it does, and sent no wheel command before",
                        self.dev.path(),
                        self.boot_timeout.as_secs_f64()
                    );
                }
                self.unanswered();
                self.stream.lost += 1;
                self.unanswered_in_row += 1;
                if self.unanswered_in_row >= UNANSWERED_LIMIT {
                    let why = format!("{} commands in a row unanswered", self.unanswered_in_row);
                    self.dev.drop_port(&why);
                    self.lost(&why);
                    self.unanswered_in_row = 0;
                }
                Err(Failed::Timeout)
            }
        }
    }
}
