//! Node parameters: typed structs with defaults, filled from ROS 2 params files and `-p`
//! overrides, checked key by key against the defaults' types, then validated.
//!
//! A parameter struct is any `Serialize + DeserializeOwned + Default` type implementing
//! [`NodeParameters`]; nested structs become dotted names (`limits.max_linear_mps`), as in ROS 2.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{de::DeserializeOwned, Serialize};
use serde_yaml::{Mapping, Value};

/// The one parameter every ROS 2 node has.
pub const USE_SIM_TIME: &str = "use_sim_time";

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    #[error("parameter '{key}' = '{value}': {reason}")]
    Invalid { key: String, value: String, reason: String },
    #[error("parameter '{key}' is not a parameter of this node (known: {known})")]
    Unknown { key: String, known: String },
    #[error("params file {path}: {reason}")]
    File { path: PathBuf, reason: String },
}

impl From<navid_core::checks::FieldError> for ParamError {
    /// A core config's field error, its field already the full key (`FieldError::within`).
    fn from(e: navid_core::checks::FieldError) -> Self {
        ParamError::Invalid { key: e.field, value: e.value, reason: e.rule }
    }
}

/// A node's parameter struct.
///
/// Every double (alone or in an array) must be a number: NaN is refused for every key, and ±inf
/// for every key not in [`Self::INFINITE_ALLOWED`], before `validate` runs, so no range check
/// has to remember that NaN compares false.
pub trait NodeParameters: Serialize + DeserializeOwned + Default {
    /// Keys whose value may be ±infinity, where the node documents it as "no limit".
    const INFINITE_ALLOWED: &'static [&'static str] = &[];

    /// Range and consistency checks after loading; report the first problem.
    fn validate(&self) -> Result<(), ParamError> {
        Ok(())
    }
}

/// For nodes and tools without parameters of their own (only `use_sim_time`).
#[derive(Serialize, serde::Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoParameters {}

impl NodeParameters for NoParameters {}

/// `Err(Invalid)` unless `ok`: the building block of `validate()`.
pub fn require(ok: bool, key: &str, value: impl std::fmt::Display, reason: &str) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError::Invalid { key: key.to_string(), value: value.to_string(), reason: reason.to_string() })
    }
}

/// A `base_from_camera`-style parameter: empty (take it from TF) or six finite numbers
/// [x, y, z, roll, pitch, yaw].
pub fn require_pose_or_empty(key: &str, values: &[f64]) -> Result<(), ParamError> {
    let translation_ok = |v: &f64| v.abs() <= MAX_MOUNT_OFFSET_M;
    let angle_ok = |v: &f64| v.abs() <= 2.0 * std::f64::consts::PI;
    require(
        values.is_empty()
            || (values.len() == 6 && values[..3].iter().all(translation_ok) && values[3..].iter().all(angle_ok)),
        key,
        format!("{values:?}"),
        &format!(
            "must be [x, y, z, roll, pitch, yaw] (offsets within ±{MAX_MOUNT_OFFSET_M} m, angles within ±2π) or empty (TF)"
        ),
    )
}

/// A TF frame name: not empty.
pub fn require_frame(key: &str, frame: &str) -> Result<(), ParamError> {
    require(!frame.is_empty(), key, frame, "must name a frame")
}

/// How far from base_link a sensor may be mounted.
pub const MAX_MOUNT_OFFSET_M: f64 = 100.0;

/// The shortest period or timeout a node accepts (1 ms): shorter ones spin a thread or a timer.
pub const MIN_PERIOD_S: f64 = 1e-3;
/// The longest (one day): longer ones overflow the conversions to durations and deadlines.
pub const MAX_PERIOD_S: f64 = 86_400.0;

/// A period or timeout in seconds, within [`MIN_PERIOD_S`, `MAX_PERIOD_S`].
pub fn require_period(key: &str, seconds: f64) -> Result<(), ParamError> {
    require(
        (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&seconds),
        key,
        seconds,
        &format!("must be a period from {MIN_PERIOD_S} s to {MAX_PERIOD_S} s"),
    )
}

/// A rate in hertz whose period is within [`MIN_PERIOD_S`, `MAX_PERIOD_S`].
pub fn require_rate(key: &str, hertz: f64) -> Result<(), ParamError> {
    require(
        (1.0 / MAX_PERIOD_S..=1.0 / MIN_PERIOD_S).contains(&hertz),
        key,
        hertz,
        &format!("must be a rate from {} Hz to {} Hz", 1.0 / MAX_PERIOD_S, 1.0 / MIN_PERIOD_S),
    )
}

/// A value within `[low, high]` (both finite), in the parameter's units.
pub fn require_within(key: &str, value: f64, low: f64, high: f64) -> Result<(), ParamError> {
    Ok(navid_core::checks::within(key, value, low, high, "")?)
}

/// Every double in `value` (or its array) is a number, and finite unless `infinite_ok`.
fn require_numbers(key: &str, value: &Value, infinite_ok: bool) -> Result<(), ParamError> {
    let doubles: Vec<f64> = match value {
        Value::Number(n) if n.is_f64() => n.as_f64().into_iter().collect(),
        Value::Sequence(items) => items.iter().filter(|x| x.is_f64()).filter_map(Value::as_f64).collect(),
        _ => Vec::new(),
    };
    if doubles.iter().any(|d| d.is_nan()) {
        return Err(invalid(key, value, "must be a number, not NaN"));
    }
    if !infinite_ok && doubles.iter().any(|d| d.is_infinite()) {
        return Err(invalid(key, value, "must be finite"));
    }
    Ok(())
}

/// The parameters a node ended up with.
#[derive(Debug, Clone)]
pub struct LoadedParameters<T> {
    pub values: T,
    pub use_sim_time: bool,
    /// Every parameter as a flat `dotted.name -> value` map (what `ros2 param list` shows).
    pub flat: BTreeMap<String, Value>,
}

/// Load `T` for the node `node_fqn` (e.g. `/robot/planner`): defaults, then each params file
/// in order, then each `-p` override in order (later wins), then `T::validate`.
pub fn load<T: NodeParameters>(
    node_fqn: &str,
    params_files: &[PathBuf],
    overrides: &[(String, String)],
) -> Result<LoadedParameters<T>, ParamError> {
    let mut default_pairs = Vec::new();
    flatten("", &serde_yaml::to_value(T::default()).map_err(|e| internal(&e))?, &mut default_pairs);
    let mut flat: BTreeMap<String, Value> = default_pairs.into_iter().collect();
    let defaults = flat.clone();
    let mut use_sim_time = false;

    let mut apply = |key: String, value: Value| -> Result<(), ParamError> {
        if key == USE_SIM_TIME {
            use_sim_time = value.as_bool().ok_or_else(|| invalid(&key, &value, "must be true or false"))?;
            return Ok(());
        }
        let Some(default) = defaults.get(&key) else {
            let known = defaults.keys().cloned().collect::<Vec<_>>().join(", ");
            return Err(ParamError::Unknown { key, known });
        };
        let value = coerce(&key, default, value)?;
        require_numbers(&key, &value, T::INFINITE_ALLOWED.contains(&key.as_str()))?;
        flat.insert(key, value);
        Ok(())
    };
    for path in params_files {
        for (key, value) in params_for_node(path, node_fqn)? {
            apply(key, value)?;
        }
    }
    for (key, text) in overrides {
        // rcl parses a `-p` value as YAML: `3` is an integer, `true` a bool, `[1, 2]` an array.
        let value = serde_yaml::from_str::<Value>(text).unwrap_or_else(|_| Value::String(text.clone()));
        apply(key.clone(), value)?;
    }

    let values: T = serde_yaml::from_value(unflatten(&flat)).map_err(|e| blame_key::<T>(&defaults, &flat, &e))?;
    values.validate()?;
    flat.insert(USE_SIM_TIME.to_string(), Value::Bool(use_sim_time));
    Ok(LoadedParameters { values, use_sim_time, flat })
}

/// Name the parameter a deserialisation error comes from (an enum value the struct does not
/// accept, say): the first changed value that fails on its own against the defaults.
fn blame_key<T: DeserializeOwned>(
    defaults: &BTreeMap<String, Value>,
    flat: &BTreeMap<String, Value>,
    error: &serde_yaml::Error,
) -> ParamError {
    for (key, value) in flat {
        if defaults.get(key) == Some(value) {
            continue;
        }
        let mut alone = defaults.clone();
        alone.insert(key.clone(), value.clone());
        if let Err(e) = serde_yaml::from_value::<T>(unflatten(&alone)) {
            return invalid(key, value, &e.to_string());
        }
    }
    ParamError::Invalid { key: "(parameters)".into(), value: String::new(), reason: error.to_string() }
}

fn internal(e: &serde_yaml::Error) -> ParamError {
    ParamError::Invalid { key: "(defaults)".into(), value: String::new(), reason: e.to_string() }
}

fn invalid(key: &str, value: &Value, reason: &str) -> ParamError {
    ParamError::Invalid { key: key.to_string(), value: show(value), reason: reason.to_string() }
}

/// A value as a user would write it on the command line.
pub fn show(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        // JSON has no NaN or infinity; YAML writes them so.
        Value::Number(n) if n.as_f64().is_some_and(|f| !f.is_finite()) => {
            let f = n.as_f64().unwrap_or(f64::NAN);
            if f.is_nan() {
                ".nan"
            } else if f > 0.0 {
                ".inf"
            } else {
                "-.inf"
            }
            .to_string()
        }
        Value::Sequence(items) if items.iter().any(|x| x.as_f64().is_some_and(|f| !f.is_finite())) => {
            format!("[{}]", items.iter().map(show).collect::<Vec<_>>().join(", "))
        }
        // JSON is YAML's flow style: one line, and it parses back to the same value.
        other => serde_json::to_string(other).unwrap_or_default(),
    }
}

fn kind(value: &Value) -> String {
    match value {
        Value::Sequence(items) => match items.first() {
            Some(first) => format!("array of {}", kind(first)),
            None => "empty array".into(),
        },
        other => scalar_kind(other).into(),
    }
}

fn scalar_kind(value: &Value) -> &'static str {
    match value {
        Value::Null => "unset",
        Value::Bool(_) => "bool",
        Value::Number(n) if n.is_f64() => "double",
        Value::Number(_) => "integer",
        Value::String(_) => "string",
        Value::Sequence(_) => "array",
        Value::Mapping(_) => "mapping",
        Value::Tagged(_) => "tagged value",
    }
}

/// Accept `value` for a parameter whose default is `default` if the types agree. An integer is
/// accepted for a double (`-p gain:=1`), the one conversion that loses nothing.
fn coerce(key: &str, default: &Value, value: Value) -> Result<Value, ParamError> {
    let same = match (default, &value) {
        (Value::Null, _) => true,
        (Value::Number(d), Value::Number(v)) if d.is_f64() => {
            return v.as_f64().map(|f| Value::Number(f.into())).ok_or_else(|| invalid(key, &value, "not a number"));
        }
        (Value::Number(d), Value::Number(v)) => !d.is_f64() && !v.is_f64(),
        (Value::Sequence(d), Value::Sequence(v)) => {
            d.is_empty()
                || v.is_empty()
                || d.first().map(kind) == v.first().map(kind)
                || (d.first().is_some_and(|x| kind(x) == "double") && v.iter().all(|x| x.is_number()))
        }
        (d, v) => kind(d) == kind(v),
    };
    if !same {
        return Err(invalid(key, &value, &format!("expected {}, got {}", kind(default), kind(&value))));
    }
    // Normalise integer elements of a double array to doubles.
    if let (Value::Sequence(d), Value::Sequence(v)) = (default, &value) {
        if d.first().is_some_and(|x| scalar_kind(x) == "double") {
            let seq = v.iter().map(|x| x.as_f64().map(|f| Value::Number(f.into())).unwrap_or(x.clone())).collect();
            return Ok(Value::Sequence(seq));
        }
    }
    Ok(value)
}

/// Nested mappings to `(dotted.key, value)` pairs, in document order.
fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, Value)>) {
    match value {
        Value::Mapping(map) if !map.is_empty() || prefix.is_empty() => {
            for (k, v) in map {
                let key = match k {
                    Value::String(s) => s.clone(),
                    other => show(other),
                };
                let full = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(&full, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

fn unflatten(flat: &BTreeMap<String, Value>) -> Value {
    let mut root = Mapping::new();
    for (key, value) in flat {
        let mut node = &mut root;
        let parts: Vec<&str> = key.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            let entry = node.entry(Value::String(part.to_string())).or_insert_with(|| Value::Mapping(Mapping::new()));
            if !entry.is_mapping() {
                *entry = Value::Mapping(Mapping::new());
            }
            node = entry.as_mapping_mut().expect("just made a mapping");
        }
        node.insert(Value::String(parts[parts.len() - 1].to_string()), value.clone());
    }
    Value::Mapping(root)
}

/// The parameters a ROS 2 params file gives the node `node_fqn`, in file order.
///
/// Node keys are fully qualified names with optional `*` (one token) and `**` (any tokens)
/// wildcards (`/**:`, `/robot/*:`), a name without leading `/` is taken from the root, and
/// namespaces may also be written as nested keys (`robot: {planner: {ros__parameters: ..}}`).
pub fn params_for_node(path: &Path, node_fqn: &str) -> Result<Vec<(String, Value)>, ParamError> {
    let file_err = |reason: String| ParamError::File { path: path.to_path_buf(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
    let doc: Value = serde_yaml::from_str(&text).map_err(|e| file_err(format!("not valid YAML: {e}")))?;
    let Value::Mapping(top) = doc else {
        return Err(file_err("top level must be a mapping of node names to {ros__parameters: ...}".into()));
    };
    let mut out = Vec::new();
    collect_node_sections("", &top, node_fqn, &mut out).map_err(file_err)?;
    Ok(out)
}

fn collect_node_sections(
    prefix: &str,
    map: &Mapping,
    node_fqn: &str,
    out: &mut Vec<(String, Value)>,
) -> Result<(), String> {
    for (k, v) in map {
        let Some(key) = k.as_str() else {
            return Err(format!("node key {} is not a string", show(k)));
        };
        let pattern = format!("{prefix}/{}", key.trim_matches('/'));
        let Value::Mapping(section) = v else {
            return Err(format!("'{key}' must map to {{ros__parameters: ...}}, found {}", kind(v)));
        };
        match section.get("ros__parameters") {
            Some(Value::Mapping(params)) => {
                if section.len() > 1 {
                    return Err(format!("'{key}' has keys beside ros__parameters"));
                }
                if name_matches(&pattern, node_fqn) {
                    flatten("", &Value::Mapping(params.clone()), out);
                }
            }
            Some(other) => return Err(format!("'{key}: ros__parameters' must be a mapping, found {}", kind(other))),
            None => collect_node_sections(&pattern, section, node_fqn, out)?,
        }
    }
    Ok(())
}

/// Match a node name pattern with `*` (exactly one token) and `**` (zero or more tokens).
fn name_matches(pattern: &str, name: &str) -> bool {
    fn go(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => go(&p[1..], n) || (!n.is_empty() && go(p, &n[1..])),
            (Some(&"*"), Some(_)) => go(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let p: Vec<&str> = pattern.split('/').filter(|t| !t.is_empty()).collect();
    let n: Vec<&str> = name.split('/').filter(|t| !t.is_empty()).collect();
    go(&p, &n)
}

/// The ros2-client form of a value, for `ros2 param get/list`.
pub fn to_ros_value(value: &Value) -> ros2_client::ParameterValue {
    use ros2_client::ParameterValue as P;
    match value {
        Value::Bool(b) => P::Boolean(*b),
        Value::Number(n) if n.is_f64() => P::Double(n.as_f64().unwrap_or(f64::NAN)),
        Value::Number(n) => n.as_i64().map(P::Integer).unwrap_or_else(|| P::Double(n.as_f64().unwrap_or(f64::NAN))),
        Value::String(s) => P::String(s.clone()),
        Value::Sequence(items) if items.iter().all(Value::is_bool) => {
            P::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
        }
        Value::Sequence(items) if items.iter().all(|v| v.is_i64()) => {
            P::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
        }
        Value::Sequence(items) if items.iter().all(Value::is_number) => {
            P::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
        }
        Value::Sequence(items) => P::StringArray(items.iter().map(show).collect()),
        Value::Null => P::NotSet,
        other => P::String(show(other)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Limits {
        max_linear_mps: f64,
        max_angular_radps: f64,
    }
    impl Default for Limits {
        fn default() -> Self {
            Limits { max_linear_mps: 0.5, max_angular_radps: 0.4 }
        }
    }

    #[derive(Serialize, Deserialize, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Params {
        rate_hz: i64,
        frame_id: String,
        gains: Vec<f64>,
        limits: Limits,
        enabled: bool,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                rate_hz: 20,
                frame_id: "base_link".into(),
                gains: vec![1.0, 2.0],
                limits: Limits::default(),
                enabled: true,
            }
        }
    }
    impl NodeParameters for Params {
        fn validate(&self) -> Result<(), ParamError> {
            require(self.rate_hz > 0, "rate_hz", self.rate_hz, "must be > 0")?;
            require(
                self.limits.max_linear_mps <= 0.5,
                "limits.max_linear_mps",
                self.limits.max_linear_mps,
                "must be <= 0.5 m/s",
            )
        }
    }

    fn file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.yaml");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    fn ov(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    #[test]
    fn defaults_files_then_overrides() {
        let (_d, path) = file(
            "/**:\n  ros__parameters:\n    rate_hz: 5\n    use_sim_time: true\n\
             /robot/ctl:\n  ros__parameters:\n    frame_id: odom\n    limits:\n      max_linear_mps: 0.3\n\
             /other:\n  ros__parameters:\n    rate_hz: 99\n",
        );
        let p = load::<Params>("/robot/ctl", &[path], &ov(&[("rate_hz", "7"), ("gains", "[1, 2.5]")])).unwrap();
        assert_eq!(p.values.rate_hz, 7);
        assert_eq!(p.values.frame_id, "odom");
        assert_eq!(p.values.limits, Limits { max_linear_mps: 0.3, max_angular_radps: 0.4 });
        assert_eq!(p.values.gains, vec![1.0, 2.5]);
        assert!(p.use_sim_time);
        assert!(p.flat.contains_key("limits.max_angular_radps"));
    }

    #[test]
    fn nested_namespace_keys_and_wildcards_match() {
        let (_d, path) = file(
            "robot:\n  ctl:\n    ros__parameters:\n      rate_hz: 3\n/*/ctl:\n  ros__parameters:\n    enabled: false\n",
        );
        let p = load::<Params>("/robot/ctl", std::slice::from_ref(&path), &[]).unwrap();
        assert_eq!((p.values.rate_hz, p.values.enabled), (3, false));
        let q = load::<Params>("/ctl", &[path], &[]).unwrap();
        assert_eq!((q.values.rate_hz, q.values.enabled), (20, true));
    }

    #[test]
    fn integer_is_accepted_for_double_but_not_the_reverse() {
        let p = load::<Params>("/n", &[], &ov(&[("limits.max_linear_mps", "0")])).unwrap();
        assert_eq!(p.values.limits.max_linear_mps, 0.0);
        let e = load::<Params>("/n", &[], &ov(&[("rate_hz", "2.5")])).unwrap_err();
        assert_eq!(e.to_string(), "parameter 'rate_hz' = '2.5': expected integer, got double");
    }

    #[test]
    fn errors_are_one_line_and_name_key_value_reason() {
        let e1 = load::<Params>("/n", &[], &ov(&[("rate_hz", "-3")])).unwrap_err();
        assert_eq!(e1.to_string(), "parameter 'rate_hz' = '-3': must be > 0");
        let e2 = load::<Params>("/n", &[], &ov(&[("limits.max_linear_mps", "0.9")])).unwrap_err();
        assert_eq!(e2.to_string(), "parameter 'limits.max_linear_mps' = '0.9': must be <= 0.5 m/s");
        let e3 = load::<Params>("/n", &[], &ov(&[("bogus", "1")])).unwrap_err();
        assert!(matches!(e3, ParamError::Unknown { ref key, .. } if key == "bogus"));
        let e4 = load::<Params>("/n", &[], &ov(&[("use_sim_time", "yes please")])).unwrap_err();
        assert!(e4.to_string().contains("must be true or false"));
        let e5 = load::<Params>("/n", &[], &ov(&[("gains", "[a, b]")])).unwrap_err();
        assert!(e5.to_string().ends_with("expected array of double, got array of string"), "{e5}");
        for e in [e1, e2, e3, e4, e5] {
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn malformed_files_are_reported_with_their_path() {
        let (_d, path) = file("/**:\n  ros__parameters: [1, 2\n");
        let e = load::<Params>("/n", std::slice::from_ref(&path), &[]).unwrap_err();
        assert!(matches!(&e, ParamError::File { path: p, reason } if p == &path && reason.contains("YAML")), "{e}");
        let (_d2, path2) = file("/**:\n  ros__parameters: 3\n");
        assert!(load::<Params>("/n", &[path2], &[]).unwrap_err().to_string().contains("must be a mapping"));
        let missing = PathBuf::from("/definitely/not/here.yaml");
        assert!(matches!(load::<Params>("/n", &[missing], &[]), Err(ParamError::File { .. })));
    }

    #[derive(Serialize, Deserialize, Debug, PartialEq, Default)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        #[default]
        Fast,
        Slow,
    }
    #[derive(Serialize, Deserialize, Debug, PartialEq, Default)]
    #[serde(default)]
    struct WithEnum {
        mode: Mode,
        rate: i64,
    }
    impl NodeParameters for WithEnum {}

    #[test]
    fn a_rejected_enum_value_names_its_key() {
        let p = load::<WithEnum>("/n", &[], &ov(&[("mode", "slow")])).unwrap();
        assert_eq!(p.values.mode, Mode::Slow);
        let e = load::<WithEnum>("/n", &[], &ov(&[("rate", "3"), ("mode", "teleport")])).unwrap_err();
        assert!(matches!(&e, ParamError::Invalid { key, value, .. } if key == "mode" && value == "teleport"), "{e}");
    }

    #[test]
    fn pattern_matching() {
        assert!(name_matches("/**", "/a/b/c"));
        assert!(name_matches("/**/c", "/c"));
        assert!(name_matches("/**/c", "/a/b/c"));
        assert!(name_matches("/a/*", "/a/x"));
        assert!(!name_matches("/a/*", "/a/x/y"));
        assert!(name_matches("/ctl", "/ctl"));
        assert!(!name_matches("/ctl", "/robot/ctl"));
    }

    #[test]
    fn ros_values_have_ros_types() {
        use ros2_client::ParameterValue as P;
        assert_eq!(to_ros_value(&serde_yaml::from_str("3").unwrap()), P::Integer(3));
        assert_eq!(to_ros_value(&serde_yaml::from_str("3.5").unwrap()), P::Double(3.5));
        assert_eq!(to_ros_value(&serde_yaml::from_str("[1.0, 2]").unwrap()), P::DoubleArray(vec![1.0, 2.0]));
        assert_eq!(
            to_ros_value(&serde_yaml::from_str("[a, b]").unwrap()),
            P::StringArray(vec!["a".into(), "b".into()])
        );
    }
}
