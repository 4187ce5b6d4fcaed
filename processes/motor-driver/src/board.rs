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

use std::time::{Duration, Instant};

use sensor_protocols::framer::LineFramer;
use sensor_protocols::rosarduino::{Command, RESYNC, Reply, ReplyError};
use uwbnav_node::serial::{ReadEvent, SerialDevice};
use uwbnav_types::samples::{StreamHealth, fixed_name};

use crate::ROLE;

/// Unanswered commands in a row after which the board is taken for gone and reopened.
pub const UNANSWERED_LIMIT: u32 = 3;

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
    unanswered_in_row: u32,
    /// The `base` health stream: `received` good replies, `rejected` bad lines, `lost`
    /// unanswered commands, `missed_deadlines` times the board was lost or gone silent.
    pub stream: StreamHealth,
    /// Set when the port was (re)opened since the caller last looked: the board may have
    /// reset (its counters restart, its targets are zero), so the caller forgets what it
    /// sent and read.
    pub reopened: bool,
}

impl Board {
    /// The board behind an opened device.
    pub fn new(dev: SerialDevice, reply_timeout: Duration) -> Self {
        let mut b = Self {
            dev,
            reply_timeout,
            unanswered_in_row: 0,
            stream: StreamHealth {
                name: fixed_name("base"),
                ..StreamHealth::default()
            },
            reopened: true,
        };
        b.resync();
        b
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

    /// End any partial command the firmware holds and drop its answer.
    fn resync(&mut self) {
        if let Some(ReadEvent::Lost(why)) = self.dev.write(RESYNC) {
            self.lost(&why);
            return;
        }
        let until = Instant::now() + self.reply_timeout;
        let mut buf = [0u8; 128];
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.dev.read(&mut buf, left) {
                ReadEvent::Data(_) => {}
                ReadEvent::Idle => break,
                ReadEvent::Lost(why) => {
                    self.lost(&why);
                    return;
                }
                ReadEvent::Reopened => {}
            }
        }
        self.dev.discard_input();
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
            self.unanswered_in_row = 0;
            self.reopened = true;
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
                self.unanswered_in_row = 0;
                Ok(reply)
            }
            Some(Err((e, text))) => {
                self.stream.rejected += 1;
                self.unanswered_in_row = 0;
                Err(Failed::Bad(e, text))
            }
            None => {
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
