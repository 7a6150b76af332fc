//! MCAP logs with the rosbag2 conventions (profile `ros2`, `ros2msg` schemas, `cdr` messages,
//! `offered_qos_profiles`, the `rosbag2` metadata record), so that navid's logs open in
//! `ros2 bag`, rosbags and Foxglove, and bags from them replay through navid.

pub mod info;
pub mod qos;
pub mod reader;
pub mod schema;
pub mod verify;
pub mod writer;

use std::path::{Path, PathBuf};

pub use qos::OfferedQos;
pub use reader::{Bag, ChannelInfo, Damage, MessageRef, OwnedMessage, ScanReport};
pub use writer::{BagWriter, Compression, WriteSummary, WriterOptions};

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}: not an MCAP file (bad magic bytes)")]
    NotMcap(PathBuf),
    #[error("{path}: MCAP error: {source}")]
    Mcap { path: PathBuf, source: mcap::McapError },
    #[error("channel {0} was not added to this bag")]
    UnknownChannel(u16),
    #[error("{0}")]
    Qos(String),
    #[error("{0}")]
    Options(String),
}

impl BagError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        BagError::Io { path: path.to_path_buf(), source }
    }
    pub(crate) fn mcap(path: &Path, source: mcap::McapError) -> Self {
        BagError::Mcap { path: path.to_path_buf(), source }
    }
}
