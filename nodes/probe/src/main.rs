//! `image_probe`: a synthetic camera (`mode:=publish`) or a checking receiver (`mode:=receive`).
//! Glue only: the frame format and the checks are in the library.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use navid_msgs::image::{compress, PixelBuffer, PixelEncoding};
use navid_msgs::sensor_msgs::{CompressedImage, Image};
use navid_msgs::std_msgs::Header;
use navid_probe::{frame_payload, FrameChecker, Mode, ProbeParams};
use navid_ros::clock::wall_now;
use navid_ros::{ImageInput, ImageTransport, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<ProbeParams, _, _, _>("image_probe", run)
}

async fn run(node: RosNode<ProbeParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    match node.params().mode {
        Mode::Publish => publish(node).await,
        Mode::Receive => receive(node).await,
    }
}

async fn publish(mut node: RosNode<ProbeParams>) -> anyhow::Result<()> {
    let p = node.params().clone();
    let topic = node.resolve(&p.transport.topic(&p.topic))?;
    let qos = p.qos.profile(p.qos_depth as usize);
    let output = match p.transport {
        ImageTransport::Raw => Output::Raw(node.publisher::<Image>(&topic, &qos)?),
        ImageTransport::Compressed => Output::Png(node.publisher::<CompressedImage>(&topic, &qos)?),
    };
    let mut shutdown = node.shutdown();
    tokio::select! {
        _ = output.wait_for_subscription(node.inner()) => {}
        _ = tokio::time::sleep(Duration::from_secs_f64(p.wait_for_subscriber_s)) => {
            tracing::warn!("no subscriber on {topic} after {} s, publishing anyway", p.wait_for_subscriber_s);
        }
        _ = shutdown.wait() => return Ok(()),
    }
    // Matching is announced before the reliable reader has acknowledged our heartbeat.
    tokio::time::sleep(Duration::from_millis(300)).await;

    let count = p.frame_count();
    tracing::info!("publishing {count} {}x{} {} frames at {} Hz on {topic}", p.width, p.height, p.encoding, p.rate_hz);
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / p.rate_hz));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let bytes_per_pixel = p.frame_bytes() / (p.width * p.height) as usize;
    let mut sent = 0u64;
    for seq in 0..count {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = shutdown.wait() => break,
        }
        let header = Header::new(wall_now(), p.frame_id.clone());
        let data = frame_payload(p.seed as u64, seq, p.frame_bytes());
        match &output {
            Output::Raw(publisher) => {
                let image = Image {
                    header,
                    height: p.height as u32,
                    width: p.width as u32,
                    encoding: p.encoding.clone(),
                    is_bigendian: 0,
                    step: (p.width as usize * bytes_per_pixel) as u32,
                    data,
                };
                publisher.async_publish(image).await.map_err(|e| anyhow::anyhow!("publishing frame {seq}: {e:?}"))?;
            }
            Output::Png(publisher) => {
                let encoding = PixelEncoding::parse(&p.encoding)?;
                let buffer = PixelBuffer::new(p.width as u32, p.height as u32, encoding, data)?;
                let image = compress(&buffer, header, "png", 100)?;
                publisher.async_publish(image).await.map_err(|e| anyhow::anyhow!("publishing frame {seq}: {e:?}"))?;
            }
        }
        sent += 1;
    }
    // Stay a moment so a reliable reader can get repairs of the last frames.
    tokio::select! {
        _ = tokio::time::sleep(Duration::from_secs(2)) => {}
        _ = shutdown.wait() => {}
    }
    tracing::info!("published {sent} of {count} frames");
    Ok(())
}

/// The publisher of either transport.
enum Output {
    Raw(navid_ros::Publisher<Image>),
    Png(navid_ros::Publisher<CompressedImage>),
}

impl Output {
    async fn wait_for_subscription(&self, node: &navid_ros::ros2_client::Node) {
        match self {
            Output::Raw(p) => p.wait_for_subscription(node).await,
            Output::Png(p) => p.wait_for_subscription(node).await,
        }
    }
}

async fn receive(mut node: RosNode<ProbeParams>) -> anyhow::Result<()> {
    let p = node.params().clone();
    let input = ImageInput::subscribe(&mut node, &p.topic, p.transport, &p.qos.profile(p.qos_depth as usize))?;
    let topic = input.topic().to_string();
    let mut checker = FrameChecker::new(&p, topic.clone());
    // With an expected count, allow time for discovery and a slow start before giving up.
    let limit = if p.expected_count > 0 { p.duration_s + p.wait_for_subscriber_s + 10.0 } else { p.duration_s };
    let deadline = tokio::time::sleep(Duration::from_secs_f64(limit));
    let mut shutdown = node.shutdown();
    tokio::pin!(deadline);
    tracing::info!("receiving on {topic} for up to {limit} s");
    let mut malformed_reported = false;
    loop {
        tokio::select! {
            item = input.next() => {
                let arrival = wall_now().to_secs_f64();
                match item {
                    Ok(image) => checker.on_frame(&image.pixels.data, image.header.stamp.to_secs_f64(), arrival),
                    Err(e) => {
                        // A malformed frame counts as corrupt; say so once, not per frame.
                        if !std::mem::replace(&mut malformed_reported, true) {
                            tracing::warn!("{e}");
                        }
                        checker.on_frame(&[], arrival, arrival);
                    }
                }
                if p.expected_count > 0 && checker.received() >= p.expected_count as u64 {
                    break;
                }
            }
            _ = &mut deadline => break,
            _ = shutdown.wait() => break,
        }
    }
    let report = checker.finish();
    tracing::info!(
        "received {} frames ({} corrupt, {} out of order, {} missing), latency p50 {:.2} ms p95 {:.2} ms, {:.1} frames/s, {:.1} MiB/s",
        report.received, report.corrupt, report.out_of_order, report.missing,
        report.latency_ms_p50, report.latency_ms_p95, report.frames_per_s, report.mib_per_s
    );
    if !p.report_path.is_empty() {
        let json = serde_json::to_string_pretty(&report)?;
        std::fs::write(&p.report_path, json).with_context(|| format!("writing report {}", p.report_path))?;
    }
    let short = p.expected_count > 0 && report.received < p.expected_count as u64;
    if report.corrupt + report.out_of_order + report.missing > 0 || short {
        bail!("the image stream on {topic} was not intact (expected {} frames)", p.expected_count);
    }
    Ok(())
}
