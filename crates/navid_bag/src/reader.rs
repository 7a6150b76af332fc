//! Reading MCAP logs, whatever wrote them and whatever happened to them.
//!
//! The reader walks the file record by record itself (MCAP framing is an opcode and a length),
//! so it reads indexed and unindexed, chunked and unchunked files alike, and damage stays local:
//! a chunk that fails its CRC or does not decompress is skipped by its length and reported,
//! a truncated file yields every complete record before the cut, and a file without summary is
//! read like any other. Each problem becomes a [`Damage`] with the file offset and what is wrong.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{op, Record};

use crate::qos::{self, OfferedQos};
use crate::BagError;

pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest chunk the reader decompresses (rosbag2 writes 768 KiB; navid 4 MiB by default).
const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// zstd and lz4 rarely pass 1:1000 even on constant data; a larger claim is a corrupt header.
const MAX_COMPRESSION_RATIO: u64 = 1024;
const MIN_CHUNK_LIMIT: u64 = 16 << 20;

/// Where a file is damaged and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    pub offset: u64,
    pub what: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "offset {}: {}", self.offset, self.what)
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    pub id: u16,
    /// The message type, e.g. `sensor_msgs/msg/Image`.
    pub name: String,
    /// `ros2msg` for rosbag2 files.
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema: Option<Arc<SchemaInfo>>,
}

impl ChannelInfo {
    /// The message type name (`pkg/msg/Name`), empty without a schema.
    pub fn type_name(&self) -> &str {
        self.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("")
    }

    /// The schema text (the full `ros2msg` definition for rosbag2 files).
    pub fn definition(&self) -> String {
        self.schema.as_ref().map(|s| String::from_utf8_lossy(&s.data).into_owned()).unwrap_or_default()
    }

    /// rosbag2's `offered_qos_profiles`, if the channel has them.
    pub fn qos_yaml(&self) -> Option<&str> {
        self.metadata.get("offered_qos_profiles").map(String::as_str)
    }

    /// The offered QoS profiles (empty when absent).
    pub fn offered_qos(&self) -> Result<Vec<OfferedQos>, BagError> {
        self.qos_yaml().map(qos::from_yaml).unwrap_or(Ok(Vec::new()))
    }
}

/// A message as it is stored: CDR bytes with the encapsulation header, for rosbag2 files.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
    /// File offset of the record (of its chunk, for chunked files).
    pub offset: u64,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnedMessage {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

impl OwnedMessage {
    /// A borrowed view of this message, as found at file offset `offset`.
    pub fn view(&self, offset: u64) -> MessageRef<'_> {
        MessageRef {
            channel_id: self.channel_id,
            sequence: self.sequence,
            log_time: self.log_time,
            publish_time: self.publish_time,
            data: &self.data,
            offset,
        }
    }
}

impl From<&MessageRef<'_>> for OwnedMessage {
    fn from(m: &MessageRef<'_>) -> Self {
        OwnedMessage {
            channel_id: m.channel_id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.to_vec(),
        }
    }
}

/// Everything a scan learned besides the messages.
#[derive(Debug, Clone, Default)]
pub struct ScanReport {
    pub profile: String,
    pub library: String,
    pub channels: BTreeMap<u16, Arc<ChannelInfo>>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    pub damage: Vec<Damage>,
    /// Chunk compressions seen ("" for uncompressed chunks).
    pub compressions: BTreeSet<String>,
    pub chunks: u64,
    pub messages: u64,
    pub has_footer: bool,
    pub has_summary: bool,
    /// Message count per channel as the file's Statistics record claims it.
    pub claimed_counts: Option<BTreeMap<u16, u64>>,
    pub chunk_indexes: Vec<mcap::records::ChunkIndex>,
    /// Offset of each chunk record actually found, with its lengths.
    pub chunk_offsets: BTreeMap<u64, u64>,
    /// Data-section CRC stored in DataEnd (0: not computed) and the offset of DataEnd.
    pub data_end: Option<(u64, u32)>,
    pub file_size: u64,
}

/// An MCAP file opened for reading (memory-mapped).
pub struct Bag {
    path: PathBuf,
    map: memmap2::Mmap,
}

fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

impl Bag {
    pub fn open(path: impl AsRef<Path>) -> Result<Bag, BagError> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|e| BagError::io(&path, e))?;
        // SAFETY: the map is read-only; a file truncated by another process while mapped would
        // fault, which is the accepted risk of every mmap-based reader (the mcap crate's too).
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| BagError::io(&path, e))?;
        if map.len() < MAGIC.len() || &map[..MAGIC.len()] != MAGIC {
            return Err(BagError::NotMcap(path));
        }
        Ok(Bag { path, map })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    /// Walk the whole file, calling `on_message` for every intact message in file order.
    pub fn scan(&self, mut on_message: impl FnMut(&ChannelInfo, &MessageRef<'_>)) -> ScanReport {
        let mut scan = Scanner {
            report: ScanReport { file_size: self.map.len() as u64, ..Default::default() },
            ..Default::default()
        };
        scan.walk(&self.map, &mut on_message);
        scan.finish(&mut on_message);
        scan.report
    }

    /// Every intact message with its channel, ordered by log time (stable for equal times).
    pub fn read_messages(&self) -> (ScanReport, Vec<OwnedMessage>) {
        let mut messages = Vec::new();
        let report = self.scan(|_, m| messages.push(OwnedMessage::from(m)));
        messages.sort_by_key(|m| m.log_time);
        (report, messages)
    }
}

/// Walk MCAP bytes (magic included), calling `on_message` for every intact message in file
/// order. Never panics, whatever the bytes; bytes without the magic yield one [`Damage`].
pub fn scan_bytes(buf: &[u8], mut on_message: impl FnMut(&ChannelInfo, &MessageRef<'_>)) -> ScanReport {
    let mut scan =
        Scanner { report: ScanReport { file_size: buf.len() as u64, ..Default::default() }, ..Default::default() };
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        scan.damage(0, "not an MCAP file (bad magic bytes)".into());
        return scan.report;
    }
    scan.walk(buf, &mut on_message);
    scan.finish(&mut on_message);
    scan.report
}

#[derive(Default)]
struct Scanner {
    report: ScanReport,
    schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    /// Channels whose schema had not been seen yet when they arrived.
    pending_channels: Vec<mcap::records::Channel>,
    /// Messages whose channel had not been seen yet (resolved from the summary at the end).
    orphans: Vec<(OwnedMessage, u64)>,
}

/// Records of a chunk, owned, so that a chunk is delivered only once it is known to be intact.
enum ChunkItem {
    Schema(SchemaInfo),
    Channel(mcap::records::Channel),
    Message(OwnedMessage),
}

impl Scanner {
    fn damage(&mut self, offset: u64, what: String) {
        self.report.damage.push(Damage { offset, what });
    }

    fn walk(&mut self, buf: &[u8], on_message: &mut dyn FnMut(&ChannelInfo, &MessageRef<'_>)) {
        let mut pos = MAGIC.len();
        let mut in_summary = false;
        // Where the summary section and its offset records really start (0: none), to hold the
        // footer's pointers against.
        let mut summary_start = 0u64;
        let mut summary_offset_start = 0u64;
        loop {
            if pos == buf.len() {
                if !self.report.has_footer {
                    self.damage(pos as u64, "file ends without a footer: truncated, or its writer was stopped".into());
                }
                return;
            }
            let (opcode, body, next) = match frame(buf, pos) {
                Ok(record) => record,
                Err(Cut::Header { have }) => {
                    self.damage(pos as u64, format!("file ends inside a record header ({have} of 9 bytes): truncated"));
                    return;
                }
                Err(Cut::Body { opcode, len, available }) => {
                    self.damage(
                        pos as u64,
                        format!(
                            "{} record of {len} bytes runs past the end of the file ({available} bytes left): truncated",
                            record_name(opcode)
                        ),
                    );
                    return;
                }
            };
            if opcode == op::DATA_END {
                in_summary = true;
            }
            if in_summary && opcode != op::DATA_END && opcode != op::FOOTER {
                self.report.has_summary = true;
                if summary_start == 0 {
                    summary_start = pos as u64;
                }
                if opcode == op::SUMMARY_OFFSET && summary_offset_start == 0 {
                    summary_offset_start = pos as u64;
                }
            }
            if opcode == op::FOOTER {
                self.check_footer(pos as u64, body, summary_start, summary_offset_start);
            }
            self.record(pos as u64, opcode, body, on_message);
            pos = next;
            if opcode == op::FOOTER {
                if buf.len() - pos != MAGIC.len() || &buf[pos..] != MAGIC {
                    self.damage(pos as u64, "footer is not followed by the closing magic bytes".into());
                }
                return;
            }
        }
    }

    /// The footer's summary and summary-offset pointers must name where those sections really
    /// start (0 when there is none): a reader that seeks by them would otherwise read garbage or
    /// miss the summary.
    fn check_footer(&mut self, offset: u64, body: &[u8], summary_start: u64, summary_offset_start: u64) {
        let Ok(Record::Footer(footer)) = mcap::read::parse_record(op::FOOTER, body) else {
            return; // reported by `record`
        };
        for (what, claimed, actual) in [
            ("summary section", footer.summary_start, summary_start),
            ("summary offset section", footer.summary_offset_start, summary_offset_start),
        ] {
            if claimed != actual {
                let really = if actual == 0 { "there is none".to_string() } else { format!("it starts at {actual}") };
                self.damage(offset, format!("footer says the {what} starts at {claimed}, but {really}"));
            }
        }
    }

    fn record(
        &mut self,
        offset: u64,
        opcode: u8,
        body: &[u8],
        on_message: &mut dyn FnMut(&ChannelInfo, &MessageRef<'_>),
    ) {
        let record = match mcap::read::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => return self.damage(offset, format!("{} record does not parse: {e}", record_name(opcode))),
        };
        match record {
            Record::Header(h) => {
                self.report.profile = h.profile;
                self.report.library = h.library;
            }
            Record::Footer(_) => self.report.has_footer = true,
            Record::Schema { header, data } => self.add_schema(
                offset,
                SchemaInfo { id: header.id, name: header.name, encoding: header.encoding, data: data.into_owned() },
            ),
            Record::Channel(ch) => self.add_channel(offset, ch),
            Record::Message { header, data } => {
                let m = MessageRef {
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: &data,
                    offset,
                };
                self.deliver(&m, on_message);
            }
            Record::Chunk { header, data } => self.chunk(offset, header, &data, on_message),
            Record::Metadata(m) => self.report.metadata.push((m.name, m.metadata)),
            Record::Statistics(s) => self.report.claimed_counts = Some(s.channel_message_counts.into_iter().collect()),
            Record::ChunkIndex(ci) => self.report.chunk_indexes.push(ci),
            Record::DataEnd(d) => self.report.data_end = Some((offset, d.data_section_crc)),
            _ => {}
        }
    }

    fn chunk(
        &mut self,
        offset: u64,
        header: mcap::records::ChunkHeader,
        data: &[u8],
        on_message: &mut dyn FnMut(&ChannelInfo, &MessageRef<'_>),
    ) {
        self.report.chunks += 1;
        self.report.compressions.insert(header.compression.clone());
        self.report.chunk_offsets.insert(offset, header.compressed_size);
        let compression =
            if header.compression.is_empty() { "uncompressed".to_string() } else { header.compression.clone() };
        // The decompressor allocates what the header claims: check the claim before trusting it.
        let limit = if header.compression.is_empty() {
            header.compressed_size
        } else {
            MAX_CHUNK_BYTES.min(header.compressed_size.saturating_mul(MAX_COMPRESSION_RATIO).max(MIN_CHUNK_LIMIT))
        };
        if header.uncompressed_size > limit {
            return self.damage(
                offset,
                format!(
                    "{compression} chunk skipped: it claims {} uncompressed bytes from {} stored (limit {limit})",
                    header.uncompressed_size, header.compressed_size
                ),
            );
        }
        let records = match decompress(&header, data) {
            Ok(bytes) => bytes,
            Err(e) => return self.damage(offset, format!("{compression} chunk skipped: {e}")),
        };
        if header.uncompressed_crc != 0 {
            let computed = crc32fast::hash(&records);
            if computed != header.uncompressed_crc {
                // Which record is wrong is unknown: none of this chunk can be trusted.
                return self.damage(
                    offset,
                    format!(
                        "{compression} chunk skipped: CRC mismatch (stored {:08x}, computed {computed:08x})",
                        header.uncompressed_crc
                    ),
                );
            }
        }
        let mut items = Vec::new();
        let mut pos = 0usize;
        while pos < records.len() {
            let Ok((opcode, body, next)) = frame(&records, pos) else {
                self.damage(offset, format!("{compression} chunk damaged after {} messages, the rest skipped: a record at {pos} runs past the chunk's end", count_messages(&items)));
                break;
            };
            pos = next;
            match mcap::read::parse_record(opcode, body) {
                Ok(Record::Schema { header, data }) => items.push(ChunkItem::Schema(SchemaInfo {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                })),
                Ok(Record::Channel(ch)) => items.push(ChunkItem::Channel(ch)),
                Ok(Record::Message { header, data }) => items.push(ChunkItem::Message(OwnedMessage {
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                })),
                Ok(_) => {}
                Err(e) => {
                    self.damage(
                        offset,
                        format!("{compression} chunk: a {} record does not parse ({e}); skipped", record_name(opcode)),
                    );
                }
            }
        }
        for item in items {
            match item {
                ChunkItem::Schema(s) => self.add_schema(offset, s),
                ChunkItem::Channel(c) => self.add_channel(offset, c),
                ChunkItem::Message(m) => self.deliver(&m.view(offset), on_message),
            }
        }
    }

    fn add_schema(&mut self, offset: u64, schema: SchemaInfo) {
        if let Some(known) = self.schemas.get(&schema.id) {
            if **known != schema {
                self.damage(
                    offset,
                    format!(
                        "schema {} ({}) conflicts with an earlier schema of that id; the first is kept",
                        schema.id, schema.name
                    ),
                );
            }
            return;
        }
        if schema.encoding == "ros2msg" && !schema.data.is_empty() {
            // A broken schema is reported; its messages stay readable as raw CDR.
            match std::str::from_utf8(&schema.data) {
                Err(_) => self.damage(offset, format!("schema {} ({}) is not UTF-8 text", schema.id, schema.name)),
                Ok(text) => {
                    if let Err(e) = crate::schema::check_ros2msg(text) {
                        self.damage(offset, format!("schema {} ({}) does not parse: {e}", schema.id, schema.name));
                    }
                }
            }
        }
        self.schemas.insert(schema.id, Arc::new(schema));
        // Channels that arrived before their schema.
        let pending = std::mem::take(&mut self.pending_channels);
        for ch in pending {
            self.add_channel(offset, ch);
        }
    }

    fn add_channel(&mut self, offset: u64, ch: mcap::records::Channel) {
        let schema = match ch.schema_id {
            0 => None,
            id => match self.schemas.get(&id) {
                Some(s) => Some(Arc::clone(s)),
                None => {
                    self.pending_channels.push(ch);
                    return;
                }
            },
        };
        let info = ChannelInfo {
            id: ch.id,
            topic: ch.topic,
            message_encoding: ch.message_encoding,
            metadata: ch.metadata,
            schema,
        };
        match self.report.channels.get(&info.id) {
            Some(known) if **known != info => self.damage(
                offset,
                format!(
                    "channel {} ({}) conflicts with an earlier channel of that id; the first is kept",
                    info.id, info.topic
                ),
            ),
            Some(_) => {}
            None => {
                self.report.channels.insert(info.id, Arc::new(info));
            }
        }
    }

    fn deliver(&mut self, m: &MessageRef<'_>, on_message: &mut dyn FnMut(&ChannelInfo, &MessageRef<'_>)) {
        match self.report.channels.get(&m.channel_id) {
            Some(ch) => {
                let ch = Arc::clone(ch);
                self.report.messages += 1;
                on_message(&ch, m);
            }
            None => self.orphans.push((OwnedMessage::from(m), m.offset)),
        }
    }

    /// Resolve messages that came before their channel (a summary may define it later).
    fn finish(&mut self, on_message: &mut dyn FnMut(&ChannelInfo, &MessageRef<'_>)) {
        for ch in std::mem::take(&mut self.pending_channels) {
            self.damage(
                0,
                format!(
                    "channel {} ({}) refers to schema {} which the file does not contain; read without schema",
                    ch.id, ch.topic, ch.schema_id
                ),
            );
            let info = ChannelInfo {
                id: ch.id,
                topic: ch.topic,
                message_encoding: ch.message_encoding,
                metadata: ch.metadata,
                schema: None,
            };
            self.report.channels.entry(info.id).or_insert_with(|| Arc::new(info));
        }
        let orphans = std::mem::take(&mut self.orphans);
        let mut lost: BTreeMap<u16, (u64, u64)> = BTreeMap::new();
        for (m, offset) in orphans {
            match self.report.channels.get(&m.channel_id).cloned() {
                Some(ch) => {
                    self.report.messages += 1;
                    on_message(&ch, &m.view(offset));
                }
                None => {
                    let e = lost.entry(m.channel_id).or_insert((offset, 0));
                    e.1 += 1;
                }
            }
        }
        for (channel, (offset, count)) in lost {
            self.damage(
                offset,
                format!("{count} messages of channel {channel} skipped: the file does not define that channel"),
            );
        }
    }
}

/// Why the record at some offset is incomplete.
enum Cut {
    /// Fewer than the 9 bytes of opcode and length remain.
    Header { have: usize },
    /// The length claims more bytes than remain.
    Body { opcode: u8, len: u64, available: u64 },
}

/// The record at `pos` (MCAP framing: opcode, u64 length, body): opcode, body, and the offset
/// after it.
fn frame(buf: &[u8], pos: usize) -> Result<(u8, &[u8], usize), Cut> {
    let rest = buf.get(pos..).unwrap_or(&[]);
    if rest.len() < 9 {
        return Err(Cut::Header { have: rest.len() });
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&rest[1..9]);
    let len = u64::from_le_bytes(len);
    let available = (rest.len() - 9) as u64;
    if len > available {
        return Err(Cut::Body { opcode: rest[0], len, available });
    }
    let end = pos + 9 + len as usize;
    Ok((rest[0], &buf[pos + 9..end], end))
}

/// The records of a chunk, decompressed into a buffer of exactly the claimed size.
fn decompress(header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    let size = usize::try_from(header.uncompressed_size).map_err(|_| "uncompressed size too large".to_string())?;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"))?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            let mut decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
            std::io::Read::read_to_end(&mut std::io::Read::take(&mut decoder, size as u64 + 1), &mut out)
                .map_err(|e| format!("lz4: {e}"))?;
            out
        }
        other => return Err(format!("unknown compression '{other}'")),
    };
    if out.len() != size {
        return Err(format!("decompressed to {} bytes, the header says {size}", out.len()));
    }
    Ok(out)
}

fn count_messages(items: &[ChunkItem]) -> usize {
    items.iter().filter(|i| matches!(i, ChunkItem::Message(_))).count()
}
