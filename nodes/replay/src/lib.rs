//! The logic of `replay_node`: which messages to publish, when, with which QoS, and — in
//! lockstep mode — which outputs to wait for before the next input.
//!
//! Lockstep: after each message on an input topic (all topics when `lockstep_inputs` is empty)
//! and the other messages logged at the same instant (a frame's CameraInfo, odometry), the
//! replayer waits until every `lockstep_outputs` topic has delivered a message stamped with
//! that input's stamp. Stamps are read from the first 8 bytes of the CDR body, which is where
//! any message that starts with a std_msgs/Header keeps its stamp (Image, Odometry, Path, ...).
//! With nodes that are pure functions of their inputs, replay -> nodes -> record then gives the
//! same output bytes on every run.

use navid_bag::qos::{Durability, History, Reliability};
use navid_bag::{Bag, BagError, ChannelInfo, OfferedQos, OwnedMessage, ScanReport};
use navid_ros::params::{require_period, require_rate, require_within, MAX_PERIOD_S};
use navid_ros::qos::reliable;
use navid_ros::{require, NodeParameters, ParamError, QosProfile};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayParams {
    pub bag: String,
    /// Playback speed factor (2.0: twice as fast).
    pub rate: f64,
    /// Skip this many seconds from the first message.
    pub start_offset_s: f64,
    /// Play this many seconds (0: to the end).
    pub duration_s: f64,
    #[serde(rename = "loop")]
    pub loop_playback: bool,
    /// Only these topics (empty: all); names as in the bag, before remapping.
    pub topics: Vec<String>,
    pub exclude_topics: Vec<String>,
    /// Publish rosgraph_msgs/Clock with the bag's time on /clock (for use_sim_time nodes).
    pub publish_clock: bool,
    pub clock_frequency_hz: f64,
    /// Publish as fast as possible instead of at the recorded pace.
    pub as_fast_as_possible: bool,
    /// Wait this long for subscribers before the first message.
    pub wait_for_subscribers_s: f64,
    /// Lockstep: topics whose messages are inputs to wait on (empty: every topic).
    pub lockstep_inputs: Vec<String>,
    /// Lockstep: output topics that must answer each input; empty turns lockstep off.
    pub lockstep_outputs: Vec<String>,
    pub lockstep_timeout_s: f64,
}

impl Default for ReplayParams {
    fn default() -> Self {
        ReplayParams {
            bag: String::new(),
            rate: 1.0,
            start_offset_s: 0.0,
            duration_s: 0.0,
            loop_playback: false,
            topics: Vec::new(),
            exclude_topics: Vec::new(),
            publish_clock: false,
            clock_frequency_hz: 100.0,
            as_fast_as_possible: false,
            wait_for_subscribers_s: 1.0,
            lockstep_inputs: Vec::new(),
            lockstep_outputs: Vec::new(),
            lockstep_timeout_s: 5.0,
        }
    }
}

impl NodeParameters for ReplayParams {
    fn validate(&self) -> Result<(), ParamError> {
        require(!self.bag.is_empty(), "bag", &self.bag, "must name the .mcap file to replay")?;
        require_within("rate", self.rate, 1e-3, 1000.0)?;
        require_within("start_offset_s", self.start_offset_s, 0.0, 1e9)?;
        require_within("duration_s", self.duration_s, 0.0, 1e9)?;
        require_rate("clock_frequency_hz", self.clock_frequency_hz)?;
        require_within("wait_for_subscribers_s", self.wait_for_subscribers_s, 0.0, MAX_PERIOD_S)?;
        require_period("lockstep_timeout_s", self.lockstep_timeout_s)
    }
}

impl ReplayParams {
    pub fn lockstep(&self) -> bool {
        !self.lockstep_outputs.is_empty()
    }

    fn plays(&self, topic: &str) -> bool {
        (self.topics.is_empty() || self.topics.iter().any(|t| t == topic))
            && !self.exclude_topics.iter().any(|t| t == topic)
    }

    pub fn is_lockstep_input(&self, topic: &str) -> bool {
        self.lockstep_inputs.is_empty() || self.lockstep_inputs.iter().any(|t| t == topic)
    }
}

/// A topic to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTopic {
    pub topic: String,
    pub ros_type: String,
    pub qos: QosProfile,
}

/// What to publish: topics, and messages in log-time order as (topic index, message).
#[derive(Debug, Clone)]
pub struct ReplayPlan {
    pub topics: Vec<PlannedTopic>,
    pub schedule: Vec<(usize, OwnedMessage)>,
    /// Log time of the first message of the window (the pacing origin).
    pub start_ns: u64,
}

/// The QoS to publish a recorded channel with: its first offered profile (rosbag2 does the
/// same), rclcpp's default when the bag has none. Lockstep and as-fast-as-possible replays
/// publish reliably with a deep history (1000), so that a burst does not overwrite samples a
/// reader has not acknowledged yet; best-effort subscribers still match.
pub fn publish_qos(channel: &ChannelInfo, lossless: bool) -> QosProfile {
    let offered = channel.offered_qos().ok().and_then(|q| q.into_iter().next()).unwrap_or_default();
    to_profile(&offered, lossless)
}

fn to_profile(q: &OfferedQos, force_reliable: bool) -> QosProfile {
    use navid_ros::ros2_client::qos::{Durability as D, History as H, Reliability as R};
    let mut p = reliable(10);
    p.reliability = match (q.reliability, force_reliable) {
        (Reliability::BestEffort, false) => R::BestEffort,
        _ => reliable(10).reliability,
    };
    p.durability = match q.durability {
        Durability::TransientLocal => D::TransientLocal,
        Durability::Volatile => D::Volatile,
    };
    p.history = match q.history {
        History::KeepLast(d) => H::KeepLast { depth: (d as usize).max(if force_reliable { 1000 } else { 1 }) },
        History::KeepAll => H::KeepAll,
    };
    p
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("opening the log (parameter 'bag' = '{path}'): {source}")]
    Open { path: String, source: BagError },
}

/// Read the log named by `bag` (every intact message; the damage is in the report) and plan its
/// playback.
pub fn load(params: &ReplayParams) -> Result<(ScanReport, ReplayPlan), ReplayError> {
    let bag = Bag::open(&params.bag).map_err(|source| ReplayError::Open { path: params.bag.clone(), source })?;
    let (report, messages) = bag.read_messages();
    let plan = plan(&report, messages, params);
    Ok((report, plan))
}

/// Select and order the messages of a bag according to the parameters.
pub fn plan(report: &ScanReport, messages: Vec<OwnedMessage>, params: &ReplayParams) -> ReplayPlan {
    let mut topics = Vec::new();
    let mut index_of = std::collections::BTreeMap::new();
    for ch in report.channels.values() {
        if params.plays(&ch.topic) && !ch.type_name().is_empty() {
            index_of.insert(ch.id, topics.len());
            topics.push(PlannedTopic {
                topic: ch.topic.clone(),
                ros_type: ch.type_name().to_string(),
                qos: publish_qos(ch, params.lockstep()),
            });
        }
    }
    let first = messages.iter().map(|m| m.log_time).min().unwrap_or(0);
    let start_ns = first.saturating_add((params.start_offset_s * 1e9) as u64);
    let end_ns =
        if params.duration_s > 0.0 { start_ns.saturating_add((params.duration_s * 1e9) as u64) } else { u64::MAX };
    let mut schedule: Vec<(usize, OwnedMessage)> = messages
        .into_iter()
        // Half-open: `duration_s` of playback ends just before start + duration.
        .filter(|m| m.log_time >= start_ns && m.log_time < end_ns)
        .filter_map(|m| index_of.get(&m.channel_id).map(|&i| (i, m)))
        .collect();
    schedule.sort_by_key(|(_, m)| m.log_time);
    ReplayPlan { topics, schedule, start_ns }
}

/// Wall-clock offset at which a message is due, for the recorded pace at `rate`.
pub fn due_after(start_ns: u64, log_time_ns: u64, rate: f64) -> std::time::Duration {
    std::time::Duration::from_secs_f64(log_time_ns.saturating_sub(start_ns) as f64 * 1e-9 / rate)
}

/// The stamp of a CDR message that starts with a std_msgs/Header (see the module docs).
pub fn leading_stamp(cdr: &[u8]) -> Option<(i32, u32)> {
    let b = cdr.get(4..12)?;
    let big_endian = cdr.get(1) == Some(&0);
    Some(if big_endian {
        (i32::from_be_bytes([b[0], b[1], b[2], b[3]]), u32::from_be_bytes([b[4], b[5], b[6], b[7]]))
    } else {
        (i32::from_le_bytes([b[0], b[1], b[2], b[3]]), u32::from_le_bytes([b[4], b[5], b[6], b[7]]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_bag::{Bag, BagWriter, WriterOptions};
    use navid_msgs::std_msgs::String as RosString;

    fn bag(dir: &std::path::Path) -> (ScanReport, Vec<OwnedMessage>) {
        let path = dir.join("b.mcap");
        let mut w = BagWriter::create(&path, &WriterOptions::default()).unwrap();
        let best_effort = OfferedQos { reliability: Reliability::BestEffort, ..OfferedQos::default() };
        let a = w.add_channel_for::<RosString>("/a", &[best_effort]).unwrap();
        let b = w.add_channel_for::<RosString>("/b", &[]).unwrap();
        for i in 0..10u64 {
            w.write(
                if i % 2 == 0 { a } else { b },
                1_000_000_000 + i * 500_000_000,
                0,
                &RosString { data: i.to_string() },
            )
            .unwrap();
        }
        w.finish().unwrap();
        Bag::open(&path).unwrap().read_messages()
    }

    #[test]
    fn window_and_topic_selection() {
        let dir = tempfile::tempdir().unwrap();
        let (report, messages) = bag(dir.path());
        let params = ReplayParams {
            bag: "x".into(),
            start_offset_s: 1.0,
            duration_s: 2.0,
            exclude_topics: vec!["/b".into()],
            ..Default::default()
        };
        let p = plan(&report, messages, &params);
        assert_eq!(p.topics.len(), 1);
        let times: Vec<u64> = p.schedule.iter().map(|(_, m)| m.log_time).collect();
        assert_eq!(times, vec![2_000_000_000, 3_000_000_000]);
        assert_eq!(p.start_ns, 2_000_000_000);
    }

    #[test]
    fn recorded_qos_is_kept_unless_lockstep_needs_reliability() {
        use navid_ros::ros2_client::qos::Reliability as R;
        let dir = tempfile::tempdir().unwrap();
        let (report, messages) = bag(dir.path());
        let normal = plan(&report, messages.clone(), &ReplayParams { bag: "x".into(), ..Default::default() });
        let a = normal.topics.iter().find(|t| t.topic == "/a").unwrap();
        assert_eq!(a.qos.reliability, R::BestEffort);
        let lockstep = plan(
            &report,
            messages,
            &ReplayParams { bag: "x".into(), lockstep_outputs: vec!["/out".into()], ..Default::default() },
        );
        let a = lockstep.topics.iter().find(|t| t.topic == "/a").unwrap();
        assert!(matches!(a.qos.reliability, R::Reliable { .. }));
    }

    #[test]
    fn pacing_and_stamps() {
        assert_eq!(due_after(1_000, 1_000 + 2_000_000_000, 2.0), std::time::Duration::from_secs(1));
        assert_eq!(leading_stamp(&[0, 1, 0, 0, 3, 0, 0, 0, 9, 0, 0, 0]), Some((3, 9)));
        assert_eq!(leading_stamp(&[0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 9]), Some((3, 9)));
        assert_eq!(leading_stamp(&[0, 1, 0, 0]), None);
    }
}
