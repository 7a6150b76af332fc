//! The logic of `record_node`: which topics to record, the stamps to store, and the files —
//! split by size or duration, flushed periodically so that a hard kill loses at most one
//! flush period, finished properly on shutdown.

use std::path::{Path, PathBuf};

use navid_bag::{BagError, BagWriter, Compression, OfferedQos, WriterOptions};
use navid_ros::params::{require_period, require_within};
use navid_ros::qos::SubscriptionQos;
use navid_ros::raw::RawPayload;
use navid_ros::{require, NodeParameters, ParamError};
use serde::{Deserialize, Serialize};

/// How the recorder subscribes to a topic.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum RecordQos {
    /// Reliable when every publisher of the topic is reliable, else best effort (as rosbag2).
    #[default]
    Auto,
    Reliable,
    BestEffort,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RecordParams {
    /// First output file; later splits are `<stem>_1.mcap`, `<stem>_2.mcap`, ...
    pub output: String,
    /// Topics to record; empty records every topic discovered.
    pub topics: Vec<String>,
    /// Only topics of these types (`pkg/msg/Name`); empty: any type.
    pub types: Vec<String>,
    pub exclude_topics: Vec<String>,
    /// zstd, lz4 or none.
    pub compression: String,
    pub chunk_size_kib: i64,
    /// Start a new file after this many MiB of messages (0: never).
    pub split_size_mib: f64,
    /// Start a new file after this many seconds of log time (0: never).
    pub split_duration_s: f64,
    /// Close the open chunk and flush at this period, bounding what a hard kill loses.
    pub flush_period_s: f64,
    pub discovery_period_s: f64,
    pub qos: RecordQos,
    pub qos_depth: i64,
}

impl Default for RecordParams {
    fn default() -> Self {
        RecordParams {
            output: "navid_record.mcap".into(),
            topics: Vec::new(),
            types: Vec::new(),
            exclude_topics: Vec::new(),
            compression: "zstd".into(),
            chunk_size_kib: 4096,
            split_size_mib: 0.0,
            split_duration_s: 0.0,
            flush_period_s: 1.0,
            discovery_period_s: 0.5,
            qos: RecordQos::Auto,
            qos_depth: 1000,
        }
    }
}

impl NodeParameters for RecordParams {
    fn validate(&self) -> Result<(), ParamError> {
        require(!self.output.is_empty(), "output", &self.output, "must name an .mcap file")?;
        require(
            self.compression.parse::<Compression>().is_ok(),
            "compression",
            &self.compression,
            "must be zstd, lz4 or none",
        )?;
        require(
            (64..=1_048_576).contains(&self.chunk_size_kib),
            "chunk_size_kib",
            self.chunk_size_kib,
            "must be in 64..=1048576",
        )?;
        require_within("split_size_mib", self.split_size_mib, 0.0, 1e7)?;
        require_within("split_duration_s", self.split_duration_s, 0.0, 1e7)?;
        require_period("flush_period_s", self.flush_period_s)?;
        require_period("discovery_period_s", self.discovery_period_s)?;
        require((1..=100_000).contains(&self.qos_depth), "qos_depth", self.qos_depth, "must be in 1..=100000")
    }
}

impl RecordParams {
    pub fn accepts(&self, topic: &str, ros_type: &str) -> bool {
        (self.topics.is_empty() || self.topics.iter().any(|t| t == topic))
            && (self.types.is_empty() || self.types.iter().any(|t| t == ros_type))
            && !self.exclude_topics.iter().any(|t| t == topic)
    }

    /// The subscription QoS for a topic whose publishers are (all) reliable or not, keeping the
    /// last `qos_depth` samples (a burst longer than that, faster than the recorder drains its
    /// reader, overwrites the oldest: raise `qos_depth` for bursty replays).
    pub fn subscription_qos(&self, all_publishers_reliable: bool) -> navid_ros::QosProfile {
        let reliable = match self.qos {
            RecordQos::Auto => all_publishers_reliable,
            RecordQos::Reliable => true,
            RecordQos::BestEffort => false,
        };
        let choice = if reliable { SubscriptionQos::Reliable } else { SubscriptionQos::SensorData };
        choice.profile(self.qos_depth as usize)
    }
}

/// The header stamp of a message, for types navid_msgs knows to start with a std_msgs/Header
/// (its first 8 body bytes are the stamp); `None` otherwise.
pub fn header_stamp_ns(ros_type: &str, payload: &RawPayload) -> Option<u64> {
    let definition = navid_msgs::known_definition(ros_type)?;
    let first_field =
        definition.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#') && !l.contains('='))?;
    if !first_field.starts_with("std_msgs/Header ") || payload.body.len() < 8 {
        return None;
    }
    let b = &payload.body;
    let (sec, nanosec) = if payload.big_endian {
        (i32::from_be_bytes([b[0], b[1], b[2], b[3]]), u32::from_be_bytes([b[4], b[5], b[6], b[7]]))
    } else {
        (i32::from_le_bytes([b[0], b[1], b[2], b[3]]), u32::from_le_bytes([b[4], b[5], b[6], b[7]]))
    };
    u64::try_from(sec as i64 * 1_000_000_000 + nanosec as i64).ok()
}

/// The n-th file of a split recording: the given path, then `<stem>_<n>.<ext>`.
pub fn split_path(first: &Path, index: usize) -> PathBuf {
    if index == 0 {
        return first.to_path_buf();
    }
    let stem = first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "navid_record".into());
    let ext = first.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_else(|| "mcap".into());
    first.with_file_name(format!("{stem}_{index}.{ext}"))
}

struct RecordedTopic {
    topic: String,
    ros_type: String,
    definition: String,
    qos: Vec<OfferedQos>,
    channel: Option<u16>,
}

/// Files written so far and messages in them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordSummary {
    pub files: Vec<PathBuf>,
    pub messages: u64,
}

/// The first output file could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("opening the output (parameter 'output' = '{path}'): {source}")]
pub struct OutputError {
    pub path: String,
    pub source: BagError,
}

/// The recording state machine: topics, the open file, splitting.
pub struct Recorder {
    params: RecordParams,
    options: WriterOptions,
    topics: Vec<RecordedTopic>,
    writer: Option<BagWriter>,
    files: Vec<PathBuf>,
    bytes_in_file: u64,
    file_start_ns: Option<u64>,
    messages: u64,
}

impl Recorder {
    pub fn new(params: RecordParams) -> Result<Self, OutputError> {
        let path = params.output.clone();
        Self::open(params).map_err(|source| OutputError { path, source })
    }

    fn open(params: RecordParams) -> Result<Self, BagError> {
        let options =
            WriterOptions { compression: params.compression.parse()?, chunk_size: params.chunk_size_kib as u64 * 1024 };
        let mut recorder = Recorder {
            params,
            options,
            topics: Vec::new(),
            writer: None,
            files: Vec::new(),
            bytes_in_file: 0,
            file_start_ns: None,
            messages: 0,
        };
        recorder.open_next()?;
        Ok(recorder)
    }

    fn open_next(&mut self) -> Result<(), BagError> {
        if let Some(w) = self.writer.take() {
            w.finish()?;
        }
        let path = split_path(Path::new(&self.params.output), self.files.len());
        // Like `ros2 bag record`: the output's folder is made when it does not exist yet.
        if let Some(folder) = path.parent().filter(|f| !f.as_os_str().is_empty()) {
            std::fs::create_dir_all(folder).map_err(|source| BagError::Io { path: folder.to_path_buf(), source })?;
        }
        self.writer = Some(BagWriter::create(&path, &self.options)?);
        self.files.push(path);
        self.bytes_in_file = 0;
        self.file_start_ns = None;
        for t in &mut self.topics {
            t.channel = None;
        }
        Ok(())
    }

    /// Register a topic; returns its index for [`Recorder::write`]. Known types are stored with
    /// their full definition, others with an empty schema text.
    pub fn add_topic(&mut self, topic: &str, ros_type: &str, qos: Vec<OfferedQos>) -> usize {
        let definition = navid_msgs::definition::full_definition(ros_type).unwrap_or_default();
        self.topics.push(RecordedTopic {
            topic: topic.into(),
            ros_type: ros_type.into(),
            definition,
            qos,
            channel: None,
        });
        self.topics.len() - 1
    }

    /// Store one received message. `receive_ns` is the log time; the publish time is the header
    /// stamp when the type has one, else the receive time.
    pub fn write(&mut self, topic: usize, receive_ns: u64, payload: &RawPayload) -> Result<(), BagError> {
        let split_by_size = self.params.split_size_mib > 0.0
            && self.bytes_in_file as f64 >= self.params.split_size_mib * 1024.0 * 1024.0;
        let split_by_time = self.params.split_duration_s > 0.0
            && self
                .file_start_ns
                .is_some_and(|s| receive_ns.saturating_sub(s) as f64 >= self.params.split_duration_s * 1e9);
        if split_by_size || split_by_time {
            self.open_next()?;
        }
        let writer = self.writer.as_mut().expect("a file is always open");
        let t = &mut self.topics[topic];
        let channel = match t.channel {
            Some(c) => c,
            None => {
                let c = writer.add_channel(&t.topic, &t.ros_type, &t.definition, &t.qos)?;
                t.channel = Some(c);
                c
            }
        };
        let publish_ns = header_stamp_ns(&t.ros_type, payload).unwrap_or(receive_ns);
        writer.write_raw(channel, receive_ns, publish_ns, &payload.to_cdr())?;
        self.bytes_in_file += payload.body.len() as u64;
        self.file_start_ns.get_or_insert(receive_ns);
        self.messages += 1;
        Ok(())
    }

    pub fn flush(&mut self) -> Result<(), BagError> {
        match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }

    pub fn messages(&self) -> u64 {
        self.messages
    }

    pub fn finish(mut self) -> Result<RecordSummary, BagError> {
        if let Some(w) = self.writer.take() {
            w.finish()?;
        }
        Ok(RecordSummary { files: self.files, messages: self.messages })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_bag::Bag;

    fn payload(bytes: &[u8]) -> RawPayload {
        RawPayload::from_cdr(bytes).unwrap()
    }

    #[test]
    fn filters_topics_types_and_exclusions() {
        let p = RecordParams {
            types: vec!["sensor_msgs/msg/Image".into()],
            exclude_topics: vec!["/b".into()],
            ..RecordParams::default()
        };
        assert!(p.accepts("/a", "sensor_msgs/msg/Image"));
        assert!(!p.accepts("/a", "std_msgs/msg/String"));
        assert!(!p.accepts("/b", "sensor_msgs/msg/Image"));
    }

    #[test]
    fn header_stamp_only_for_types_that_start_with_a_header() {
        // Image body starting with stamp sec=5, nanosec=7.
        let p = payload(&[0, 1, 0, 0, 5, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(header_stamp_ns("sensor_msgs/msg/Image", &p), Some(5_000_000_007));
        assert_eq!(header_stamp_ns("std_msgs/msg/String", &p), None);
        assert_eq!(header_stamp_ns("my_msgs/msg/Unknown", &p), None);
    }

    #[test]
    fn the_outputs_folder_is_made_when_missing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("not/yet/run.mcap");
        let r = Recorder::new(RecordParams { output: out.display().to_string(), ..RecordParams::default() }).unwrap();
        assert_eq!(r.finish().unwrap().files, vec![out.clone()]);
        assert!(Bag::open(&out).is_ok());
    }

    #[test]
    fn splits_by_size() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("big.mcap");
        let params = RecordParams { output: out.display().to_string(), split_size_mib: 1.0, ..RecordParams::default() };
        let mut r = Recorder::new(params).unwrap();
        let t = r.add_topic("/blob", "x_msgs/msg/Blob", vec![]);
        let mut cdr = vec![0, 1, 0, 0];
        cdr.extend(std::iter::repeat_n(7u8, 300 * 1024));
        for i in 0..10u64 {
            r.write(t, i, &payload(&cdr)).unwrap();
        }
        let summary = r.finish().unwrap();
        // 300 KiB each: a new file once a file holds at least 1 MiB, i.e. after 4 messages.
        assert_eq!(summary.files.len(), 3);
        let counts: Vec<usize> = summary.files.iter().map(|f| Bag::open(f).unwrap().read_messages().1.len()).collect();
        assert_eq!(counts, vec![4, 4, 2]);
    }

    #[test]
    fn splits_by_duration_into_numbered_files() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.mcap");
        let params =
            RecordParams { output: out.display().to_string(), split_duration_s: 1.0, ..RecordParams::default() };
        let mut r = Recorder::new(params).unwrap();
        let t = r.add_topic("/s", "std_msgs/msg/String", vec![]);
        for i in 0..25u64 {
            r.write(t, i * 100_000_000, &payload(&[0, 1, 0, 0, 2, 0, 0, 0, b'x', 0])).unwrap();
        }
        let summary = r.finish().unwrap();
        assert_eq!(summary.files, vec![out.clone(), dir.path().join("run_1.mcap"), dir.path().join("run_2.mcap")]);
        let counts: Vec<u64> =
            summary.files.iter().map(|f| Bag::open(f).unwrap().read_messages().1.len() as u64).collect();
        assert_eq!(counts, vec![10, 10, 5]);
        let (report, _) = Bag::open(&summary.files[1]).unwrap().read_messages();
        assert!(report.damage.is_empty());
        assert_eq!(report.channels.values().next().unwrap().type_name(), "std_msgs/msg/String");
    }
}
