//! `record_node`: records topics of any type to MCAP. Glue only: discovery and raw DDS
//! subscriptions feed the library's `Recorder`.

use std::collections::{BTreeMap, HashSet};
use std::process::ExitCode;
use std::time::Duration;

use futures::StreamExt;
use navid_bag::qos::{Durability, History, OfferedQos, Reliability};
use navid_record::{RecordParams, Recorder};
use navid_ros::raw::RawPayload;
use navid_ros::RosNode;
use tokio::sync::mpsc;

fn main() -> ExitCode {
    navid_ros::run_node::<RecordParams, _, _, _>("record_node", run)
}

struct Received {
    topic: usize,
    receive_ns: u64,
    payload: RawPayload,
}

async fn run(mut node: RosNode<RecordParams>) -> anyhow::Result<()> {
    let p = node.params().clone();
    let mut recorder = Recorder::new(p.clone())?;
    tracing::info!(
        "recording to {} ({})",
        p.output,
        if p.topics.is_empty() { "all topics".to_string() } else { p.topics.join(", ") }
    );
    let (tx, mut rx) = mpsc::unbounded_channel::<Received>();
    let mut subscribed: HashSet<(String, String)> = HashSet::new();
    let mut discovery = tokio::time::interval(Duration::from_secs_f64(p.discovery_period_s));
    let mut flush = tokio::time::interval(Duration::from_secs_f64(p.flush_period_s));
    let mut shutdown = node.shutdown();
    loop {
        tokio::select! {
            _ = discovery.tick() => subscribe_new(&mut node, &p, &mut recorder, &mut subscribed, &tx)?,
            Some(msg) = rx.recv() => recorder.write(msg.topic, msg.receive_ns, &msg.payload)?,
            _ = flush.tick() => recorder.flush()?,
            _ = shutdown.wait() => break,
        }
    }
    // Everything received before the signal goes into the file.
    while let Ok(msg) = rx.try_recv() {
        recorder.write(msg.topic, msg.receive_ns, &msg.payload)?;
    }
    let summary = recorder.finish()?;
    let files = summary.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ");
    tracing::info!("recorded {} messages to {files}", summary.messages);
    Ok(())
}

/// Subscribe every newly discovered topic the parameters accept.
fn subscribe_new(
    node: &mut RosNode<RecordParams>,
    p: &RecordParams,
    recorder: &mut Recorder,
    subscribed: &mut HashSet<(String, String)>,
    tx: &mpsc::UnboundedSender<Received>,
) -> anyhow::Result<()> {
    let mut by_topic: BTreeMap<(String, String), Vec<navid_ros::node::DiscoveredPublisher>> = BTreeMap::new();
    for publisher in node.discovered_publishers() {
        by_topic.entry((publisher.topic.clone(), publisher.ros_type.clone())).or_default().push(publisher);
    }
    for ((topic, ros_type), publishers) in by_topic {
        if subscribed.contains(&(topic.clone(), ros_type.clone())) || !p.accepts(&topic, &ros_type) {
            continue;
        }
        let all_reliable = publishers.iter().all(|p| p.reliable);
        let offered: Vec<OfferedQos> = publishers
            .iter()
            .map(|p| OfferedQos {
                reliability: if p.reliable { Reliability::Reliable } else { Reliability::BestEffort },
                durability: if p.transient_local { Durability::TransientLocal } else { Durability::Volatile },
                history: History::KeepLast(10),
                deadline_ns: None,
                lifespan_ns: None,
            })
            .collect();
        let reader = node.raw_subscription(&topic, &ros_type, &p.subscription_qos(all_reliable))?;
        let index = recorder.add_topic(&topic, &ros_type, offered);
        tracing::info!("recording {topic} ({ros_type}, {})", if all_reliable { "reliable" } else { "best effort" });
        subscribed.insert((topic.clone(), ros_type));
        let tx = tx.clone();
        let clock = node.clock().clone();
        tokio::spawn(async move {
            let stream = reader.as_async_stream();
            futures::pin_mut!(stream);
            while let Some(item) = stream.next().await {
                match item {
                    Ok(change) => {
                        let receive_ns = u64::try_from(clock.now().to_nanos()).unwrap_or(0);
                        if tx.send(Received { topic: index, receive_ns, payload: change.sample }).is_err() {
                            return;
                        }
                    }
                    Err(e) => tracing::warn!("{topic}: dropped an unreadable sample: {e}"),
                }
            }
        });
    }
    Ok(())
}
