//! Writing a recording.
//!
//! [`RecordingWriter`] writes MCAP with profile `ros2`, `ros2msg` schemas and `cdr`
//! messages, in zstd chunks. Durability is explicit: [`RecordingWriter::flush_if_due`]
//! closes the open chunk and flushes the file when the last flush is older than the flush
//! period (one second by default), so a crash or a power loss loses at most that much; the
//! recorder's writer thread calls it after every message and on idle wake-ups. Metadata
//! records are flushed as soon as they are written. [`RecordingWriter::finish`] writes the
//! summary and index, which makes the file seekable; a file without it (a killed recorder)
//! is still readable to its last flush and can be rebuilt with [`crate::reader::recover`].
//!
//! Every chunk carries the CRC-32 of its records (`uncompressed_crc`), the data end the CRC
//! of the data section and the footer the CRC of the summary (the mcap crate's defaults, set
//! explicitly here): the reader checks them all, and a CRC of 0 would mean "not computed".

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::{Compression, WriteOptions, Writer, records::MessageHeader, records::Metadata};

use crate::{MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING};

/// Why a write failed.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be created.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// MCAP or I/O error while writing (the message names the operating system's own error,
    /// e.g. `No space left on device (os error 28)`, which the MCAP error alone does not).
    #[error("cannot write {path}: {}", mcap_cause(source))]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
    /// A message could not be encoded as CDR.
    #[error("cannot encode a message for {topic}: {source}")]
    Encode {
        /// The topic.
        topic: String,
        /// Why.
        source: crate::ros2::CdrError,
    },
    /// A message for a topic that was never added.
    #[error("topic {0} was not added to the recording")]
    UnknownTopic(String),
}

/// An MCAP error with the I/O error inside it, if there is one.
fn mcap_cause(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

/// Default flush period, ns: a crash loses at most one second.
pub const DEFAULT_FLUSH_PERIOD_NS: u64 = 1_000_000_000;

/// Target uncompressed chunk size, bytes: small enough that the flush period, not the size,
/// usually closes chunks at the pipeline's rates.
const CHUNK_SIZE: u64 = 256 * 1024;

/// A recording being written.
pub struct RecordingWriter {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    last_flush_ns: Option<u64>,
    flush_period_ns: u64,
    messages: u64,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

impl RecordingWriter {
    /// Create `path`, a new file, and write the MCAP header. The file is created exclusively
    /// (`O_CREAT | O_EXCL`): a path that exists, a symbolic link among them, is refused, never
    /// written through or over. (The recorder, `uwbnav import` and `uwbnav recover` open their
    /// file with `uwbnav_node::domain::create_output`, which also replaces a recording of the
    /// user's at the path and names the owner of what it refuses, and hand it to
    /// [`Self::from_file`].)
    pub fn create(path: &Path, library: &str) -> Result<Self, WriteError> {
        let file = File::create_new(path).map_err(|source| WriteError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_file(file, path, library)
    }

    /// Write the MCAP header to `file`, a new empty file opened for writing at `path`.
    pub fn from_file(file: File, path: &Path, library: &str) -> Result<Self, WriteError> {
        let writer = WriteOptions::new()
            .profile(PROFILE)
            .library(library)
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            .calculate_summary_section_crc(true)
            .create(BufWriter::new(file))
            .map_err(|source| WriteError::Mcap {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels: HashMap::new(),
            sequences: HashMap::new(),
            last_flush_ns: None,
            flush_period_ns: DEFAULT_FLUSH_PERIOD_NS,
            messages: 0,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Change the flush period (ns).
    pub fn set_flush_period_ns(&mut self, ns: u64) {
        self.flush_period_ns = ns;
    }

    fn err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Add a topic with its `ros2msg` schema; adding it again is harmless.
    pub fn add_topic(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_text: &str,
    ) -> Result<u16, WriteError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema = self
            .writer
            .add_schema(schema_name, SCHEMA_ENCODING, schema_text.as_bytes())
            .map_err(|e| self.err(e))?;
        let id = self
            .writer
            .add_channel(schema, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Write one CDR message on `topic`: `log_time_ns` orders the recording (the time the
    /// recorder received it), `publish_time_ns` is the sample's own stamp.
    pub fn write(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        let id = *self
            .channels
            .get(topic)
            .ok_or_else(|| WriteError::UnknownTopic(topic.to_string()))?;
        let seq = self.sequences.entry(id).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id: id,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))?;
        self.messages += 1;
        if self.last_flush_ns.is_none() {
            self.last_flush_ns = Some(log_time_ns);
        }
        Ok(())
    }

    /// Write a metadata record (and flush it to disk at once).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        self.writer
            .write_metadata(&Metadata {
                name: name.to_string(),
                metadata: entries,
            })
            .map_err(|e| self.err(e))?;
        self.writer.flush().map_err(|e| self.err(e))
    }

    /// Close the open chunk and flush the file when the last flush is at least one flush
    /// period older than `now_ns` (any clock, as long as it is the same every call).
    /// Returns whether it flushed.
    pub fn flush_if_due(&mut self, now_ns: u64) -> Result<bool, WriteError> {
        match self.last_flush_ns {
            Some(t) if now_ns.saturating_sub(t) >= self.flush_period_ns => {
                self.flush()?;
                self.last_flush_ns = Some(now_ns);
                Ok(true)
            }
            None => {
                self.last_flush_ns = Some(now_ns);
                Ok(false)
            }
            _ => Ok(false),
        }
    }

    /// Close the open chunk and flush the file now.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.writer.flush().map_err(|e| self.err(e))
    }

    /// Write the summary and the index, and close the file.
    pub fn finish(mut self) -> Result<u64, WriteError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        Ok(self.messages)
    }
}
