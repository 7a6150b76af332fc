//! A topological map on disk: a folder with `topomap.yaml` (the route's nodes in order: image
//! file, stamp, and the robot's pose in odom and, from a simulator log, in map) and one PNG per
//! node at the camera's resolution.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub const INDEX_FILE: &str = "topomap.yaml";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopoNode {
    /// PNG file name inside the map folder.
    pub image: String,
    pub stamp_s: f64,
    /// [x, y, yaw] in odom, when the log had odometry.
    #[serde(default)]
    pub odom: Option<[f64; 3]>,
    /// [x, y, yaw] in map (the simulator's ground truth), when the log had it.
    #[serde(default)]
    pub map: Option<[f64; 3]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopoMap {
    pub version: u32,
    /// Where the images came from (a log, or the simulator's expert).
    pub source: String,
    /// Log time between nodes.
    pub dt_s: f64,
    pub nodes: Vec<TopoNode>,
}

#[derive(Debug, thiserror::Error)]
pub enum TopoMapError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("{0}: the map has no nodes")]
    Empty(PathBuf),
}

/// A node's image, packed RGB8.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> TopoMapError {
    TopoMapError::File { path: path.to_path_buf(), reason: e.to_string() }
}

impl TopoMap {
    /// The index (topomap.yaml) of a map folder, without its images.
    pub fn load_index(dir: &Path) -> Result<TopoMap, TopoMapError> {
        let index = dir.join(INDEX_FILE);
        let text = std::fs::read_to_string(&index).map_err(|e| file_err(&index, e))?;
        let map: TopoMap = serde_yaml::from_str(&text).map_err(|e| file_err(&index, e))?;
        if map.nodes.is_empty() {
            return Err(TopoMapError::Empty(index));
        }
        Ok(map)
    }

    pub fn load(dir: &Path) -> Result<(TopoMap, Vec<NodeImage>), TopoMapError> {
        let map = TopoMap::load_index(dir)?;
        let images = map
            .nodes
            .iter()
            .map(|n| {
                let path = dir.join(&n.image);
                let img = image::open(&path).map_err(|e| file_err(&path, e))?.to_rgb8();
                Ok(NodeImage { width: img.width(), height: img.height(), rgb: img.into_raw() })
            })
            .collect::<Result<Vec<_>, TopoMapError>>()?;
        Ok((map, images))
    }

    /// Every node's map pose [x, y, yaw], in order; Err(i) names the first node without one.
    pub fn map_poses(&self) -> Result<Vec<[f64; 3]>, usize> {
        self.nodes.iter().enumerate().map(|(i, n)| n.map.ok_or(i)).collect()
    }

    /// Every node's odometry pose (the mapping drive's odometry), None when some node has none.
    pub fn odom_poses(&self) -> Option<Vec<[f64; 3]>> {
        self.nodes.iter().map(|n| n.odom).collect()
    }

    /// The poses turn goals are read from: every node's odometry pose (the drive's own
    /// odometry, as on a robot), else every node's map pose; None when neither is complete.
    pub fn turn_poses(&self) -> Option<Vec<[f64; 3]>> {
        self.odom_poses().or_else(|| self.map_poses().ok())
    }

    /// Write the index and the images (one per node, in order) into `dir`.
    pub fn save(&self, dir: &Path, images: &[NodeImage]) -> Result<(), TopoMapError> {
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, e))?;
        for (node, img) in self.nodes.iter().zip(images) {
            let path = dir.join(&node.image);
            let buffer = image::RgbImage::from_raw(img.width, img.height, img.rgb.clone())
                .ok_or_else(|| file_err(&path, "image size does not match its pixels"))?;
            buffer.save(&path).map_err(|e| file_err(&path, e))?;
        }
        let index = dir.join(INDEX_FILE);
        let text = serde_yaml::to_string(self).map_err(|e| file_err(&index, e))?;
        std::fs::write(&index, text).map_err(|e| file_err(&index, e))
    }
}

/// The name of node `i`'s image.
pub fn image_name(i: usize) -> String {
    format!("{i:04}.png")
}
