//! uwbnav's recording format.
//!
//! Why a crate of its own: the recorder process, the replayer, and the `uwbnav info`, `diff`,
//! `latency`, `import` and `recover` commands all read or write the same files, and a
//! recording is only as good as the guarantees of its format: readable by Foxglove and the
//! ROS 2 tools, rebuildable bit for bit into the samples that were on the wire, and readable
//! up to the last flush when the robot lost power mid-write.
//!
//! - [`channels`]: the channels of a uwbnav recording: every IPC sample on its exact channel
//!   (`uwbnav_msgs` schemas derived from the sample's definition, bit-exact round trip), ROS
//!   mirrors for Foxglove, `sys/latency`.
//! - [`latency`]: the one latency computation (tracker, records, percentiles) shared by the
//!   launcher, the recorder and `uwbnav latency`.
//! - [`ros2`]: CDR (through serde and the `cdr` crate), the `ros2msg` definitions of the
//!   standard messages we record (`geometry_msgs/...`, `std_msgs/Header`) and the text of
//!   uwbnav's own from the field descriptions `uwbnav_types::message!` generates.
//! - [`writer`]: MCAP, profile `ros2`, zstd chunks, a chunk closed and flushed at least once a
//!   second so that a crash loses at most the open chunk; every chunk, the data section and
//!   the summary carry their CRC.
//! - [`reader`]: every message of every chunk whose records check, with every check MCAP
//!   allows (CRCs, lengths, bounds): a damaged record is named (offset, what failed) and is the
//!   only thing dropped, a truncated file is read to where it stops; [`reader::recover`]
//!   rebuilds an intact, indexed file from what is readable.
#![forbid(unsafe_code)]

pub mod channels;
pub mod gaps;
pub mod latency;
mod latency_record;
pub mod legacy;
pub mod reader;
pub mod ros2;
pub mod scene;
mod verify;
pub mod writer;

pub use channels::{
    AnySample, DecodeError, add_channels, decode, samples, write_latency, write_sample,
};
pub use latency::{LatencyRecord, LatencyReport, LatencyTracker, Percentiles};

pub use reader::{
    Damage, ReadError, RecordedChannel, RecordedMessage, Recording, RecoveryReport, Truncation,
    read_bytes, read_file, recover, recover_with,
};
pub use writer::{RecordingWriter, WriteError};

/// The MCAP profile of every uwbnav recording.
pub const PROFILE: &str = "ros2";
/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";

/// A recording file that holds nothing worth keeping: not even the MCAP magic, or cut short
/// before its first complete chunk (what a recorder leaves when its disk fills at once). A
/// complete file is never "nothing", even without messages: its metadata says what ran.
pub fn holds_nothing(path: &std::path::Path) -> bool {
    match read_file(path) {
        Ok(rec) => rec.chunks == 0 && rec.truncation.is_some(),
        Err(ReadError::NotMcap { .. }) => true,
        Err(ReadError::Io { .. }) => false,
    }
}
