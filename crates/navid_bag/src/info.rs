//! `navid bag info`: what a log holds, laid out like `ros2 bag info`.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::reader::{Bag, ScanReport};

#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub topic: String,
    pub type_name: String,
    pub encoding: String,
    pub count: u64,
    pub first_ns: u64,
    pub last_ns: u64,
}

impl TopicInfo {
    /// Mean message rate between the first and the last message (0 with fewer than two).
    pub fn frequency_hz(&self) -> f64 {
        if self.count < 2 || self.last_ns <= self.first_ns {
            return 0.0;
        }
        (self.count - 1) as f64 / ((self.last_ns - self.first_ns) as f64 * 1e-9)
    }
}

#[derive(Debug, Clone)]
pub struct BagInfo {
    pub report: ScanReport,
    pub topics: Vec<TopicInfo>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
}

impl BagInfo {
    pub fn of(bag: &Bag) -> BagInfo {
        let mut per_channel: BTreeMap<u16, TopicInfo> = BTreeMap::new();
        let (mut start, mut end) = (None::<u64>, None::<u64>);
        let report = bag.scan(|ch, m| {
            let t = per_channel.entry(ch.id).or_insert_with(|| TopicInfo {
                topic: ch.topic.clone(),
                type_name: ch.type_name().to_string(),
                encoding: ch.message_encoding.clone(),
                count: 0,
                first_ns: m.log_time,
                last_ns: m.log_time,
            });
            t.count += 1;
            t.first_ns = t.first_ns.min(m.log_time);
            t.last_ns = t.last_ns.max(m.log_time);
            start = Some(start.map_or(m.log_time, |s| s.min(m.log_time)));
            end = Some(end.map_or(m.log_time, |e| e.max(m.log_time)));
        });
        // Channels without messages are listed too, with count 0.
        for ch in report.channels.values() {
            per_channel.entry(ch.id).or_insert_with(|| TopicInfo {
                topic: ch.topic.clone(),
                type_name: ch.type_name().to_string(),
                encoding: ch.message_encoding.clone(),
                count: 0,
                first_ns: 0,
                last_ns: 0,
            });
        }
        let mut topics: Vec<TopicInfo> = per_channel.into_values().collect();
        topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        BagInfo { report, topics, start_ns: start, end_ns: end }
    }

    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.count).sum()
    }

    pub fn render(&self, file: &str) -> String {
        let r = &self.report;
        let mut out = String::new();
        let duration = match (self.start_ns, self.end_ns) {
            (Some(s), Some(e)) => e - s,
            _ => 0,
        };
        let compression = r
            .compressions
            .iter()
            .map(|c| if c.is_empty() { "none" } else { c.as_str() })
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(out, "Files:             {file}");
        let _ = writeln!(out, "Bag size:          {}", human_bytes(r.file_size));
        let _ = writeln!(out, "Storage id:        mcap (profile '{}', written by '{}')", r.profile, r.library);
        let _ = writeln!(out, "Duration:          {}.{:09}s", duration / 1_000_000_000, duration % 1_000_000_000);
        if let (Some(s), Some(e)) = (self.start_ns, self.end_ns) {
            let _ = writeln!(out, "Start:             {} ({}.{:09})", utc(s), s / 1_000_000_000, s % 1_000_000_000);
            let _ = writeln!(out, "End:               {} ({}.{:09})", utc(e), e / 1_000_000_000, e % 1_000_000_000);
        }
        let _ = writeln!(out, "Messages:          {}", self.message_count());
        let _ = writeln!(
            out,
            "Chunks:            {} ({}), summary {}",
            r.chunks,
            if compression.is_empty() { "-".to_string() } else { compression },
            if r.has_summary { "present" } else { "absent" }
        );
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            let label = if i == 0 { "Topic information: " } else { "                   " };
            let _ = writeln!(
                out,
                "{label}Topic: {:width$} | Type: {} | Count: {} | Frequency: {:.2} Hz | Serialization Format: {}",
                t.topic,
                if t.type_name.is_empty() { "(no schema)" } else { &t.type_name },
                t.count,
                t.frequency_hz(),
                t.encoding
            );
        }
        for (name, entries) in &r.metadata {
            let keys = entries.keys().cloned().collect::<Vec<_>>().join(", ");
            let _ = writeln!(out, "Metadata:          {name} ({keys})");
        }
        for d in &r.damage {
            let _ = writeln!(out, "DAMAGE:            {d}");
        }
        out
    }
}

pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit < UNITS.len() - 1 {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// `YYYY-MM-DD hh:mm:ss.nnnnnnnnn UTC` from nanoseconds since the Unix epoch.
pub fn utc(ns: u64) -> String {
    let secs = (ns / 1_000_000_000) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}.{:09} UTC",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        ns % 1_000_000_000
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00.000000000 UTC");
        assert_eq!(utc(1_697_521_620_031_724_098), "2023-10-17 05:47:00.031724098 UTC");
        assert_eq!(utc(951_782_400_000_000_000), "2000-02-29 00:00:00.000000000 UTC");
    }

    #[test]
    fn sizes_and_rates() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3 * 1024 * 1024 / 2), "1.5 MiB");
        let t = TopicInfo {
            topic: "/t".into(),
            type_name: String::new(),
            encoding: "cdr".into(),
            count: 11,
            first_ns: 0,
            last_ns: 2_500_000_000,
        };
        assert!((t.frequency_hz() - 4.0).abs() < 1e-9);
    }
}
