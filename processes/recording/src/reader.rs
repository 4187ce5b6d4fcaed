//! Reading a recording, whole, truncated or damaged, and checking every byte of it.
//!
//! The reader walks the file record by record, checking each record's length against the
//! bytes that are there and each record's layout against its length, each chunk's records
//! against the chunk's CRC and each record inside a chunk against the chunk's bounds, the
//! data section against the data end's CRC and the summary against the footer's CRC (the
//! checks are in `verify.rs`). What it finds is one of three things:
//!
//! - **intact**: every check holds ([`Recording::is_intact`]);
//! - **damaged** ([`Recording::damage`]): a record fails its check and readable records
//!   follow it. The damaged record is named (its offset, what failed) and is the only thing
//!   dropped: the reader finds the next record by the summary's index when the summary is
//!   intact, else by scanning forward for a chunk (opcode 0x06) whose every field agrees and
//!   whose records match its CRC, or a metadata record whose layout is exact, and reads on
//!   from there. A chunk whose records match its CRC is kept even when a field around them
//!   (its opcode, record length, compression, uncompressed size, time range) is damaged:
//!   that damage is named too, with nothing dropped. Damage outside the chunks' records (a
//!   metadata record, an index) shows as a mismatch of the data section's CRC, which is
//!   reported when no damaged record explains it;
//! - **truncated** ([`Recording::truncation`]): the readable part ends before the footer
//!   (a recorder killed mid-chunk, a robot that lost power, a file cut short or ending in
//!   garbage); everything before that offset is read.
//!
//! A file that is not MCAP at all is an error. For the rest the caller decides: `uwbnav
//! info` exits non-zero, replay and diff refuse unless told otherwise, `uwbnav recover`
//! rebuilds an intact file from what is readable ([`recover`]). A CRC of 0 means "not
//! computed" (MCAP's convention) and is accepted: such a record is checked by its structure
//! only. A file without its end has no data-section CRC: there a damaged record outside the
//! chunks is caught by its structure only.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use mcap::read::parse_record;
use mcap::records::Record;

use crate::verify::{
    self, Chunk, DATA_END_RECORD, Footer, MAGIC, OP_CHUNK, OP_DATA_END, OP_FOOTER, OP_HEADER,
    OP_METADATA, RECORD_HEADER, check_layout, chunk_records, crc32, is_chunk_at, is_known_op,
    is_metadata_at, is_summary_only, op_name, read_chunk, record_header,
};
use crate::writer::{RecordingWriter, WriteError};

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

/// Where and why the readable part of a recording ends before its footer.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Truncation {
    /// Byte offset of the first record that is incomplete (or damaged, with nothing readable
    /// after it).
    pub offset: u64,
    /// Length of the file.
    pub file_len: u64,
    /// What is wrong there.
    pub reason: String,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "truncated at byte {} of {}: {}",
            self.offset, self.file_len, self.reason
        )
    }
}

/// A damaged record, with readable records after it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Damage {
    /// Byte offset of the damaged record.
    pub offset: u64,
    /// Bytes dropped from `offset` on, up to the next readable record; 0 when the record's
    /// contents check and are kept (a field around them is damaged) or when the damage
    /// cannot be placed (a section's CRC).
    pub dropped_bytes: u64,
    /// What failed, naming the record and its offset, e.g. "chunk at byte 4541: CRC mismatch
    /// (stored 0xe736e477, computed 0x0c1f27a4)".
    pub what: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.dropped_bytes > 0 {
            write!(
                f,
                "{}: dropped ({} bytes, read on at byte {})",
                self.what,
                self.dropped_bytes,
                self.offset + self.dropped_bytes
            )
        } else {
            f.write_str(&self.what)
        }
    }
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

/// Everything readable in a recording, and what is wrong with it.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The file's profile (`ros2`).
    pub profile: String,
    /// The library that wrote it.
    pub library: String,
    /// Channels in order of appearance (those only the summary defines last).
    pub channels: Vec<RecordedChannel>,
    /// Messages in file order.
    pub messages: Vec<RecordedMessage>,
    /// Metadata records `(name, entries)`.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Set when the readable part ends before the footer.
    pub truncation: Option<Truncation>,
    /// Damaged records, in file order.
    pub damage: Vec<Damage>,
    /// Chunks read (their records checked).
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
    /// Every check holds: not truncated, nothing damaged.
    pub fn is_intact(&self) -> bool {
        self.truncation.is_none() && self.damage.is_empty()
    }
    /// The damage in one line, `None` when there is none: "1 damaged record: chunk at byte
    /// 4541: CRC mismatch (...): dropped (...)".
    pub fn damage_summary(&self) -> Option<String> {
        let n = self.damage.len();
        (n > 0).then(|| {
            let list: Vec<String> = self.damage.iter().map(ToString::to_string).collect();
            format!(
                "{n} damaged record{}: {}",
                if n == 1 { "" } else { "s" },
                list.join("; ")
            )
        })
    }
    /// What is wrong with the file, one line each: the damage in file order, then where
    /// the readable part ends.
    pub fn problems(&self) -> Vec<String> {
        self.damage
            .iter()
            .map(ToString::to_string)
            .chain(self.truncation.iter().map(ToString::to_string))
            .collect()
    }
}

/// Read a recording file, checking it.
pub fn read_file(path: &Path) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_bytes(&bytes).ok_or_else(|| ReadError::NotMcap {
        path: path.to_path_buf(),
    })
}

/// Read a recording from memory, checking it; `None` when the bytes are not MCAP at all.
pub fn read_bytes(buf: &[u8]) -> Option<Recording> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return None;
    }
    let mut w = Walk::new(buf);
    w.read_tail();
    w.walk();
    Some(w.finish())
}

/// A message read, its channel not yet resolved (the channel may be defined later, by the
/// summary).
struct Pending {
    /// Offset of the record (the chunk) that holds it.
    at: usize,
    channel_id: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// What the walk does next.
enum Step {
    /// Read on at this offset.
    Next(usize),
    /// The data section ended; the summary starts at this offset.
    DataEnd(usize),
    /// The record is not readable.
    Bad {
        /// What it is ("chunk", "metadata", ...).
        what: &'static str,
        /// What failed.
        why: String,
        /// The file ends inside it.
        cut: bool,
    },
}

fn bad(what: &'static str, why: impl Into<String>) -> Step {
    Step::Bad {
        what,
        why: why.into(),
        cut: false,
    }
}

/// The state of one reading.
struct Walk<'a> {
    buf: &'a [u8],
    rec: Recording,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    /// Channel ids in order of appearance.
    channel_order: Vec<u16>,
    messages: Vec<Pending>,
    /// Offsets of the chunks read.
    chunks_at: BTreeSet<usize>,
    damage: Vec<Damage>,
    /// Offsets where a record is known to start (from the footer and an intact summary):
    /// where reading goes on after damage.
    anchors: BTreeSet<usize>,
    footer: Option<Footer>,
    /// The end of the data section, when an intact summary says where it is.
    data_end: Option<usize>,
    summary_damage: Vec<Damage>,
    summary_schemas: Vec<(u16, String, String, Vec<u8>)>,
    summary_channels: Vec<mcap::records::Channel>,
    summary_chunks: Vec<usize>,
}

impl<'a> Walk<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Self {
            buf,
            rec: Recording::default(),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            channel_order: Vec::new(),
            messages: Vec::new(),
            chunks_at: BTreeSet::new(),
            damage: Vec::new(),
            anchors: BTreeSet::new(),
            footer: None,
            data_end: None,
            summary_damage: Vec::new(),
            summary_schemas: Vec::new(),
            summary_channels: Vec::new(),
            summary_chunks: Vec::new(),
        }
    }

    /// The footer and, when it checks, the summary: where the data section ends, where its
    /// chunks and metadata records start, and its schemas and channels.
    fn read_tail(&mut self) {
        let buf = self.buf;
        let Some(f) = verify::footer(buf) else {
            return;
        };
        self.footer = Some(f);
        self.anchors.insert(f.offset);
        let start = if f.summary_start == 0 {
            f.offset
        } else if (MAGIC.len() as u64..=f.offset as u64).contains(&f.summary_start) {
            f.summary_start as usize
        } else {
            self.summary_damage.push(Damage {
                offset: f.offset as u64,
                dropped_bytes: 0,
                what: format!(
                    "footer at byte {}: its summary start {} is not a byte before it (the \
                     summary is not used)",
                    f.offset, f.summary_start
                ),
            });
            return;
        };
        let crc_end = verify::summary_crc_end(&f);
        if f.summary_crc != 0 {
            let computed = crc32(&buf[start..crc_end]);
            if computed != f.summary_crc {
                self.summary_damage.push(Damage {
                    offset: start as u64,
                    dropped_bytes: 0,
                    what: format!(
                        "summary at byte {start} (to byte {crc_end}): CRC mismatch (stored \
                         {:#010x}, computed {computed:#010x}); the summary is not used",
                        f.summary_crc
                    ),
                });
                return;
            }
        }
        let mut at = start;
        let mut s = SummaryRead::default();
        while at < f.offset {
            match summary_record(buf, at, f.offset, &mut s) {
                Ok(next) => at = next,
                Err(e) => {
                    self.summary_damage.push(Damage {
                        offset: at as u64,
                        dropped_bytes: 0,
                        what: format!("summary record at byte {at}: {e}; the summary is not used"),
                    });
                    return;
                }
            }
        }
        // trusted: the summary's offsets are where records start
        self.data_end = Some(start);
        self.anchors.insert(start);
        if let Some(d) = start.checked_sub(DATA_END_RECORD)
            && record_header(buf, d) == Some((OP_DATA_END, 4))
        {
            self.anchors.insert(d);
        }
        let inside = |o: u64| (MAGIC.len() as u64..start as u64).contains(&o);
        for o in s
            .chunks
            .iter()
            .chain(&s.metadata)
            .copied()
            .filter(|&o| inside(o))
        {
            self.anchors.insert(o as usize);
        }
        self.summary_chunks = s
            .chunks
            .into_iter()
            .filter(|&o| inside(o))
            .map(|o| o as usize)
            .collect();
        self.summary_schemas = s.schemas;
        self.summary_channels = s.channels;
    }

    /// Walk the records from the first after the magic bytes to the footer.
    fn walk(&mut self) {
        let buf = self.buf;
        let len = buf.len();
        let mut pos = MAGIC.len();
        let mut in_data = true;
        loop {
            let at_footer = self.footer.is_some_and(|f| f.offset == pos);
            if in_data && (at_footer || self.data_end == Some(pos)) {
                // the data section ends here without its data end record (or with one
                // dropped with damage, which is named already)
                if self.damage.is_empty() {
                    self.damage.push(Damage {
                        offset: pos as u64,
                        dropped_bytes: 0,
                        what: format!(
                            "data section: it ends at byte {pos} without its data end record \
                             (which holds its CRC)"
                        ),
                    });
                }
                in_data = false;
            }
            if at_footer {
                return;
            }
            if !in_data {
                match self.footer {
                    // the summary was read with the footer
                    Some(f) => pos = f.offset,
                    None => match self.summary_step(pos) {
                        Some(next) => pos = next,
                        None => return,
                    },
                }
                continue;
            }
            if pos == len {
                self.truncate(pos, "the file ends without its footer".into());
                return;
            }
            match self.data_record(pos) {
                Step::Next(next) => pos = next,
                Step::DataEnd(next) => {
                    in_data = false;
                    pos = next;
                }
                Step::Bad { what, why, cut } => match self.resync(pos) {
                    Some(next) => {
                        self.damage.push(Damage {
                            offset: pos as u64,
                            dropped_bytes: (next - pos) as u64,
                            what: format!("{what} at byte {pos}: {why}"),
                        });
                        pos = next;
                    }
                    None => {
                        let reason = if cut {
                            why
                        } else {
                            format!(
                                "the {what} record there is damaged ({why}) and nothing after \
                                 it is readable"
                            )
                        };
                        self.truncate(pos, reason);
                        return;
                    }
                },
            }
        }
    }

    fn truncate(&mut self, pos: usize, reason: String) {
        self.rec.truncation = Some(Truncation {
            offset: pos as u64,
            file_len: self.buf.len() as u64,
            reason,
        });
    }

    /// Where the data section must end: the summary's start, the footer, or the file's end.
    fn data_limit(&self) -> usize {
        self.data_end
            .or(self.footer.map(|f| f.offset))
            .unwrap_or(self.buf.len())
    }

    /// Read the record at `pos` in the data section.
    fn data_record(&mut self, pos: usize) -> Step {
        let buf = self.buf;
        let Some((op, n)) = record_header(buf, pos) else {
            return Step::Bad {
                what: "record",
                why: format!(
                    "a record header is cut short ({} bytes left)",
                    buf.len() - pos
                ),
                cut: true,
            };
        };
        if op == OP_CHUNK {
            return self.chunk(pos, None);
        }
        let what = op_name(op);
        let body_at = pos + RECORD_HEADER;
        let left = (buf.len() - body_at) as u64;
        if n > left {
            return Step::Bad {
                what,
                why: format!("a record of {n} bytes is cut short ({left} bytes left)"),
                cut: true,
            };
        }
        // a chunk whose opcode is damaged (cheap to rule out: its fields must agree)
        if is_chunk_at(buf, pos) {
            return self.chunk(pos, Some(op));
        }
        let end = body_at + n as usize;
        let limit = self.data_limit();
        if end > limit {
            return bad(
                what,
                format!("it runs past the end of the data section (byte {limit})"),
            );
        }
        if op >= 0x80 {
            // a private record: not ours to read
            return Step::Next(end);
        }
        if !is_known_op(op) {
            return bad(
                "record",
                format!("its opcode {op:#04x} is not an MCAP record's"),
            );
        }
        if is_summary_only(op) {
            return bad(what, "it does not belong in the data section");
        }
        if (op == OP_HEADER) != (pos == MAGIC.len()) {
            return bad(
                what,
                if op == OP_HEADER {
                    "a second header"
                } else {
                    "the first record is not a header"
                },
            );
        }
        let body = &buf[body_at..end];
        if let Err(e) = check_layout(op, body) {
            return bad(what, e);
        }
        let record = match parse_record(op, body) {
            Ok(r) => r,
            Err(e) => return bad(what, e.to_string()),
        };
        match record {
            Record::Header(h) => {
                self.rec.profile = h.profile;
                self.rec.library = h.library;
            }
            Record::Metadata(m) => self.rec.metadata.push((m.name, m.metadata)),
            Record::DataEnd(d) => {
                self.check_data_section(pos, d.data_section_crc);
                return Step::DataEnd(end);
            }
            other => self.take(pos, other),
        }
        Step::Next(end)
    }

    /// Schemas, channels and messages, from the data section or a chunk at `at`.
    fn take(&mut self, at: usize, record: Record<'_>) {
        match record {
            Record::Schema { header, data } => {
                self.schemas
                    .entry(header.id)
                    .or_insert_with(|| (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                self.channel_order.push(c.id);
                self.channels.insert(c.id, c);
            }
            Record::Message { header, data } => self.messages.push(Pending {
                at,
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            }),
            _ => {}
        }
    }

    /// Read the chunk at `pos`, whole or not at all; `damaged_op` when its opcode says it is
    /// something else.
    fn chunk(&mut self, pos: usize, damaged_op: Option<u8>) -> Step {
        let (end, records, time_range, verified, mut notes) = match read_chunk(self.buf, pos, false)
        {
            Chunk::Bad { reason, cut } => {
                return Step::Bad {
                    what: "chunk",
                    why: reason,
                    cut,
                };
            }
            Chunk::Good {
                end,
                records,
                time_range,
                verified,
                notes,
            } => (end, records, time_range, verified, notes),
        };
        let limit = self.data_limit();
        if end > limit {
            return bad(
                "chunk",
                format!("it runs past the end of the data section (byte {limit})"),
            );
        }
        let inner = match chunk_records(&records) {
            Ok(v) => v,
            Err(e) => return bad("chunk", e),
        };
        let mut staged = Vec::with_capacity(inner.len());
        for (at, op, body) in inner {
            match parse_record(op, body) {
                Ok(r) => staged.push(r),
                Err(e) => {
                    return bad(
                        "chunk",
                        format!(
                            "the {} record at byte {at} of its records: {e}",
                            op_name(op)
                        ),
                    );
                }
            }
        }
        let span = staged
            .iter()
            .filter_map(|r| match r {
                Record::Message { header, .. } => Some(header.log_time),
                _ => None,
            })
            .fold(None, |acc: Option<(u64, u64)>, t| match acc {
                None => Some((t, t)),
                Some((a, b)) => Some((a.min(t), b.max(t))),
            });
        if let Some((a, b)) = span
            && (a, b) != time_range
        {
            notes.push(format!(
                "its time range says {} to {} ns, its messages' log times span {a} to {b}",
                time_range.0, time_range.1
            ));
        }
        if let Some(op) = damaged_op {
            notes.insert(
                0,
                format!("its opcode is {op:#04x} ({}), not 0x06", op_name(op)),
            );
        }
        for r in staged {
            self.take(pos, r);
        }
        self.rec.chunks += 1;
        self.chunks_at.insert(pos);
        if !notes.is_empty() {
            self.damage.push(Damage {
                offset: pos as u64,
                dropped_bytes: 0,
                what: format!(
                    "chunk at byte {pos}: {}; its records {} and are kept",
                    notes.join("; "),
                    if verified {
                        "match its CRC"
                    } else {
                        "are whole"
                    }
                ),
            });
        }
        Step::Next(end)
    }

    /// The data end at `pos` says the CRC of every byte before it: report a mismatch that
    /// no damaged record explains (a damaged metadata record, header or index).
    fn check_data_section(&mut self, pos: usize, stored: u32) {
        if stored == 0 || !self.damage.is_empty() {
            return;
        }
        let computed = crc32(&self.buf[..pos]);
        if computed != stored {
            self.damage.push(Damage {
                offset: pos as u64,
                dropped_bytes: 0,
                what: format!(
                    "data section (bytes 0 to {pos}): CRC mismatch (stored {stored:#010x}, \
                     computed {computed:#010x}): a byte outside the chunks' records is \
                     damaged (a metadata record, a record header, an index or a chunk's \
                     header), or the CRC itself"
                ),
            });
        }
    }

    /// One record after the data end of a file without a footer (cut in its summary);
    /// `None` where the readable part ends.
    fn summary_step(&mut self, pos: usize) -> Option<usize> {
        let buf = self.buf;
        let Some((op, n)) = record_header(buf, pos) else {
            let reason = if pos == buf.len() {
                "the file ends without its footer".to_string()
            } else {
                format!(
                    "a record header is cut short ({} bytes left)",
                    buf.len() - pos
                )
            };
            self.truncate(pos, reason);
            return None;
        };
        let left = (buf.len() - pos - RECORD_HEADER) as u64;
        if n > left {
            self.truncate(
                pos,
                format!("a record of {n} bytes is cut short ({left} bytes left)"),
            );
            return None;
        }
        let end = pos + RECORD_HEADER + n as usize;
        if op == OP_FOOTER {
            self.truncate(
                end,
                "the closing magic bytes are missing after the footer".into(),
            );
            return None;
        }
        Some(end)
    }

    /// Where reading goes on after damage at `pos`: the first offset after it where a
    /// record is known to start (the footer, an intact summary's index), or where a chunk
    /// whose every field agrees and whose records check starts, or a metadata record with an
    /// exact layout, whichever comes first.
    fn resync(&self, pos: usize) -> Option<usize> {
        let buf = self.buf;
        let anchor = self.anchors.range(pos + 1..).next().copied();
        let stop = anchor.unwrap_or(buf.len()).min(buf.len());
        (pos + 1..stop)
            .find(|&q| match buf[q] {
                OP_CHUNK => is_chunk_at(buf, q),
                OP_METADATA => is_metadata_at(buf, q),
                _ => false,
            })
            .or(anchor)
    }

    /// Resolve the channels (the summary fills in those lost with a damaged chunk) and the
    /// messages, and collect the damage.
    fn finish(mut self) -> Recording {
        for (id, name, encoding, data) in std::mem::take(&mut self.summary_schemas) {
            self.schemas.entry(id).or_insert((name, encoding, data));
        }
        for c in std::mem::take(&mut self.summary_channels) {
            if !self.channels.contains_key(&c.id) {
                self.channel_order.push(c.id);
                self.channels.insert(c.id, c);
            }
        }
        // a chunk the summary indexes that was not read, and no damage explains
        for &o in &self.summary_chunks {
            let explained = self.damage.iter().any(|d| {
                let (a, b) = (d.offset, d.offset + d.dropped_bytes.max(1));
                (a..b).contains(&(o as u64))
            });
            if !self.chunks_at.contains(&o) && !explained {
                self.damage.push(Damage {
                    offset: o as u64,
                    dropped_bytes: 0,
                    what: format!(
                        "chunk at byte {o}: the summary indexes a chunk there, the data \
                         section has no readable one"
                    ),
                });
            }
        }
        let mut index = BTreeMap::new();
        for id in &self.channel_order {
            let c = &self.channels[id];
            let (schema_name, schema_encoding, schema) =
                self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
            index.insert(*id, self.rec.channels.len());
            self.rec.channels.push(RecordedChannel {
                topic: c.topic.clone(),
                message_encoding: c.message_encoding.clone(),
                schema_name,
                schema_encoding,
                schema,
            });
        }
        let mut orphans: BTreeMap<(usize, u16), u64> = BTreeMap::new();
        self.rec.messages.reserve(self.messages.len());
        for m in std::mem::take(&mut self.messages) {
            match index.get(&m.channel_id) {
                Some(&channel) => self.rec.messages.push(RecordedMessage {
                    channel,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data,
                }),
                None => *orphans.entry((m.at, m.channel_id)).or_default() += 1,
            }
        }
        for ((at, id), n) in orphans {
            self.damage.push(Damage {
                offset: at as u64,
                dropped_bytes: 0,
                what: format!(
                    "{} at byte {at}: {n} messages on channel {id}, which no readable record \
                     defines (a damaged record did): these messages are dropped",
                    if self.chunks_at.contains(&at) {
                        "chunk"
                    } else {
                        "message"
                    }
                ),
            });
        }
        self.damage.append(&mut self.summary_damage);
        self.damage.sort_by_key(|d| d.offset);
        self.rec.damage = self.damage;
        self.rec
    }
}

/// What an intact summary holds that the reader uses.
#[derive(Default)]
struct SummaryRead {
    schemas: Vec<(u16, String, String, Vec<u8>)>,
    channels: Vec<mcap::records::Channel>,
    chunks: Vec<u64>,
    metadata: Vec<u64>,
}

/// Read the summary record at `at` (the summary ends at `end`, the footer) into `s`; the
/// offset of the next.
fn summary_record(buf: &[u8], at: usize, end: usize, s: &mut SummaryRead) -> Result<usize, String> {
    let (op, n) = record_header(buf, at)
        .filter(|&(_, n)| at + RECORD_HEADER <= end && n <= (end - at - RECORD_HEADER) as u64)
        .ok_or("a record runs past the footer")?;
    let body = &buf[at + RECORD_HEADER..at + RECORD_HEADER + n as usize];
    let what = op_name(op);
    check_layout(op, body).map_err(|e| format!("{what} record: {e}"))?;
    match parse_record(op, body).map_err(|e| format!("{what} record: {e}"))? {
        Record::Schema { header, data } => {
            s.schemas
                .push((header.id, header.name, header.encoding, data.into_owned()))
        }
        Record::Channel(c) => s.channels.push(c),
        Record::ChunkIndex(ci) => s.chunks.push(ci.chunk_start_offset),
        Record::MetadataIndex(mi) => s.metadata.push(mi.offset),
        Record::Header(_)
        | Record::Footer(_)
        | Record::Chunk { .. }
        | Record::Message { .. }
        | Record::DataEnd(_) => {
            return Err(format!("a {what} record does not belong in the summary"));
        }
        _ => {}
    }
    Ok(at + RECORD_HEADER + n as usize)
}

/// What [`recover`] kept.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryReport {
    /// Messages written to the new file.
    pub messages: u64,
    /// Chunks read from the input (their records checked).
    pub chunks: u64,
    /// Bytes of the input that were read: all but the damaged records dropped and what
    /// follows the truncation.
    pub bytes_kept: u64,
    /// Length of the input.
    pub file_len: u64,
    /// Time span of the messages kept, ns (first, last log time).
    pub span_ns: Option<(u64, u64)>,
    /// The input was intact (nothing to recover: it was copied).
    pub was_complete: bool,
    /// The damaged records of the input, each dropped or, when its contents check, kept.
    pub damage: Vec<Damage>,
    /// Where the readable part of the input ends, when before its footer.
    pub truncation: Option<Truncation>,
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

/// Rebuild a complete, indexed recording at `output` from everything readable in `input`:
/// every chunk whose records check, before and after any damage, and the metadata.
/// The output is created new ([`RecordingWriter::create`]).
pub fn recover(input: &Path, output: &Path) -> Result<RecoveryReport, RecoverError> {
    recover_with(input, || RecordingWriter::create(output, "uwbnav recover"))
}

/// [`recover`] into the writer `create` makes, once `input` has been read.
pub fn recover_with(
    input: &Path,
    create: impl FnOnce() -> Result<RecordingWriter, WriteError>,
) -> Result<RecoveryReport, RecoverError> {
    let rec = read_file(input)?;
    let mut w = create()?;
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
    let readable = rec.truncation.as_ref().map_or(file_len, |t| t.offset);
    let dropped: u64 = rec.damage.iter().map(|d| d.dropped_bytes).sum();
    Ok(RecoveryReport {
        messages,
        chunks: rec.chunks,
        bytes_kept: readable.saturating_sub(dropped),
        file_len,
        span_ns: span,
        was_complete: rec.is_intact(),
        damage: rec.damage,
        truncation: rec.truncation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2;

    /// A scratch directory, removed when the test passes (kept and named when it fails).
    fn tmp(name: &str) -> uwbnav_scratch::Scratch {
        uwbnav_scratch::Scratch::new("uwbnav-recording", name)
    }

    /// A file of `n` messages on two topics, flushed (a chunk closed) every 10 messages, in
    /// a scratch directory `name` of its own: the directory and the file's path.
    fn sample_file(name: &str, n: u64, finish: bool) -> (uwbnav_scratch::Scratch, PathBuf) {
        let d = tmp(name);
        let path = d.join("a.mcap");
        let mut w = RecordingWriter::create(&path, "test").unwrap();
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
        (d, path)
    }

    #[test]
    fn a_finished_file_reads_completely() {
        let (_d, p) = sample_file("full", 100, true);
        let r = read_file(&p).unwrap();
        assert!(r.is_intact(), "{:?}", r.problems());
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
        let (_d, p) = sample_file("cut", 60, true);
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
        let (d, p) = sample_file("killed", 55, false);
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

    /// Where a chunk record is in a file.
    #[derive(Debug, Clone, Copy)]
    struct At {
        /// The record's first byte (its opcode).
        start: usize,
        /// One past its last byte.
        end: usize,
        /// Its compressed records.
        records: usize,
        /// Their length.
        compressed: usize,
    }

    impl At {
        /// Offset of a header field: 0 start time, 8 end time, 16 uncompressed size,
        /// 24 CRC, 28 compression name length, 32 the name, 36 (for `zstd`) compressed size.
        fn field(&self, at: usize) -> usize {
            self.start + RECORD_HEADER + at
        }
    }

    /// The chunks of a file, found by walking its records.
    fn chunks_of(b: &[u8]) -> Vec<At> {
        let mut out = Vec::new();
        let mut i = MAGIC.len();
        while let Some((op, n)) = record_header(b, i) {
            let end = i + RECORD_HEADER + n as usize;
            if op == OP_CHUNK {
                let body = i + RECORD_HEADER;
                let clen = verify::u32_at(b, body + 28).unwrap() as usize;
                let compressed = verify::u64_at(b, body + 32 + clen).unwrap() as usize;
                out.push(At {
                    start: i,
                    end,
                    records: body + 32 + clen + 8,
                    compressed,
                });
            }
            if op == OP_FOOTER || end > b.len() {
                break;
            }
            i = end;
        }
        out
    }

    /// The messages of each chunk, as ranges of the whole file's messages (the prefix of
    /// the file up to a chunk's end holds exactly the chunks before it and it).
    fn per_chunk(b: &[u8], chunks: &[At]) -> Vec<std::ops::Range<usize>> {
        let mut from = 0;
        chunks
            .iter()
            .map(|c| {
                let to = read_bytes(&b[..c.end]).unwrap().messages.len();
                let r = from..to;
                from = to;
                r
            })
            .collect()
    }

    /// A sample file's bytes, its messages, its chunks and their messages.
    struct Base {
        bytes: Vec<u8>,
        all: Vec<RecordedMessage>,
        chunks: Vec<At>,
        msgs: Vec<std::ops::Range<usize>>,
    }

    fn base(name: &str, finish: bool) -> Base {
        let (_d, p) = sample_file(name, 100, finish);
        let bytes = std::fs::read(&p).unwrap();
        let all = read_bytes(&bytes).unwrap().messages;
        let chunks = chunks_of(&bytes);
        let msgs = per_chunk(&bytes, &chunks);
        assert_eq!(chunks.len(), 10, "the sample has ten chunks");
        assert!(msgs.iter().all(|r| !r.is_empty()));
        Base {
            bytes,
            all,
            chunks,
            msgs,
        }
    }

    impl Base {
        /// What survives damage to chunk `k`: its messages are dropped and, in a file without
        /// a summary, with the first chunk (which defines the channels) every message.
        fn survivors(&self, k: usize, finished: bool) -> Vec<RecordedMessage> {
            if k == 0 && !finished {
                Vec::new()
            } else {
                self.without(k)
            }
        }
        /// The messages without those of chunk `k`.
        fn without(&self, k: usize) -> Vec<RecordedMessage> {
            let r = &self.msgs[k];
            [&self.all[..r.start], &self.all[r.end..]].concat()
        }
        /// The file with `bytes[at] ^= x` for each `(at, x)`.
        fn flipped(&self, flips: &[(usize, u8)]) -> Vec<u8> {
            let mut b = self.bytes.clone();
            for &(at, x) in flips {
                b[at] ^= x;
            }
            b
        }
    }

    /// `got` is `want`, or a short account of the first difference.
    #[track_caller]
    fn same(got: &[RecordedMessage], want: &[RecordedMessage], ctx: &str, r: &Recording) {
        let first = got.iter().zip(want).position(|(a, b)| a != b);
        assert!(
            got.len() == want.len() && first.is_none(),
            "{ctx}: {} messages read, {} expected, first difference at {first:?}; {:?}",
            got.len(),
            want.len(),
            r.problems()
        );
    }

    /// The damage at `offset`, with the file's problems in the panic message.
    fn damage_at(r: &Recording, offset: usize) -> &Damage {
        r.damage
            .iter()
            .find(|d| d.offset == offset as u64)
            .unwrap_or_else(|| panic!("no damage at byte {offset}: {:?}", r.problems()))
    }

    #[test]
    fn the_committed_recordings_are_intact_and_carry_every_crc() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_none_or(|x| x != "mcap") {
                continue;
            }
            let b = std::fs::read(&p).unwrap();
            let r = read_bytes(&b).unwrap();
            assert!(r.is_intact(), "{}: {:?}", p.display(), r.problems());
            assert!(r.chunks >= 3 && !r.messages.is_empty(), "{}", p.display());
            assert_crcs(&b, true);
            n += 1;
        }
        assert!(n >= 3, "the committed recordings are in {}", dir.display());
    }

    /// Every chunk of `b` has a CRC; a finished file's data section and summary too.
    fn assert_crcs(b: &[u8], finished: bool) {
        let chunks = chunks_of(b);
        assert!(!chunks.is_empty());
        for c in &chunks {
            let crc = verify::u32_at(b, c.field(24)).unwrap();
            assert_ne!(crc, 0, "the chunk at byte {} has no CRC", c.start);
        }
        if finished {
            let f = verify::footer(b).expect("a footer");
            assert_ne!(f.summary_crc, 0, "the summary has no CRC");
            let d = f.summary_start as usize - DATA_END_RECORD;
            assert_eq!(record_header(b, d), Some((OP_DATA_END, 4)));
            assert_ne!(
                verify::u32_at(b, d + 9).unwrap(),
                0,
                "the data section has no CRC"
            );
        }
    }

    #[test]
    fn the_writer_writes_every_crc() {
        assert_crcs(&base("crc-finished", true).bytes, true);
        assert_crcs(&base("crc-killed", false).bytes, false);
    }

    #[test]
    fn a_flipped_bit_in_a_chunks_compressed_records_drops_that_chunk_only() {
        for finish in [true, false] {
            let b = base(&format!("payload-{finish}"), finish);
            for (k, c) in b.chunks.iter().enumerate() {
                for at in [c.records, c.records + c.compressed / 2, c.end - 1] {
                    let r = read_bytes(&b.flipped(&[(at, 0x01)])).unwrap();
                    same(
                        &r.messages,
                        &b.survivors(k, finish),
                        &format!("chunk {k}, byte {at}"),
                        &r,
                    );
                    assert!(!r.is_intact());
                    let last_of_killed = !finish && k + 1 == b.chunks.len();
                    let what = if last_of_killed {
                        // nothing readable after it: the readable part ends there
                        let t = r.truncation.as_ref().unwrap();
                        assert_eq!(t.offset, c.start as u64, "{t:?}");
                        t.reason.clone()
                    } else {
                        let d = damage_at(&r, c.start);
                        // reading goes on at the next chunk (the message indexes between are
                        // dropped with it)
                        if let Some(n) = b.chunks.get(k + 1) {
                            assert_eq!(d.offset + d.dropped_bytes, n.start as u64, "{d}");
                        }
                        assert!(d.dropped_bytes >= (c.end - c.start) as u64, "{d}");
                        // in a file without a summary, the first chunk's channels go with it
                        assert_eq!(r.damage.len() == 1, finish || k > 0, "{:?}", r.problems());
                        assert!(d.to_string().contains("dropped"), "{d}");
                        d.what.clone()
                    };
                    assert!(
                        what.contains("CRC mismatch") || what.contains("does not decompress"),
                        "chunk {k}, byte {at}: {what}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_damaged_field_around_a_chunks_records_loses_nothing_and_is_named() {
        for finish in [true, false] {
            let b = base(&format!("fields-{finish}"), finish);
            for (k, c) in b.chunks.iter().enumerate() {
                let cases: [(&str, usize, u8, &str); 11] = [
                    (
                        "opcode to a message index",
                        c.start,
                        0x01,
                        "its opcode is 0x07",
                    ),
                    (
                        "opcode to a private one",
                        c.start,
                        0x80,
                        "its opcode is 0x86",
                    ),
                    ("opcode to a message", c.start, 0x03, "its opcode is 0x05"),
                    (
                        "record length, low byte",
                        c.start + 1,
                        0x01,
                        "its record length says",
                    ),
                    (
                        "record length, high byte",
                        c.start + 8,
                        0x80,
                        "its record length says",
                    ),
                    ("start time", c.field(0), 0x01, "its time range says"),
                    ("end time", c.field(15), 0x40, "its time range says"),
                    (
                        "uncompressed size",
                        c.field(16),
                        0x01,
                        "its uncompressed size says",
                    ),
                    (
                        "compression name",
                        c.field(33),
                        0x01,
                        "its compression says `zrtd`",
                    ),
                    (
                        "compressed size, low byte",
                        c.field(36),
                        0x02,
                        "its compressed size says",
                    ),
                    (
                        "compressed size, high byte",
                        c.field(43),
                        0x10,
                        "its compressed size says",
                    ),
                ];
                for (name, at, x, expect) in cases {
                    let r = read_bytes(&b.flipped(&[(at, x)])).unwrap();
                    same(&r.messages, &b.all, &format!("chunk {k}, {name}"), &r);
                    let d = damage_at(&r, c.start);
                    assert!(
                        d.what.contains(expect) && d.what.contains("kept"),
                        "chunk {k}, {name}: {d}"
                    );
                    assert_eq!(d.dropped_bytes, 0, "{d}");
                    assert_eq!(r.damage.len(), 1, "chunk {k}, {name}: {:?}", r.problems());
                    assert_eq!(r.truncation.is_some(), !finish, "{:?}", r.problems());
                }
            }
        }
    }

    #[test]
    fn a_damaged_crc_or_compression_name_length_drops_that_chunk_only() {
        let b = base("crcfield", true);
        for (k, c) in b.chunks.iter().enumerate() {
            for (at, x, expect) in [
                (c.field(24), 0x01, "CRC mismatch"),
                (c.field(27), 0x80, "CRC mismatch"),
                (c.field(28), 0x01, ""),
                (c.field(31), 0x01, ""),
            ] {
                let r = read_bytes(&b.flipped(&[(at, x)])).unwrap();
                same(
                    &r.messages,
                    &b.without(k),
                    &format!("chunk {k}, byte {at}"),
                    &r,
                );
                let d = damage_at(&r, c.start);
                assert!(d.dropped_bytes > 0 && d.what.contains(expect), "{d}");
                assert_eq!(r.damage.len(), 1, "{:?}", r.problems());
            }
        }
    }

    #[test]
    fn a_damaged_length_and_payload_resynchronise_on_the_next_chunk() {
        // the record length says more than the file holds and the records do not check:
        // nothing says where the chunk ends, the next one is found by scanning
        for finish in [true, false] {
            let b = base(&format!("resync-{finish}"), finish);
            for k in 0..b.chunks.len() - 1 {
                let c = b.chunks[k];
                let flips = [(c.start + 6, 0x01), (c.records + c.compressed / 2, 0x10)];
                let r = read_bytes(&b.flipped(&flips)).unwrap();
                same(
                    &r.messages,
                    &b.survivors(k, finish),
                    &format!("chunk {k}"),
                    &r,
                );
                let d = damage_at(&r, c.start);
                assert_eq!(
                    d.offset + d.dropped_bytes,
                    b.chunks[k + 1].start as u64,
                    "reading goes on at the next chunk: {d}"
                );
                assert_eq!(r.chunks, 9);
            }
        }
    }

    /// Rewrite chunk `c` of `b`: its decompressed records changed by `edit`, recompressed,
    /// with its CRC computed (`crc`) or 0. The file after it moves: use a file without a
    /// summary.
    fn rewrite_chunk(b: &[u8], c: At, crc: bool, edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
        let usize_ = verify::u64_at(b, c.field(16)).unwrap() as usize;
        let mut raw =
            zstd::bulk::decompress(&b[c.records..c.records + c.compressed], usize_).unwrap();
        edit(&mut raw);
        let z = zstd::bulk::compress(&raw, 3).unwrap();
        let mut body = Vec::new();
        body.extend_from_slice(&b[c.field(0)..c.field(16)]); // the time range
        body.extend_from_slice(&(raw.len() as u64).to_le_bytes());
        body.extend_from_slice(&(if crc { crc32(&raw) } else { 0 }).to_le_bytes());
        body.extend_from_slice(&4u32.to_le_bytes());
        body.extend_from_slice(b"zstd");
        body.extend_from_slice(&(z.len() as u64).to_le_bytes());
        body.extend_from_slice(&z);
        let mut out = b[..c.start].to_vec();
        out.push(OP_CHUNK);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&body);
        out.extend_from_slice(&b[c.end..]);
        out
    }

    /// The offset of the first message record in decompressed chunk records.
    fn first_message(raw: &[u8]) -> usize {
        let mut i = 0;
        loop {
            let (op, n) = record_header(raw, i).unwrap();
            if op == verify::OP_MESSAGE {
                return i;
            }
            i += RECORD_HEADER + n as usize;
        }
    }

    #[test]
    fn a_record_running_past_the_end_of_its_chunk_is_named_and_drops_that_chunk_only() {
        // written so (a writer's bug, or a chunk without CRC): the CRC cannot catch it, the
        // bounds must
        let b = base("bounds", false);
        for k in [1, 4, 9] {
            for crc in [true, false] {
                let c = b.chunks[k];
                let file = rewrite_chunk(&b.bytes, c, crc, |raw| {
                    let m = first_message(raw);
                    raw[m + 2] ^= 0x10; // its length, plus 4096
                });
                let r = read_bytes(&file).unwrap();
                same(&r.messages, &b.without(k), &format!("chunk {k}"), &r);
                let what = if k == 9 {
                    r.truncation.as_ref().unwrap().reason.clone()
                } else {
                    damage_at(&r, c.start).what.clone()
                };
                assert!(
                    what.contains("a message record at byte")
                        && what.contains("runs past their end"),
                    "{what}"
                );
            }
            // a record that has no place in a chunk
            let file = rewrite_chunk(&b.bytes, b.chunks[k], true, |raw| {
                let m = first_message(raw);
                raw[m] = OP_METADATA;
            });
            let r = read_bytes(&file).unwrap();
            same(&r.messages, &b.without(k), &format!("chunk {k}"), &r);
            assert!(
                r.problems()[0].contains("does not belong in a chunk"),
                "{:?}",
                r.problems()
            );
        }
        // the rewriting itself is faithful: unchanged records read back whole
        let unchanged = rewrite_chunk(&b.bytes, b.chunks[3], true, |_| {});
        let r = read_bytes(&unchanged).unwrap();
        assert_eq!(r.messages, b.all);
        assert!(r.damage.is_empty(), "{:?}", r.problems());
    }

    #[test]
    fn damage_outside_the_chunks_shows_as_the_data_sections_crc() {
        let b = base("datacrc", true);
        // the metadata record written first holds seed = 7; damage its value
        let at = b.bytes.windows(5).position(|w| w == b"seed\x01").unwrap() + 8;
        assert_eq!(b.bytes[at], b'7');
        let r = read_bytes(&b.flipped(&[(at, 0x01)])).unwrap();
        assert_eq!(r.messages, b.all);
        assert_eq!(r.damage.len(), 1, "{:?}", r.problems());
        assert!(
            r.damage[0].what.starts_with("data section (bytes 0 to"),
            "{}",
            r.damage[0]
        );
        assert!(r.damage[0].what.contains("CRC mismatch"), "{}", r.damage[0]);
        // a metadata record whose opcode turned private is skipped, and the CRC says so
        let m = b
            .bytes
            .windows(9)
            .position(|w| w[0] == OP_METADATA && w[1] == 27)
            .unwrap();
        let r = read_bytes(&b.flipped(&[(m, 0x80)])).unwrap();
        assert!(r.metadata.is_empty());
        assert!(
            r.damage[0].what.contains("data section"),
            "{:?}",
            r.problems()
        );
        // a damaged message index between chunks: its length, then its opcode
        let mi = b.chunks[2].end;
        assert_eq!(b.bytes[mi], verify::OP_MESSAGE_INDEX);
        for (at, x) in [(mi + 1, 0x01), (mi, 0x0a), (mi + 3, 0x01)] {
            let r = read_bytes(&b.flipped(&[(at, x)])).unwrap();
            assert_eq!(r.messages, b.all, "{:?}", r.problems());
            assert!(!r.is_intact());
            assert_eq!(r.damage[0].offset, mi as u64, "{:?}", r.problems());
        }
    }

    #[test]
    fn a_damaged_summary_or_footer_is_named_and_the_data_read_without_it() {
        let b = base("summary", true);
        let f = verify::footer(&b.bytes).unwrap();
        let mid = (f.summary_start as usize + f.offset) / 2;
        for (at, expect) in [
            (mid, "summary at byte"),
            (f.offset + 25, "summary at byte"), // the CRC itself
            (f.offset + 10, "footer at byte"),  // the summary start, far outside
            (f.offset + 9, "summary at byte"),  // the summary start, off by one
        ] {
            let x = if at == f.offset + 10 { 0x80 } else { 0x01 };
            let r = read_bytes(&b.flipped(&[(at, x)])).unwrap();
            assert_eq!(r.messages, b.all, "{:?}", r.problems());
            assert!(r.truncation.is_none());
            assert_eq!(r.damage.len(), 1, "{:?}", r.problems());
            assert!(r.damage[0].what.starts_with(expect), "{}", r.damage[0]);
        }
        // the footer's own opcode, the closing magic: the readable part ends at the footer
        for at in [f.offset, b.bytes.len() - 1] {
            let r = read_bytes(&b.flipped(&[(at, 0x01)])).unwrap();
            assert_eq!(r.messages, b.all);
            assert!(r.truncation.is_some(), "{:?}", r.problems());
        }
    }

    #[test]
    fn channels_lost_with_the_first_chunk_come_from_the_summary() {
        // the first chunk holds the schemas and channels
        let finished = base("first-finished", true);
        let c = finished.chunks[0];
        let r = read_bytes(&finished.flipped(&[(c.records + c.compressed / 2, 0x01)])).unwrap();
        assert_eq!(r.messages, finished.without(0), "{:?}", r.problems());
        assert_eq!(
            r.messages_on("/truth").count() + r.messages_on("/cmd").count(),
            r.messages.len()
        );
        assert_eq!(
            r.channels[r.channel("/truth").unwrap()].schema_name,
            "geometry_msgs/msg/PoseStamped"
        );
        assert_eq!(r.damage.len(), 1, "{:?}", r.problems());
        // without a summary, nothing defines them: the messages are dropped, and that said
        let killed = base("first-killed", false);
        let c = killed.chunks[0];
        let r = read_bytes(&killed.flipped(&[(c.records + c.compressed / 2, 0x01)])).unwrap();
        assert!(r.messages.is_empty());
        assert!(r.damage.len() >= 2, "{:?}", r.problems());
        assert!(
            r.damage[1].what.contains("messages on channel")
                && r.damage[1].what.contains("dropped"),
            "{:?}",
            r.problems()
        );
    }

    #[test]
    fn the_acceptance_checks_flip_in_fig4_tm_is_named() {
        // a bit flipped in the middle of the first chunk's records, the damage a flaky disk or
        // copy does
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/fig4-tm.mcap");
        let mut b = std::fs::read(&p).unwrap();
        let all = read_bytes(&b).unwrap();
        let c = chunks_of(&b)[0];
        b[c.records + c.compressed / 2] ^= 0x01;
        let r = read_bytes(&b).unwrap();
        assert!(!r.is_intact());
        let d = damage_at(&r, c.start);
        assert!(
            d.what.contains("CRC mismatch") || d.what.contains("does not decompress"),
            "{d}"
        );
        assert_eq!(r.damage.len(), 1, "{:?}", r.problems());
        assert_eq!(r.chunks, all.chunks - 1);
        // the chunk holds the schemas and channels (and the first messages, if any): every
        // other chunk is whole, on its channels, which the summary defines
        let lost = read_bytes(&b[..c.end]).unwrap().messages.len();
        same(&r.messages, &all.messages[lost..], "fig4-tm", &r);
        assert_eq!(r.channels, all.channels);
    }

    #[test]
    fn recover_keeps_every_chunk_after_a_damaged_one() {
        let d = tmp("recover-damaged");
        let b = base("recover-base", true);
        let c = b.chunks[2];
        let bad = d.join("bad.mcap");
        std::fs::write(&bad, b.flipped(&[(c.records + c.compressed / 2, 0x04)])).unwrap();
        let out = d.join("fixed.mcap");
        let rep = recover(&bad, &out).unwrap();
        assert!(!rep.was_complete);
        assert_eq!(rep.chunks, 9);
        assert_eq!(rep.messages as usize, b.without(2).len());
        assert_eq!(rep.damage.len(), 1);
        assert_eq!(rep.bytes_kept, rep.file_len - rep.damage[0].dropped_bytes);
        let fixed = read_file(&out).unwrap();
        assert!(fixed.is_intact(), "{:?}", fixed.problems());
        let data = |m: &[RecordedMessage]| {
            m.iter()
                .map(|m| (m.log_time, m.data.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(data(&fixed.messages), data(&b.without(2)));
        // a damaged length field loses nothing
        let bad = d.join("len.mcap");
        std::fs::write(&bad, b.flipped(&[(c.start + 3, 0x01)])).unwrap();
        let rep = recover(&bad, &d.join("fixed2.mcap")).unwrap();
        assert!(!rep.was_complete);
        assert_eq!((rep.chunks, rep.messages), (10, 100));
    }

    /// A finished and a killed sample file, made once for the flip tests.
    fn flip_bases() -> &'static (Base, Base) {
        static BASES: std::sync::OnceLock<(Base, Base)> = std::sync::OnceLock::new();
        BASES.get_or_init(|| (base("flips-finished", true), base("flips-killed", false)))
    }

    /// What must hold after the flips `at` of `b`: no panic (the caller got here), a
    /// changed finished file is never intact, and every chunk no flip touched keeps all its
    /// messages, in order (when its channels are still defined: by the first chunk, or by
    /// the summary of a finished file). `Err` says what broke.
    fn check_flips(b: &Base, finished: bool, at: &[(usize, u8)]) -> Result<(), String> {
        let bytes = b.flipped(at);
        let Some(r) = read_bytes(&bytes) else {
            // only damage to the magic bytes makes a file not MCAP
            return if at.iter().any(|&(i, _)| i < MAGIC.len()) {
                Ok(())
            } else {
                Err("not read as MCAP".into())
            };
        };
        if finished && bytes != b.bytes && r.is_intact() {
            return Err("a changed file reads as intact".into());
        }
        let touched = |c: &At| at.iter().any(|&(i, _)| (c.start..c.end).contains(&i));
        let summary = verify::footer(&b.bytes).map(|f| f.summary_start as usize);
        let summary_whole = summary.is_some_and(|s| at.iter().all(|&(i, _)| i < s)) && finished;
        if touched(&b.chunks[0]) && !summary_whole {
            return Ok(());
        }
        let mut read = r.messages.iter();
        for (k, c) in b.chunks.iter().enumerate() {
            if touched(c) {
                continue;
            }
            for m in &b.all[b.msgs[k].clone()] {
                if !read.any(|x| x == m) {
                    return Err(format!(
                        "a message of the untouched chunk {k} (log time {}) is lost: {:?}",
                        m.log_time,
                        r.problems()
                    ));
                }
            }
        }
        Ok(())
    }

    #[test]
    fn every_single_flipped_bit_is_noticed_and_loses_only_what_it_touches() {
        let (finished, killed) = flip_bases();
        for (b, fin) in [(finished, true), (killed, false)] {
            let payload = |i: usize| {
                b.chunks
                    .iter()
                    .any(|c| (c.records..c.records + c.compressed).contains(&i))
            };
            for i in 0..b.bytes.len() {
                // the high bit too where it makes a length huge or an opcode private
                let high: &[u8] = if payload(i) { &[] } else { &[0x80] };
                for &x in [0x01].iter().chain(high) {
                    if let Err(e) = check_flips(b, fin, &[(i, x)]) {
                        panic!("finished {fin}, byte {i} ^ {x:#04x}: {e}");
                    }
                }
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(400))]
        /// Flipping several bytes anywhere never panics the reader, a changed file never reads
        /// as intact, and every chunk no flip touched keeps its messages.
        #[test]
        fn flipped_bytes_are_noticed_and_lose_only_what_they_touch(
            finished in proptest::prelude::any::<bool>(),
            flips in proptest::collection::vec((0usize..1 << 20, 1u8..=255), 1..6),
        ) {
            let (f, k) = flip_bases();
            let b = if finished { f } else { k };
            let at: Vec<(usize, u8)> = flips.iter().map(|&(i, x)| (i % b.bytes.len(), x)).collect();
            if let Err(e) = check_flips(b, finished, &at) {
                proptest::prop_assert!(false, "flips {:?}: {}", at, e);
            }
        }
    }
}
