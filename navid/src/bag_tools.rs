//! `navid bag cat | cut | recover`: reading, filtering and rewriting logs on top of navid_bag.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use navid_bag::{Bag, BagError, BagWriter, ScanReport, WriterOptions};

/// Which messages `cut` keeps: a log-time window in seconds after the first message, and topics.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
    /// Empty: every topic.
    pub topics: Vec<String>,
}

impl Selection {
    fn keeps_topic(&self, topic: &str) -> bool {
        self.topics.is_empty() || self.topics.iter().any(|t| t == topic)
    }
}

#[derive(Debug)]
pub struct CopyOutcome {
    /// What reading the input found (its damage included).
    pub input: ScanReport,
    pub written: u64,
    pub topics: Vec<(String, u64)>,
}

/// Copy the selected messages of `input` into a new, complete log at `output`, in log-time
/// order, with the channels' schemas and QoS metadata and the input's metadata records (the
/// `rosbag2` record is rewritten for the new contents).
pub fn copy(
    input: &Bag,
    output: &Path,
    selection: &Selection,
    options: &WriterOptions,
) -> Result<CopyOutcome, BagError> {
    let (report, messages) = input.read_messages();
    let start = messages.first().map(|m| m.log_time).unwrap_or(0);
    let to_ns = |s: f64| start.saturating_add((s.max(0.0) * 1e9) as u64);
    let (from, to) = (selection.from_s.map(to_ns).unwrap_or(0), selection.to_s.map(to_ns).unwrap_or(u64::MAX));
    let mut writer = BagWriter::create(output, options)?;
    let mut channel_map = BTreeMap::new();
    for ch in report.channels.values() {
        if selection.keeps_topic(&ch.topic) {
            let id = writer.add_channel_with_qos_yaml(
                &ch.topic,
                ch.type_name(),
                &ch.definition(),
                ch.qos_yaml().unwrap_or(""),
            )?;
            channel_map.insert(ch.id, id);
        }
    }
    let mut written = 0;
    for m in &messages {
        if m.log_time < from || m.log_time > to {
            continue;
        }
        if let Some(&id) = channel_map.get(&m.channel_id) {
            writer.write_raw(id, m.log_time, m.publish_time, &m.data)?;
            written += 1;
        }
    }
    for (name, entries) in &report.metadata {
        if name != "rosbag2" {
            writer.write_metadata(name, entries.clone())?;
        }
    }
    let summary = writer.finish()?;
    Ok(CopyOutcome { input: report, written, topics: summary.topics })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CatFormat {
    JsonLines,
    Yaml,
}

/// Print the messages of `topics` (all when empty): one JSON object per line (or a YAML
/// document each), decoded for types navid_msgs knows, byte counts for others. Numeric arrays
/// longer than 16 are abbreviated unless `full`.
pub fn cat(
    bag: &Bag,
    topics: &[String],
    format: CatFormat,
    full: bool,
    out: &mut dyn Write,
) -> std::io::Result<ScanReport> {
    let mut result = Ok(());
    let report = bag.scan(|ch, m| {
        if result.is_err() || !(topics.is_empty() || topics.contains(&ch.topic)) {
            return;
        }
        let mut record = serde_json::json!({
            "topic": ch.topic,
            "type": ch.type_name(),
            "log_time": m.log_time,
            "publish_time": m.publish_time,
            "sequence": m.sequence,
        });
        match navid_msgs::dynamic::decode_to_json(ch.type_name(), m.data) {
            Some(Ok(mut msg)) => {
                if !full {
                    navid_msgs::dynamic::abbreviate_arrays(&mut msg, 16);
                }
                record["message"] = msg;
            }
            Some(Err(e)) => record["error"] = format!("does not decode as {}: {e}", ch.type_name()).into(),
            None => record["cdr_bytes"] = m.data.len().into(),
        }
        result = match format {
            CatFormat::JsonLines => writeln!(out, "{record}"),
            CatFormat::Yaml => write!(out, "---\n{}", serde_yaml::to_string(&record).unwrap_or_default()),
        };
    });
    result.map(|()| report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::std_msgs::String as RosString;

    fn sample(path: &Path) {
        let mut w = BagWriter::create(path, &WriterOptions::default()).unwrap();
        let a = w.add_channel_for::<RosString>("/a", &[]).unwrap();
        let b = w.add_channel("/b", "x_msgs/msg/Y", "", &[]).unwrap();
        for i in 0..10u64 {
            w.write(a, i * 1_000_000_000, 0, &RosString { data: format!("m{i}") }).unwrap();
            w.write_raw(b, i * 1_000_000_000 + 1, 0, &[0, 1, 0, 0, 9]).unwrap();
        }
        w.write_metadata("episode", [("seed".into(), "7".into())].into()).unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn cut_keeps_window_topics_and_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let (src, dst) = (dir.path().join("in.mcap"), dir.path().join("out.mcap"));
        sample(&src);
        let sel = Selection { from_s: Some(2.0), to_s: Some(5.0), topics: vec!["/a".into()] };
        let outcome = copy(&Bag::open(&src).unwrap(), &dst, &sel, &WriterOptions::default()).unwrap();
        assert_eq!(outcome.written, 4, "messages at 2, 3, 4 and 5 s");
        let (report, messages) = Bag::open(&dst).unwrap().read_messages();
        assert!(report.damage.is_empty());
        assert_eq!(messages.len(), 4);
        assert_eq!(report.channels.len(), 1);
        assert!(report.metadata.iter().any(|(n, m)| n == "episode" && m["seed"] == "7"));
        assert_eq!(report.metadata.iter().filter(|(n, _)| n == "rosbag2").count(), 1);
    }

    #[test]
    fn cat_decodes_known_types_and_counts_bytes_of_others() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("in.mcap");
        sample(&src);
        let mut out = Vec::new();
        cat(&Bag::open(&src).unwrap(), &[], CatFormat::JsonLines, false, &mut out).unwrap();
        let lines: Vec<serde_json::Value> =
            String::from_utf8(out).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
        assert_eq!(lines.len(), 20);
        assert_eq!(lines[0]["message"]["data"], "m0");
        assert_eq!(lines[1]["cdr_bytes"], 5);
        assert_eq!(lines[1]["type"], "x_msgs/msg/Y");
    }
}
