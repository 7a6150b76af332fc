//! `replay_node`: publishes the channels of an MCAP log on DDS, raw, with their recorded QoS.
//! Glue only: what to publish and when comes from the library's plan.

use std::collections::{BTreeMap, BTreeSet};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context};
use futures::StreamExt;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::rosgraph_msgs::Clock;
use navid_replay::{due_after, leading_stamp, load, ReplayParams};
use navid_ros::raw::RawPayload;
use navid_ros::ros2_client::dds::rustdds::{self, StatusEvented};
use navid_ros::{qos, RosNode};
use tokio::sync::mpsc;
use tokio::time::Instant;

fn main() -> ExitCode {
    navid_ros::run_node::<ReplayParams, _, _, _>("replay_node", run)
}

type Stamp = (i32, u32);

/// How long the end of a replay waits for reliable readers to acknowledge the last messages.
const ACK_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the readers get to finish matching after every writer has matched one.
const MATCH_SETTLE: Duration = Duration::from_millis(300);

async fn run(mut node: RosNode<ReplayParams>) -> anyhow::Result<()> {
    let p = node.params().clone();
    let (report, plan) = load(&p)?;
    for d in &report.damage {
        tracing::error!("{}: {d}", p.bag);
    }
    tracing::info!("replaying {} messages on {} topics from {}", plan.schedule.len(), plan.topics.len(), p.bag);

    let mut writers = Vec::new();
    for t in &plan.topics {
        writers.push(node.raw_publisher(&t.topic, &t.ros_type, &t.qos)?);
    }
    // Shared with the pacing task of timed playback.
    let clock = if p.publish_clock { Some(Arc::new(node.publisher::<Clock>("/clock", &qos::clock())?)) } else { None };
    let mut stamps = if p.lockstep() { Some(subscribe_outputs(&mut node, &p).await?) } else { None };

    // Wait until each writer has matched a reader (or the wait is over): a reliable writer then
    // keeps every sample until that reader acknowledged it. In lockstep this matters for the
    // inputs' companions too (a CameraInfo lost to discovery stalls the first frame).
    let deadline = Instant::now() + Duration::from_secs_f64(p.wait_for_subscribers_s);
    let mut matched: Vec<bool> = vec![false; plan.topics.len()];
    while Instant::now() < deadline && !matched.iter().all(|m| *m) {
        for (writer, done) in writers.iter().zip(matched.iter_mut()) {
            while let Some(status) = writer.try_recv_status() {
                if let rustdds::dds::statusevents::DataWriterStatus::PublicationMatched { current, .. } = status {
                    *done |= current.count() > 0;
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    if let Some(i) = matched.iter().position(|m| !m) {
        tracing::info!(
            "no subscriber on {} after {} s: replaying anyway",
            plan.topics[i].topic,
            p.wait_for_subscribers_s
        );
    } else {
        // A writer's match can come before its reader's: a first sample sent at once may reach a
        // reader that does not know the writer yet, and a volatile reader never asks for it again.
        tokio::time::sleep(MATCH_SETTLE).await;
    }

    let mut shutdown = node.shutdown();
    let mut published = 0u64;
    let mut skipped = 0u64;
    let mut loop_offset_ns = 0u64;
    let span_ns = plan.schedule.last().map(|(_, m)| m.log_time.saturating_sub(plan.start_ns)).unwrap_or(0);
    'playback: loop {
        let t0 = Instant::now();
        let clock_task = match (&clock, p.as_fast_as_possible || p.lockstep()) {
            (Some(publisher), false) => Some(tokio::spawn(pace_clock(
                Arc::clone(publisher),
                plan.start_ns + loop_offset_ns,
                p.rate,
                p.clock_frequency_hz,
            ))),
            _ => None,
        };
        // Lockstep: an input's answer is awaited just before the next input logged later goes
        // out. Everything between the two is published first: the messages logged at the same
        // instant (a camera frame's CameraInfo) and the ones logged after it (the odometry
        // that tells a node no earlier pose is still coming).
        let mut awaiting: Option<(u64, Stamp, String)> = None;
        for (index, msg) in &plan.schedule {
            if shutdown.is_requested() {
                break 'playback;
            }
            if let (Some(stamps), Some((log_time, stamp, input))) = (stamps.as_mut(), awaiting.as_ref()) {
                if msg.log_time > *log_time && p.is_lockstep_input(&plan.topics[*index].topic) {
                    stamps.wait_for(*stamp, input, &p, &mut shutdown).await?;
                    awaiting = None;
                }
            }
            if !p.as_fast_as_possible && !p.lockstep() {
                tokio::select! {
                    _ = tokio::time::sleep_until(t0 + due_after(plan.start_ns, msg.log_time, p.rate)) => {}
                    _ = shutdown.wait() => break 'playback,
                }
            } else if let Some(c) = &clock {
                c.publish(Clock { clock: Time::from_nanos((msg.log_time + loop_offset_ns) as i64) })
                    .map_err(|e| anyhow::anyhow!("publishing /clock: {e:?}"))?;
            }
            let payload = match RawPayload::from_cdr(&msg.data) {
                Ok(payload) => payload,
                Err(e) => {
                    if skipped == 0 {
                        tracing::warn!("{}: message skipped: {e}", plan.topics[*index].topic);
                    }
                    skipped += 1;
                    continue;
                }
            };
            let topic = &plan.topics[*index].topic;
            writers[*index]
                .async_write(payload, None)
                .await
                .map_err(|e| anyhow::anyhow!("publishing on {topic}: {e:?}"))?;
            published += 1;
            if let Some(stamps) = stamps.as_mut() {
                if p.is_lockstep_input(topic) {
                    let stamp = leading_stamp(&msg.data).context("a lockstep input has no header stamp")?;
                    if let Some((_, earlier, input)) = awaiting.replace((msg.log_time, stamp, topic.clone())) {
                        stamps.wait_for(earlier, &input, &p, &mut shutdown).await?;
                    }
                }
            }
        }
        if let (Some(stamps), Some((_, stamp, input))) = (stamps.as_mut(), awaiting.take()) {
            stamps.wait_for(stamp, &input, &p, &mut shutdown).await?;
        }
        if let Some(task) = clock_task {
            task.abort();
        }
        if !p.loop_playback {
            break;
        }
        loop_offset_ns += span_ns + 1;
    }
    // Before the writers go away, let every reliable reader acknowledge what it was sent.
    for (writer, topic) in writers.iter().zip(&plan.topics) {
        tokio::select! {
            acked = tokio::time::timeout(ACK_TIMEOUT, writer.async_wait_for_acknowledgments()) => {
                if !matches!(acked, Ok(Ok(true))) {
                    tracing::warn!("{}: not every reader acknowledged the replay within {ACK_TIMEOUT:?}", topic.topic);
                }
            }
            _ = shutdown.wait() => break,
        }
    }
    tracing::info!("replayed {published} messages");
    if skipped > 0 || !report.damage.is_empty() {
        bail!("{} damaged places and {skipped} unpublishable messages of {} were skipped", report.damage.len(), p.bag);
    }
    Ok(())
}

/// Publish the bag's time on /clock at a fixed frequency while playing at `rate`.
async fn pace_clock(publisher: Arc<navid_ros::Publisher<Clock>>, start_ns: u64, rate: f64, frequency_hz: f64) {
    let t0 = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / frequency_hz));
    loop {
        tick.tick().await;
        let now = start_ns + (t0.elapsed().as_secs_f64() * rate * 1e9) as u64;
        let _ = publisher.publish(Clock { clock: Time::from_nanos(now as i64) });
    }
}

/// Stamps seen on each lockstep output topic.
struct OutputStamps {
    topics: Vec<String>,
    rx: mpsc::UnboundedReceiver<(usize, Stamp)>,
    seen: BTreeMap<usize, BTreeSet<Stamp>>,
}

impl OutputStamps {
    /// Wait until every output topic delivered `stamp`.
    async fn wait_for(
        &mut self,
        stamp: Stamp,
        input: &str,
        p: &ReplayParams,
        shutdown: &mut navid_ros::Shutdown,
    ) -> anyhow::Result<()> {
        let deadline = Instant::now() + Duration::from_secs_f64(p.lockstep_timeout_s);
        loop {
            let missing: Vec<usize> =
                (0..self.topics.len()).filter(|i| !self.seen.get(i).is_some_and(|s| s.contains(&stamp))).collect();
            if missing.is_empty() {
                for set in self.seen.values_mut() {
                    set.retain(|s| *s > stamp);
                }
                return Ok(());
            }
            tokio::select! {
                got = self.rx.recv() => match got {
                    Some((i, s)) => { self.seen.entry(i).or_default().insert(s); }
                    None => bail!("lockstep: output subscriptions ended"),
                },
                _ = tokio::time::sleep_until(deadline) => {
                    let names: Vec<&str> = missing.iter().map(|&i| self.topics[i].as_str()).collect();
                    bail!("lockstep: no message stamped {}.{:09} on {} within {} s of the input on {input}", stamp.0, stamp.1, names.join(", "), p.lockstep_timeout_s);
                }
                _ = shutdown.wait() => bail!("stopped while waiting for lockstep outputs"),
            }
        }
    }
}

/// Subscribe every lockstep output, its type taken from the publisher that announces it.
async fn subscribe_outputs(node: &mut RosNode<ReplayParams>, p: &ReplayParams) -> anyhow::Result<OutputStamps> {
    let (tx, rx) = mpsc::unbounded_channel();
    let mut topics = Vec::new();
    for (i, name) in p.lockstep_outputs.iter().enumerate() {
        let resolved = node.resolve(name)?;
        let deadline = Instant::now() + Duration::from_secs_f64(p.wait_for_subscribers_s.max(p.lockstep_timeout_s));
        let ros_type = loop {
            if let Some(found) = node.discovered_publishers().into_iter().find(|d| d.topic == resolved) {
                break found.ros_type;
            }
            if Instant::now() > deadline {
                bail!("lockstep: nothing publishes {resolved}");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        let reader = node.raw_subscription(&resolved, &ros_type, &qos::reliable(1000))?;
        let tx = tx.clone();
        tokio::spawn(async move {
            let stream = reader.as_async_stream();
            futures::pin_mut!(stream);
            while let Some(Ok(change)) = stream.next().await {
                if let Some(stamp) = leading_stamp(&change.sample.to_cdr()) {
                    if tx.send((i, stamp)).is_err() {
                        return;
                    }
                }
            }
        });
        topics.push(resolved);
    }
    Ok(OutputStamps { topics, rx, seen: BTreeMap::new() })
}
