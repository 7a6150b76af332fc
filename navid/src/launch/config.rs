//! Launch configs: which nodes to start, with which parameters, remaps and namespace.
//!
//! ```yaml
//! env: {RUST_BACKTRACE: "1"}        # optional, added to every node's environment
//! nodes:
//!   - kind: probe                    # a node kind (see `navid launch --list-kinds`)
//!     name: camera                   # node name (default: the kind's own)
//!     namespace: /robot              # default /
//!     params_file: probe.yaml        # ROS 2 params file, relative to this config
//!     params: {mode: publish}        # -p overrides, nested maps become dotted names
//!     remap: {/probe/image: /camera/image_raw}
//!     required: true                 # its exit stops the launch (default false)
//!     respawn: false                 # restart it when it exits (default false)
//!     respawn_delay_s: 1.0
//!     log_level: info
//!     args: []                       # extra program arguments
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::executables::{known_kinds, node_kind, NodeKind};

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    #[serde(default)]
    env: BTreeMap<String, String>,
    nodes: Vec<RawNode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    kind: String,
    name: Option<String>,
    namespace: Option<String>,
    params_file: Option<PathBuf>,
    #[serde(default)]
    params: BTreeMap<String, serde_yaml::Value>,
    #[serde(default)]
    remap: BTreeMap<String, String>,
    #[serde(default)]
    required: bool,
    #[serde(default)]
    respawn: bool,
    #[serde(default = "default_respawn_delay")]
    respawn_delay_s: f64,
    log_level: Option<String>,
    #[serde(default)]
    args: Vec<String>,
}

fn default_respawn_delay() -> f64 {
    1.0
}

/// One node to start, fully resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchNode {
    pub kind: &'static NodeKind,
    /// Unique label for output prefixes: the node name, or namespace/name when names repeat.
    pub label: String,
    pub name: Option<String>,
    pub namespace: Option<String>,
    pub params_file: Option<PathBuf>,
    /// `(dotted.name, value as YAML/JSON text)`.
    pub params: Vec<(String, String)>,
    pub remaps: Vec<(String, String)>,
    pub required: bool,
    pub respawn: bool,
    pub respawn_delay_s: f64,
    pub log_level: Option<String>,
    pub args: Vec<String>,
}

impl LaunchNode {
    /// Program arguments: own args, then one `--ros-args` section.
    pub fn command_args(&self) -> Vec<String> {
        let mut out = self.args.clone();
        out.push("--ros-args".into());
        if let Some(name) = &self.name {
            out.extend(["-r".into(), format!("__node:={name}")]);
        }
        if let Some(ns) = &self.namespace {
            out.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        if let Some(file) = &self.params_file {
            out.extend(["--params-file".into(), file.display().to_string()]);
        }
        for (k, v) in &self.params {
            out.extend(["-p".into(), format!("{k}:={v}")]);
        }
        for (from, to) in &self.remaps {
            out.extend(["-r".into(), format!("{from}:={to}")]);
        }
        if let Some(level) = &self.log_level {
            out.extend(["--log-level".into(), level.clone()]);
        }
        out
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct LaunchConfig {
    pub env: BTreeMap<String, String>,
    pub nodes: Vec<LaunchNode>,
}

/// Read and validate a launch config; every problem is reported before anything starts.
pub fn load(path: &Path) -> Result<LaunchConfig, ConfigError> {
    let err = |reason: String| ConfigError::Invalid { path: path.to_path_buf(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let raw: RawConfig = serde_yaml::from_str(&text).map_err(|e| err(e.to_string()))?;
    if raw.nodes.is_empty() {
        return Err(err("no nodes to launch".into()));
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut nodes = Vec::new();
    for (i, n) in raw.nodes.into_iter().enumerate() {
        let at = |reason: String| err(format!("nodes[{i}] ({}): {reason}", n.kind));
        let kind = node_kind(&n.kind).ok_or_else(|| at(format!("unknown node kind (known: {})", known_kinds())))?;
        if let Some(name) = &n.name {
            navid_ros::names::validate(name).map_err(|e| at(e.to_string()))?;
        }
        if let Some(ns) = &n.namespace {
            navid_ros::names::normalize_namespace(ns).map_err(|e| at(e.to_string()))?;
        }
        let params_file = match &n.params_file {
            Some(f) => {
                let full = if f.is_absolute() { f.clone() } else { base.join(f) };
                if !full.is_file() {
                    return Err(at(format!("params_file {} does not exist", full.display())));
                }
                Some(full)
            }
            None => None,
        };
        if let Some(level) = &n.log_level {
            navid_ros::args::LogLevel::parse(level).map_err(|e| at(e.to_string()))?;
        }
        if !(n.respawn_delay_s.is_finite() && n.respawn_delay_s >= 0.0) {
            return Err(at(format!("respawn_delay_s = {} must be >= 0", n.respawn_delay_s)));
        }
        let mut params = Vec::new();
        for (key, value) in &n.params {
            flatten_param(key, value, &mut params);
        }
        let label = n.name.clone().unwrap_or_else(|| kind.executable.to_string());
        nodes.push(LaunchNode {
            kind,
            label,
            name: n.name,
            namespace: n.namespace,
            params_file,
            params,
            remaps: n.remap.into_iter().collect(),
            required: n.required,
            respawn: n.respawn,
            respawn_delay_s: n.respawn_delay_s,
            log_level: n.log_level,
            args: n.args,
        });
    }
    disambiguate_labels(&mut nodes);
    Ok(LaunchConfig { env: raw.env, nodes })
}

/// `{limits: {max: 1}}` becomes `limits.max:=1`; values are written as JSON, which the node
/// parses back as YAML with the same type.
fn flatten_param(key: &str, value: &serde_yaml::Value, out: &mut Vec<(String, String)>) {
    match value {
        serde_yaml::Value::Mapping(map) => {
            for (k, v) in map {
                let k = k.as_str().map(str::to_string).unwrap_or_else(|| format!("{k:?}"));
                flatten_param(&format!("{key}.{k}"), v, out);
            }
        }
        other => {
            let text = serde_json::to_string(other).unwrap_or_default();
            out.push((key.to_string(), text));
        }
    }
}

fn disambiguate_labels(nodes: &mut [LaunchNode]) {
    let labels: Vec<String> = nodes.iter().map(|n| n.label.clone()).collect();
    for (i, node) in nodes.iter_mut().enumerate() {
        if labels.iter().filter(|l| **l == labels[i]).count() > 1 {
            let ns = node.namespace.clone().unwrap_or_else(|| "/".into());
            node.label = format!("{}/{}#{i}", ns.trim_end_matches('/'), labels[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn full_config_resolves_to_ros_args() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "p.yaml", "/**:\n  ros__parameters: {}\n");
        let cfg = write(
            dir.path(),
            "l.yaml",
            "nodes:\n  - kind: probe\n    name: cam\n    namespace: /robot\n    params_file: p.yaml\n    \
             params: {mode: publish, rate_hz: 15.0, nested: {a: [1, 2]}, label: '123'}\n    remap: {/probe/image: /camera/image_raw}\n    required: true\n",
        );
        let c = load(&cfg).unwrap();
        let n = &c.nodes[0];
        assert!(n.required && !n.respawn);
        let args = n.command_args();
        let joined = args.join(" ");
        assert!(joined.starts_with("--ros-args -r __node:=cam -r __ns:=/robot --params-file "), "{joined}");
        for expected in [
            "mode:=\"publish\"",
            "rate_hz:=15.0",
            "nested.a:=[1,2]",
            "label:=\"123\"",
            "/probe/image:=/camera/image_raw",
        ] {
            assert!(args.iter().any(|a| a == expected), "{expected} in {joined}");
        }
    }

    #[test]
    fn problems_are_found_before_anything_starts() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("nodes:\n  - kind: teleporter\n", "unknown node kind"),
            ("nodes:\n  - kind: probe\n    colour: red\n", "unknown field `colour`"),
            ("nodes:\n  - kind: probe\n    params_file: nope.yaml\n", "does not exist"),
            ("nodes:\n  - kind: probe\n    name: 'bad name'\n", "invalid ROS name"),
            ("nodes:\n  - kind: probe\n    log_level: loud\n", "log level"),
            ("nodes: []\n", "no nodes"),
            ("nodes: [\n", "did not find expected"),
        ];
        for (text, needle) in cases {
            let cfg = write(dir.path(), "l.yaml", text);
            let e = load(&cfg).unwrap_err().to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
            assert!(e.contains("l.yaml"), "{e}");
        }
        assert!(load(&dir.path().join("missing.yaml")).unwrap_err().to_string().contains("cannot read"));
    }

    #[test]
    fn every_shipped_launch_config_validates() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../launch_configs");
        let mut checked = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "yaml") {
                load(&path).unwrap_or_else(|e| panic!("{e}"));
                checked += 1;
            }
        }
        assert!(checked >= 1, "no launch configs in {}", dir.display());
    }

    #[test]
    fn repeated_names_get_distinct_labels() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = write(dir.path(), "l.yaml", "nodes:\n  - kind: probe\n  - kind: probe\n    namespace: /b\n");
        let c = load(&cfg).unwrap();
        assert_ne!(c.nodes[0].label, c.nodes[1].label);
    }
}
