//! The node kinds navid knows, and where their executables are found.

use std::path::{Path, PathBuf};

/// A node kind of a launch config: the ROS package and executable that implement it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeKind {
    pub kind: &'static str,
    pub package: &'static str,
    pub executable: &'static str,
}

/// Every node kind that is built in this workspace.
pub const NODE_KINDS: &[NodeKind] = &[
    NodeKind { kind: "controller", package: "navid_controller_node", executable: "controller_node" },
    NodeKind { kind: "costmap", package: "navid_costmap_node", executable: "costmap_node" },
    NodeKind { kind: "depth", package: "navid_depth_node", executable: "depth_node" },
    NodeKind { kind: "planner", package: "navid_planner_node", executable: "planner_node" },
    NodeKind { kind: "probe", package: "navid_probe", executable: "image_probe" },
    NodeKind { kind: "record", package: "navid_record", executable: "record_node" },
    NodeKind { kind: "replay", package: "navid_replay", executable: "replay_node" },
    NodeKind { kind: "sim", package: "navid_sim_node", executable: "sim_node" },
    NodeKind { kind: "topomap", package: "navid_topomap_node", executable: "topomap_node" },
];

pub fn node_kind(kind: &str) -> Option<&'static NodeKind> {
    NODE_KINDS.iter().find(|k| k.kind == kind)
}

pub fn known_kinds() -> String {
    NODE_KINDS.iter().map(|k| k.kind).collect::<Vec<_>>().join(", ")
}

#[derive(Debug, thiserror::Error)]
#[error("executable '{executable}' (package {package}) not found; looked in: {searched}. Build it with `cargo build --workspace --bins`, or set NAVID_BIN_DIR")]
pub struct NotFound {
    pub package: String,
    pub executable: String,
    pub searched: String,
}

/// Find a node executable: `$NAVID_BIN_DIR`, the folder of the running `navid` (a cargo target
/// folder), a colcon install (`<prefix>/lib/<package>/` for each `AMENT_PREFIX_PATH` entry),
/// then `PATH`.
pub fn locate(kind: &NodeKind) -> Result<PathBuf, NotFound> {
    let mut candidates = Vec::new();
    if let Some(dir) = std::env::var_os("NAVID_BIN_DIR") {
        candidates.push(PathBuf::from(dir));
    }
    if let Some(dir) = std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)) {
        candidates.push(dir);
    }
    if let Some(prefixes) = std::env::var_os("AMENT_PREFIX_PATH") {
        candidates.extend(std::env::split_paths(&prefixes).map(|p| p.join("lib").join(kind.package)));
    }
    if let Some(path) = std::env::var_os("PATH") {
        candidates.extend(std::env::split_paths(&path));
    }
    for dir in &candidates {
        let exe = dir.join(kind.executable);
        if exe.is_file() {
            return Ok(exe);
        }
    }
    Err(NotFound {
        package: kind.package.to_string(),
        executable: kind.executable.to_string(),
        searched: candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
    })
}

/// A command for node `kind` (found by [`locate`]) named `name` in ROS domain `domain`, its DDS
/// traffic kept on this machine, stdin closed; callers add `-p` arguments and the output.
pub fn loopback_node_command(kind: &str, name: &str, domain: u16) -> anyhow::Result<std::process::Command> {
    let node = node_kind(kind).ok_or_else(|| anyhow::anyhow!("unknown node kind {kind} (known: {})", known_kinds()))?;
    let mut cmd = std::process::Command::new(locate(node)?);
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .stdin(std::process::Stdio::null())
        .args(["--ros-args", "-r", &format!("__node:={name}")]);
    Ok(cmd)
}
