//! The `offered_qos_profiles` channel metadata of rosbag2: a YAML list of the QoS profiles the
//! recorded publishers offered. Humble writes enum values as integers (rmw's numbering), newer
//! rosbag2 as strings; both are read, integers are written.

use serde_yaml::{Mapping, Value};

use crate::BagError;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    Reliable,
    BestEffort,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    Volatile,
    TransientLocal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum History {
    KeepLast(u32),
    KeepAll,
}

/// One offered QoS profile. Durations in nanoseconds, `None` for "not set" (zero or infinite).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OfferedQos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub history: History,
    pub deadline_ns: Option<u64>,
    pub lifespan_ns: Option<u64>,
}

impl Default for OfferedQos {
    /// rclcpp's default publisher: reliable, volatile, keep last 10.
    fn default() -> Self {
        OfferedQos {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            history: History::KeepLast(10),
            deadline_ns: None,
            lifespan_ns: None,
        }
    }
}

impl OfferedQos {
    /// The ROS 2 sensor-data profile: best effort, volatile, keep last 5.
    pub fn sensor_data() -> Self {
        OfferedQos { reliability: Reliability::BestEffort, history: History::KeepLast(5), ..OfferedQos::default() }
    }

    /// Latched (tf_static, maps): reliable, transient local, keep last 1.
    pub fn latched() -> Self {
        OfferedQos { durability: Durability::TransientLocal, history: History::KeepLast(1), ..OfferedQos::default() }
    }
}

// rmw's enum values, as rosbag2 (Humble) writes them.
const HISTORY_KEEP_LAST: i64 = 1;
const HISTORY_KEEP_ALL: i64 = 2;
const RELIABILITY_RELIABLE: i64 = 1;
const RELIABILITY_BEST_EFFORT: i64 = 2;
const DURABILITY_TRANSIENT_LOCAL: i64 = 1;
const DURABILITY_VOLATILE: i64 = 2;
const LIVELINESS_AUTOMATIC: i64 = 1;
/// rmw's "infinite" duration, as rosbag2 writes it.
const INFINITE_SEC: i64 = 2_147_483_647;
const INFINITE_NSEC: i64 = 4_294_967_295;

fn duration_value(ns: Option<u64>) -> Value {
    let (sec, nsec) = match ns {
        Some(n) => ((n / 1_000_000_000) as i64, (n % 1_000_000_000) as i64),
        None => (0, 0),
    };
    let mut m = Mapping::new();
    m.insert("sec".into(), sec.into());
    m.insert("nsec".into(), nsec.into());
    Value::Mapping(m)
}

/// The YAML text rosbag2 stores for `profiles`.
pub fn to_yaml(profiles: &[OfferedQos]) -> String {
    let list: Vec<Value> = profiles
        .iter()
        .map(|p| {
            let mut m = Mapping::new();
            let (history, depth) = match p.history {
                History::KeepLast(d) => (HISTORY_KEEP_LAST, d as i64),
                History::KeepAll => (HISTORY_KEEP_ALL, 0),
            };
            m.insert("history".into(), history.into());
            m.insert("depth".into(), depth.into());
            let reliability = match p.reliability {
                Reliability::Reliable => RELIABILITY_RELIABLE,
                Reliability::BestEffort => RELIABILITY_BEST_EFFORT,
            };
            m.insert("reliability".into(), reliability.into());
            let durability = match p.durability {
                Durability::TransientLocal => DURABILITY_TRANSIENT_LOCAL,
                Durability::Volatile => DURABILITY_VOLATILE,
            };
            m.insert("durability".into(), durability.into());
            m.insert("deadline".into(), duration_value(p.deadline_ns));
            m.insert("lifespan".into(), duration_value(p.lifespan_ns));
            m.insert("liveliness".into(), LIVELINESS_AUTOMATIC.into());
            m.insert("liveliness_lease_duration".into(), duration_value(None));
            m.insert("avoid_ros_namespace_conventions".into(), false.into());
            Value::Mapping(m)
        })
        .collect();
    serde_yaml::to_string(&list).unwrap_or_default()
}

fn field<'a>(m: &'a Mapping, key: &str) -> Option<&'a Value> {
    m.get(key)
}

/// An enum field given as rmw integer or as a name.
fn enum_field(m: &Mapping, key: &str, names: &[(&str, i64)]) -> Option<i64> {
    match field(m, key)? {
        Value::Number(n) => n.as_i64(),
        Value::String(s) => {
            let s = s.to_ascii_lowercase();
            names.iter().find(|(name, _)| *name == s).map(|(_, v)| *v)
        }
        _ => None,
    }
}

fn duration_field(m: &Mapping, key: &str) -> Option<u64> {
    let d = field(m, key)?.as_mapping()?;
    let sec = d.get("sec").and_then(Value::as_i64).unwrap_or(0);
    let nsec = d.get("nsec").and_then(Value::as_i64).unwrap_or(0);
    if (sec == 0 && nsec == 0) || (sec >= INFINITE_SEC && nsec >= INFINITE_NSEC) || sec < 0 || nsec < 0 {
        None
    } else {
        Some(sec as u64 * 1_000_000_000 + nsec as u64)
    }
}

/// Parse rosbag2's `offered_qos_profiles`. Unknown or "system default" values fall back to
/// rclcpp's defaults for that policy; only text that is not a YAML list is an error.
pub fn from_yaml(text: &str) -> Result<Vec<OfferedQos>, BagError> {
    let doc: Value =
        serde_yaml::from_str(text).map_err(|e| BagError::Qos(format!("offered_qos_profiles is not YAML: {e}")))?;
    let list = match doc {
        Value::Sequence(list) => list,
        Value::Null => return Ok(Vec::new()),
        _ => return Err(BagError::Qos("offered_qos_profiles must be a YAML list".into())),
    };
    let mut out = Vec::new();
    for item in list {
        let Some(m) = item.as_mapping() else {
            return Err(BagError::Qos("an offered QoS profile must be a mapping".into()));
        };
        let defaults = OfferedQos::default();
        let history = match enum_field(m, "history", &[("keep_last", 1), ("keep_all", 2)]) {
            Some(HISTORY_KEEP_ALL) => History::KeepAll,
            _ => match field(m, "depth").and_then(Value::as_u64) {
                Some(d) if d > 0 => History::KeepLast(d.min(u32::MAX as u64) as u32),
                _ => defaults.history,
            },
        };
        let reliability = match enum_field(m, "reliability", &[("reliable", 1), ("best_effort", 2)]) {
            Some(RELIABILITY_BEST_EFFORT) => Reliability::BestEffort,
            Some(RELIABILITY_RELIABLE) => Reliability::Reliable,
            _ => defaults.reliability,
        };
        let durability = match enum_field(m, "durability", &[("transient_local", 1), ("volatile", 2)]) {
            Some(DURABILITY_TRANSIENT_LOCAL) => Durability::TransientLocal,
            Some(DURABILITY_VOLATILE) => Durability::Volatile,
            _ => defaults.durability,
        };
        out.push(OfferedQos {
            reliability,
            durability,
            history,
            deadline_ns: duration_field(m, "deadline"),
            lifespan_ns: duration_field(m, "lifespan"),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let profiles = [
            OfferedQos::default(),
            OfferedQos {
                reliability: Reliability::BestEffort,
                durability: Durability::TransientLocal,
                history: History::KeepAll,
                deadline_ns: Some(1_500_000_000),
                lifespan_ns: None,
            },
        ];
        assert_eq!(from_yaml(&to_yaml(&profiles)).unwrap(), profiles);
    }

    #[test]
    fn reads_what_rosbag2_humble_wrote() {
        // From rosbag2's own cdr_test bag: history 3 (unknown) and depth 3.
        let text = "- history: 3\n  depth: 3\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false\n";
        let p = from_yaml(text).unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].history, History::KeepLast(3));
        assert_eq!(p[0].durability, Durability::TransientLocal);
        assert_eq!(p[0].deadline_ns, None);
    }

    #[test]
    fn reads_string_enums_and_rejects_non_lists() {
        let p = from_yaml("- history: keep_all\n  reliability: best_effort\n  durability: volatile\n").unwrap();
        assert_eq!((p[0].history, p[0].reliability), (History::KeepAll, Reliability::BestEffort));
        assert!(from_yaml("history: 1").is_err());
        assert!(from_yaml("[").is_err());
        assert!(from_yaml("").unwrap().is_empty());
    }
}
