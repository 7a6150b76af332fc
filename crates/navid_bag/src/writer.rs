//! Writing MCAP logs the way rosbag2 does: profile `ros2`, `ros2msg` schemas with full
//! definitions, `cdr` messages, `offered_qos_profiles` channel metadata, the `rosbag2` metadata
//! record, chunked (zstd by default, lz4 or none), with summary, statistics and message indexes.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use navid_msgs::RosMessage;
use serde::Serialize;

use crate::qos::{self, OfferedQos};
use crate::BagError;

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    #[default]
    Zstd,
    Lz4,
    None,
}

impl FromStr for Compression {
    type Err = BagError;
    fn from_str(s: &str) -> Result<Self, BagError> {
        match s {
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            "none" | "" => Ok(Self::None),
            other => Err(BagError::Options(format!("compression '{other}' is not zstd, lz4 or none"))),
        }
    }
}

#[derive(Debug, Clone)]
pub struct WriterOptions {
    pub compression: Compression,
    /// Uncompressed bytes per chunk (rosbag2's default is 768 KiB; larger suits images).
    pub chunk_size: u64,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions { compression: Compression::Zstd, chunk_size: 4 * 1024 * 1024 }
    }
}

/// What a finished bag holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteSummary {
    pub path: PathBuf,
    pub message_count: u64,
    pub topics: Vec<(String, u64)>,
}

struct ChannelEntry {
    topic: String,
    type_name: String,
    qos_yaml: String,
    sequence: u32,
    count: u64,
}

/// An MCAP log being written. Call [`BagWriter::finish`]: a writer dropped without it leaves a
/// file with no summary, which the reader still reads up to its last complete chunk.
pub struct BagWriter {
    mcap: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    schemas: HashMap<String, u16>,
    channels: BTreeMap<u16, ChannelEntry>,
    start_ns: Option<u64>,
    end_ns: u64,
}

/// The library string in the MCAP header.
const LIBRARY: &str = concat!("navid_bag ", env!("CARGO_PKG_VERSION"));

impl BagWriter {
    pub fn create(path: impl AsRef<Path>, options: &WriterOptions) -> Result<Self, BagError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|e| BagError::io(&path, e))?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(LIBRARY)
            .compression(compression)
            .chunk_size(Some(options.chunk_size))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(|e| BagError::mcap(&path, e))?;
        Ok(BagWriter { mcap, path, schemas: HashMap::new(), channels: BTreeMap::new(), start_ns: None, end_ns: 0 })
    }

    /// Add a topic of any type. `definition` is the `ros2msg` schema text (empty when unknown);
    /// `qos` the offered profiles to store (rosbag2's `offered_qos_profiles`).
    pub fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        qos: &[OfferedQos],
    ) -> Result<u16, BagError> {
        let qos_yaml = qos::to_yaml(qos);
        self.add_channel_with_qos_yaml(topic, type_name, definition, &qos_yaml)
    }

    /// Like [`BagWriter::add_channel`] with the QoS metadata as rosbag2 YAML text (copied from
    /// another bag, say).
    pub fn add_channel_with_qos_yaml(
        &mut self,
        topic: &str,
        type_name: &str,
        definition: &str,
        qos_yaml: &str,
    ) -> Result<u16, BagError> {
        let schema_id = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let id = self
                    .mcap
                    .add_schema(type_name, "ros2msg", definition.as_bytes())
                    .map_err(|e| BagError::mcap(&self.path, e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        metadata.insert("offered_qos_profiles".to_string(), qos_yaml.to_string());
        let id =
            self.mcap.add_channel(schema_id, topic, "cdr", &metadata).map_err(|e| BagError::mcap(&self.path, e))?;
        self.channels.insert(
            id,
            ChannelEntry {
                topic: topic.to_string(),
                type_name: type_name.to_string(),
                qos_yaml: qos_yaml.to_string(),
                sequence: 0,
                count: 0,
            },
        );
        Ok(id)
    }

    /// Add a topic of a navid_msgs type (its full definition is written as the schema).
    pub fn add_channel_for<T: RosMessage>(&mut self, topic: &str, qos: &[OfferedQos]) -> Result<u16, BagError> {
        let definition = T::full_definition().map_err(|e| BagError::Options(e.to_string()))?;
        self.add_channel(topic, &T::ros_name(), &definition, qos)
    }

    /// Write a message already serialised as CDR (with its 4-byte encapsulation header).
    pub fn write_raw(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        let entry = self.channels.get_mut(&channel).ok_or(BagError::UnknownChannel(channel))?;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: entry.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        entry.sequence = entry.sequence.wrapping_add(1);
        entry.count += 1;
        self.start_ns = Some(self.start_ns.map_or(log_time_ns, |s| s.min(log_time_ns)));
        self.end_ns = self.end_ns.max(log_time_ns);
        self.mcap.write_to_known_channel(&header, cdr).map_err(|e| BagError::mcap(&self.path, e))
    }

    /// Serialise and write a message.
    pub fn write<T: Serialize>(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let cdr = navid_msgs::cdr::to_cdr(msg).map_err(|e| BagError::Options(e.to_string()))?;
        self.write_raw(channel, log_time_ns, publish_time_ns, &cdr)
    }

    /// An MCAP metadata record (episode descriptions, for example).
    pub fn write_metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<(), BagError> {
        let record = mcap::records::Metadata { name: name.to_string(), metadata: entries };
        self.mcap.write_metadata(&record).map_err(|e| BagError::mcap(&self.path, e))
    }

    /// Close the current chunk and push everything to the file, so that a process killed after
    /// this loses nothing written before it.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.mcap.flush().map_err(|e| BagError::mcap(&self.path, e))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn message_count(&self) -> u64 {
        self.channels.values().map(|c| c.count).sum()
    }

    /// Write the `rosbag2` metadata record, the summary and the footer.
    pub fn finish(mut self) -> Result<WriteSummary, BagError> {
        let metadata = self.rosbag2_metadata();
        let mut entries = BTreeMap::new();
        entries.insert("serialized_metadata".to_string(), metadata);
        self.write_metadata("rosbag2", entries)?;
        self.mcap.finish().map_err(|e| BagError::mcap(&self.path, e))?;
        let topics = self.channels.values().map(|c| (c.topic.clone(), c.count)).collect();
        Ok(WriteSummary {
            path: self.path.clone(),
            message_count: self.channels.values().map(|c| c.count).sum(),
            topics,
        })
    }

    /// rosbag2's `BagMetadata` (version 8) as YAML, as its MCAP storage plugin stores it.
    fn rosbag2_metadata(&self) -> String {
        #[derive(Serialize)]
        struct Nanos {
            nanoseconds: u64,
        }
        #[derive(Serialize)]
        struct Since {
            nanoseconds_since_epoch: u64,
        }
        #[derive(Serialize)]
        struct TopicMetadata<'a> {
            name: &'a str,
            #[serde(rename = "type")]
            type_name: &'a str,
            serialization_format: &'static str,
            offered_qos_profiles: &'a str,
            type_description_hash: &'static str,
        }
        #[derive(Serialize)]
        struct TopicCount<'a> {
            topic_metadata: TopicMetadata<'a>,
            message_count: u64,
        }
        #[derive(Serialize)]
        struct FileInfo {
            path: String,
            starting_time: Since,
            duration: Nanos,
            message_count: u64,
        }
        #[derive(Serialize)]
        struct BagMetadata<'a> {
            version: u32,
            storage_identifier: &'static str,
            duration: Nanos,
            starting_time: Since,
            message_count: u64,
            topics_with_message_count: Vec<TopicCount<'a>>,
            compression_format: &'static str,
            compression_mode: &'static str,
            relative_file_paths: Vec<String>,
            files: Vec<FileInfo>,
        }
        let start = self.start_ns.unwrap_or(0);
        let duration = self.end_ns.saturating_sub(start);
        let count: u64 = self.channels.values().map(|c| c.count).sum();
        let file_name = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let meta = BagMetadata {
            version: 8,
            storage_identifier: "mcap",
            duration: Nanos { nanoseconds: duration },
            starting_time: Since { nanoseconds_since_epoch: start },
            message_count: count,
            topics_with_message_count: self
                .channels
                .values()
                .map(|c| TopicCount {
                    topic_metadata: TopicMetadata {
                        name: &c.topic,
                        type_name: &c.type_name,
                        serialization_format: "cdr",
                        offered_qos_profiles: &c.qos_yaml,
                        type_description_hash: "",
                    },
                    message_count: c.count,
                })
                .collect(),
            compression_format: "",
            compression_mode: "",
            relative_file_paths: vec![file_name.clone()],
            files: vec![FileInfo {
                path: file_name,
                starting_time: Since { nanoseconds_since_epoch: start },
                duration: Nanos { nanoseconds: duration },
                message_count: count,
            }],
        };
        serde_yaml::to_string(&meta).unwrap_or_default()
    }
}
