//! Reading a recording, whole or truncated.
//!
//! The reader walks the file record by record, checking each record's length against the
//! bytes that are there, so it knows the offset of the first record that is cut short or
//! damaged. Everything before it is read: every message of every complete chunk (a chunk is
//! taken whole or not at all), every schema, channel and metadata record. A file that is not
//! MCAP at all is an error; a truncated or damaged one is a [`Recording`] with a
//! [`Truncation`] that says where and why it stops, and the caller decides (replay refuses
//! it unless told otherwise, `uwbnav recover` rebuilds it).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::read::parse_record;
use mcap::records::Record;

use crate::writer::{RecordingWriter, WriteError};

/// MCAP magic bytes.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode of the footer record.
const OP_FOOTER: u8 = 0x02;
/// Largest plausible compression ratio of a chunk.
const MAX_COMPRESSION_RATIO: u64 = 1000;
/// Largest chunk accepted, uncompressed, bytes.
const MAX_CHUNK: u64 = 1 << 30;

/// Why a file could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{path} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
}

/// Where and why a recording stops early.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// Byte offset of the first record that is incomplete or damaged.
    pub offset: u64,
    /// Length of the file.
    pub file_len: u64,
    /// What is wrong there.
    pub reason: String,
}

/// One message of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Index into [`Recording::channels`].
    pub channel: usize,
    /// Per-channel sequence number written by the recorder.
    pub sequence: u32,
    /// When the recorder received it, ns.
    pub log_time: u64,
    /// The sample's own stamp, ns.
    pub publish_time: u64,
    /// The CDR payload.
    pub data: Vec<u8>,
}

/// A channel (topic) of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedChannel {
    /// Topic name.
    pub topic: String,
    /// Message encoding (`cdr` for uwbnav's own recordings).
    pub message_encoding: String,
    /// Schema name, e.g. `geometry_msgs/msg/PoseStamped` (empty without schema).
    pub schema_name: String,
    /// Schema encoding (`ros2msg`).
    pub schema_encoding: String,
    /// Schema text.
    pub schema: Vec<u8>,
}

/// Everything readable in a recording.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The file's profile (`ros2`).
    pub profile: String,
    /// The library that wrote it.
    pub library: String,
    /// Channels in order of appearance.
    pub channels: Vec<RecordedChannel>,
    /// Messages in file order.
    pub messages: Vec<RecordedMessage>,
    /// Metadata records `(name, entries)`.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Set when the file stops early.
    pub truncation: Option<Truncation>,
    /// Complete chunks read.
    pub chunks: u64,
}

impl Recording {
    /// The channel index of `topic`.
    pub fn channel(&self, topic: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.topic == topic)
    }
    /// The messages of `topic`, in file order.
    pub fn messages_on<'a>(&'a self, topic: &str) -> impl Iterator<Item = &'a RecordedMessage> {
        let ch = self.channel(topic);
        self.messages.iter().filter(move |m| Some(m.channel) == ch)
    }
    /// A metadata record by name.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }
}

/// Read a recording file.
pub fn read_file(path: &Path) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_bytes(&bytes).ok_or_else(|| ReadError::NotMcap {
        path: path.to_path_buf(),
    })
}

#[derive(Default)]
struct Tables {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, usize>,
}

/// Read a recording from memory; `None` when the bytes are not MCAP at all.
pub fn read_bytes(buf: &[u8]) -> Option<Recording> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return None;
    }
    let mut rec = Recording::default();
    let mut tables = Tables::default();
    let len = buf.len() as u64;
    let outcome = scan(buf, MAGIC.len(), |op, body| {
        let record = parse_record(op, body)
            .map_err(|e| format!("damaged record (opcode {op:#04x}): {e}"))?;
        take(record, &mut rec, &mut tables)?;
        Ok(op != OP_FOOTER)
    });
    rec.truncation = match outcome {
        Scan::Stopped(pos) => {
            if buf.len() - pos < MAGIC.len() || &buf[pos..pos + MAGIC.len()] != MAGIC {
                Some(Truncation {
                    offset: pos as u64,
                    file_len: len,
                    reason: "the closing magic bytes are missing".into(),
                })
            } else {
                None
            }
        }
        Scan::End(pos) => Some(Truncation {
            offset: pos as u64,
            file_len: len,
            reason: "the file ends without its footer".into(),
        }),
        Scan::Bad(pos, reason) => Some(Truncation {
            offset: pos as u64,
            file_len: len,
            reason,
        }),
    };
    Some(rec)
}

/// How a scan of records ended.
enum Scan {
    /// The visitor asked to stop after the record ending at this offset.
    Stopped(usize),
    /// The buffer ended cleanly at this offset.
    End(usize),
    /// A record at this offset is cut short or damaged.
    Bad(usize, String),
}

/// Walk the records of `buf` from `pos`, checking every length against the bytes present,
/// and hand each `(opcode, body)` to `visit`, which returns whether to go on.
fn scan(
    buf: &[u8],
    mut pos: usize,
    mut visit: impl FnMut(u8, &[u8]) -> Result<bool, String>,
) -> Scan {
    loop {
        if pos == buf.len() {
            return Scan::End(pos);
        }
        if buf.len() - pos < 9 {
            return Scan::Bad(pos, "a record header is cut short".into());
        }
        let op = buf[pos];
        let mut lb = [0u8; 8];
        lb.copy_from_slice(&buf[pos + 1..pos + 9]);
        let body_len = u64::from_le_bytes(lb);
        let avail = (buf.len() - pos - 9) as u64;
        if body_len > avail {
            return Scan::Bad(
                pos,
                format!("a record of {body_len} bytes is cut short ({avail} bytes left)"),
            );
        }
        let body = &buf[pos + 9..pos + 9 + body_len as usize];
        match visit(op, body) {
            Ok(true) => pos += 9 + body_len as usize,
            Ok(false) => return Scan::Stopped(pos + 9 + body_len as usize),
            Err(reason) => return Scan::Bad(pos, reason),
        }
    }
}

/// Fold one top-level record into the recording; a chunk is taken whole or not at all.
fn take(record: Record<'_>, rec: &mut Recording, t: &mut Tables) -> Result<(), String> {
    match record {
        Record::Header(h) => {
            rec.profile = h.profile;
            rec.library = h.library;
        }
        Record::Chunk { header, data } => {
            // a damaged header could ask for any size: refuse absurd ones before the mcap
            // crate allocates the decompression buffer
            let limit = (data.len() as u64)
                .saturating_mul(MAX_COMPRESSION_RATIO)
                .max(1 << 20);
            if header.uncompressed_size > limit.min(MAX_CHUNK) {
                return Err(format!(
                    "damaged chunk: claims {} bytes uncompressed from {}",
                    header.uncompressed_size,
                    data.len()
                ));
            }
            let raw: Vec<u8> = match header.compression.as_str() {
                "" => data.into_owned(),
                "zstd" => zstd::bulk::decompress(&data, header.uncompressed_size as usize)
                    .map_err(|e| format!("damaged chunk: {e}"))?,
                other => return Err(format!("chunk compression `{other}` is not supported")),
            };
            if raw.len() as u64 != header.uncompressed_size {
                return Err("damaged chunk: wrong uncompressed size".into());
            }
            let mut staged = Vec::new();
            let inner = scan(&raw, 0, |op, body| {
                let r = parse_record(op, body)
                    .map_err(|e| format!("damaged chunk: record {op:#04x}: {e}"))?;
                match r {
                    Record::Message { .. } => staged.push(r.into_owned()),
                    Record::Chunk { .. } => return Err("damaged chunk: nested chunk".into()),
                    other => take(other, rec, t)?,
                }
                Ok(true)
            });
            if let Scan::Bad(_, reason) = inner {
                return Err(reason);
            }
            for m in staged {
                take(m, rec, t)?;
            }
            rec.chunks += 1;
        }
        Record::Schema { header, data } => {
            t.schemas
                .insert(header.id, (header.name, header.encoding, data.into_owned()));
        }
        Record::Channel(c) => {
            if t.channels.contains_key(&c.id) {
                return Ok(());
            }
            let (schema_name, schema_encoding, schema) =
                t.schemas.get(&c.schema_id).cloned().unwrap_or_default();
            t.channels.insert(c.id, rec.channels.len());
            rec.channels.push(RecordedChannel {
                topic: c.topic,
                message_encoding: c.message_encoding,
                schema_name,
                schema_encoding,
                schema,
            });
        }
        Record::Message { header, data } => {
            let channel = *t
                .channels
                .get(&header.channel_id)
                .ok_or_else(|| format!("message on unknown channel {}", header.channel_id))?;
            rec.messages.push(RecordedMessage {
                channel,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            });
        }
        Record::Metadata(m) => rec.metadata.push((m.name, m.metadata)),
        _ => {}
    }
    Ok(())
}

/// What [`recover`] kept.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryReport {
    /// Messages written to the new file.
    pub messages: u64,
    /// Complete chunks read from the damaged file.
    pub chunks: u64,
    /// Bytes of the damaged file that were readable.
    pub bytes_kept: u64,
    /// Length of the damaged file.
    pub file_len: u64,
    /// Time span of the messages kept, ns (first, last log time).
    pub span_ns: Option<(u64, u64)>,
    /// The input was already complete.
    pub was_complete: bool,
}

/// Why recovery failed.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The input could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The output could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// Rebuild a complete, indexed recording at `output` from everything readable in `input`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoveryReport, RecoverError> {
    let rec = read_file(input)?;
    let mut w = RecordingWriter::create(output, "uwbnav recover")?;
    for (name, entries) in &rec.metadata {
        w.write_metadata(name, entries.clone())?;
    }
    for c in &rec.channels {
        w.add_topic(
            &c.topic,
            &c.schema_name,
            &String::from_utf8_lossy(&c.schema),
        )?;
    }
    for m in &rec.messages {
        w.write(
            &rec.channels[m.channel].topic,
            m.log_time,
            m.publish_time,
            &m.data,
        )?;
    }
    let messages = w.finish()?;
    let file_len = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    let span = rec
        .messages
        .iter()
        .map(|m| m.log_time)
        .fold(None, |acc: Option<(u64, u64)>, t| match acc {
            None => Some((t, t)),
            Some((a, b)) => Some((a.min(t), b.max(t))),
        });
    Ok(RecoveryReport {
        messages,
        chunks: rec.chunks,
        bytes_kept: rec.truncation.as_ref().map_or(file_len, |t| t.offset),
        file_len,
        span_ns: span,
        was_complete: rec.truncation.is_none(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("uwbnav-recording-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A file of `n` messages on two topics, flushed (a chunk closed) every 10 messages.
    fn sample_file(path: &Path, n: u64, finish: bool) {
        let mut w = RecordingWriter::create(path, "test").unwrap();
        w.set_flush_period_ns(10);
        let mut meta = BTreeMap::new();
        meta.insert("seed".to_string(), "7".to_string());
        w.write_metadata("uwbnav", meta).unwrap();
        let (pn, ps) = ros2::pose_stamped_schema();
        let (tn, ts) = ros2::twist_stamped_schema();
        w.add_topic("/truth", pn, &ps).unwrap();
        w.add_topic("/cmd", tn, &ts).unwrap();
        for i in 0..n {
            let msg = ros2::PoseStamped {
                header: ros2::Header {
                    stamp: ros2::Time::from_ns(i as i64),
                    frame_id: "map".into(),
                },
                pose: ros2::Pose::default(),
            };
            let topic = if i % 2 == 0 { "/truth" } else { "/cmd" };
            let data = if i % 2 == 0 {
                ros2::encode(&msg).unwrap()
            } else {
                ros2::encode(&ros2::TwistStamped::default()).unwrap()
            };
            w.write(topic, i, i, &data).unwrap();
            w.flush_if_due(i).unwrap();
        }
        if finish {
            w.finish().unwrap();
        } else {
            w.flush().unwrap();
            std::mem::forget(w); // as if the process was killed: no summary, no footer
        }
    }

    #[test]
    fn a_finished_file_reads_completely() {
        let d = tmp("full");
        let p = d.join("a.mcap");
        sample_file(&p, 100, true);
        let r = read_file(&p).unwrap();
        assert!(r.truncation.is_none(), "{:?}", r.truncation);
        assert_eq!(r.profile, "ros2");
        assert_eq!(r.messages.len(), 100);
        assert_eq!(r.messages_on("/truth").count(), 50);
        assert_eq!(r.metadata("uwbnav").unwrap()["seed"], "7");
        let c = &r.channels[r.channel("/truth").unwrap()];
        assert_eq!(
            (c.schema_name.as_str(), c.message_encoding.as_str()),
            ("geometry_msgs/msg/PoseStamped", "cdr")
        );
        let m: ros2::PoseStamped =
            ros2::decode(&r.messages_on("/truth").nth(3).unwrap().data).unwrap();
        assert_eq!(m.header.stamp.nanosec, 6);
        assert!(r.chunks >= 9, "flushes closed {} chunks", r.chunks);
    }

    #[test]
    fn every_cut_keeps_every_complete_chunk_and_names_the_offset() {
        let d = tmp("cut");
        let p = d.join("a.mcap");
        sample_file(&p, 60, true);
        let full = std::fs::read(&p).unwrap();
        let all = read_bytes(&full).unwrap();
        let mut last = 0;
        let mut steps = 0;
        for cut in 8..full.len() {
            let r = read_bytes(&full[..cut]).expect("still MCAP");
            let t = r.truncation.as_ref().expect("a cut file is truncated");
            assert!(t.offset <= cut as u64 && t.file_len == cut as u64);
            // what is read is a prefix of the whole, and grows a chunk at a time
            assert!(r.messages.len() >= last, "cut {cut}");
            assert_eq!(
                r.messages[..],
                all.messages[..r.messages.len()],
                "cut {cut}"
            );
            if r.messages.len() > last {
                steps += 1;
            }
            last = r.messages.len();
        }
        assert_eq!(last, 60);
        assert_eq!(
            steps, all.chunks,
            "messages appear exactly when a chunk completes"
        );
    }

    #[test]
    fn a_killed_writer_leaves_a_file_readable_to_its_last_flush_and_recover_rebuilds_it() {
        let d = tmp("killed");
        let p = d.join("killed.mcap");
        sample_file(&p, 55, false);
        let r = read_file(&p).unwrap();
        assert!(r.truncation.is_some());
        assert_eq!(r.messages.len(), 55, "everything flushed is readable");
        let out = d.join("recovered.mcap");
        let rep = recover(&p, &out).unwrap();
        assert_eq!(rep.messages, 55);
        assert!(!rep.was_complete);
        let again = read_file(&out).unwrap();
        assert!(again.truncation.is_none());
        assert_eq!(again.messages.len(), 55);
        assert_eq!(again.metadata("uwbnav").unwrap()["seed"], "7");
        // the recovered file has a summary: the mcap crate's indexed reader finds it
        let bytes = std::fs::read(&out).unwrap();
        assert!(mcap::read::Summary::read(&bytes).unwrap().is_some());
    }

    #[test]
    fn foreign_files_are_refused_not_panicked_on() {
        let d = tmp("foreign");
        let p = d.join("x.mcap");
        std::fs::write(&p, b"this is not an mcap file at all").unwrap();
        assert!(matches!(read_file(&p), Err(ReadError::NotMcap { .. })));
        assert!(matches!(
            read_file(&d.join("missing.mcap")),
            Err(ReadError::Io { .. })
        ));
        assert!(read_bytes(b"").is_none());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// Flipping bytes anywhere never panics the reader.
        #[test]
        fn corrupt_bytes_never_panic(flips in proptest::collection::vec((0usize..4000, proptest::prelude::any::<u8>()), 1..8)) {
            let d = std::env::temp_dir().join(format!("uwbnav-recording-fuzz-{}", std::process::id()));
            let _ = std::fs::create_dir_all(&d);
            let p = d.join("base.mcap");
            if !p.exists() {
                sample_file(&p, 40, true);
            }
            let mut bytes = std::fs::read(&p).unwrap();
            for (at, v) in flips {
                let i = at % bytes.len();
                bytes[i] ^= v;
            }
            let _ = read_bytes(&bytes);
        }
    }
}
