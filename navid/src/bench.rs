//! `navid bench dds`: image throughput and latency between two processes over loopback DDS.
//!
//! Each case starts an `image_probe` receiver and publisher pair (reliable QoS) in a domain of
//! its own, once at camera rate (30 Hz: latency) and once as fast as the publisher can go
//! (throughput), and reads the receiver's JSON report. Figures print as a Markdown table.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use navid_probe::ReceiveReport;

use crate::executables::{locate, node_kind};

/// Image sizes of the benchmark: the default sim camera, VGA and 720p.
pub const IMAGE_SIZES: &[(u32, u32)] = &[(160, 120), (640, 480), (1280, 720)];

#[derive(Debug, Clone)]
pub struct DdsCase {
    pub width: u32,
    pub height: u32,
    pub rate_hz: f64,
    pub seconds: f64,
}

#[derive(Debug, Clone)]
pub struct DdsResult {
    pub case: DdsCase,
    pub report: ReceiveReport,
}

/// Run one publisher/receiver pair and return the receiver's report.
pub fn run_dds_case(case: &DdsCase, domain_id: u16, scratch: &Path) -> Result<DdsResult> {
    let probe = locate(node_kind("probe").context("probe node kind")?)?;
    let report_path = scratch.join(format!("dds_{}x{}_{}.json", case.width, case.height, case.rate_hz));
    let _ = std::fs::remove_file(&report_path);
    let expected = ((case.rate_hz * case.seconds).round() as u64).max(1);
    let common = |mode: &str, name: &str| {
        let mut cmd = Command::new(&probe);
        cmd.env("ROS_DOMAIN_ID", domain_id.to_string())
            .env("ROS_LOCALHOST_ONLY", "1")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .args(["--ros-args", "-r", &format!("__node:={name}"), "-p", &format!("mode:={mode}")])
            .args(["-p", &format!("width:={}", case.width), "-p", &format!("height:={}", case.height)])
            .args(["-p", &format!("rate_hz:={}", case.rate_hz), "-p", &format!("duration_s:={}", case.seconds)]);
        cmd
    };
    let receiver = common("receive", "bench_rx")
        .args(["-p", &format!("expected_count:={expected}"), "-p", &format!("report_path:={}", report_path.display())])
        .spawn()
        .context("starting the receiver")?;
    std::thread::sleep(Duration::from_millis(300));
    let publisher = common("publish", "bench_tx").output().context("running the publisher")?;
    let received = receiver.wait_with_output().context("waiting for the receiver")?;
    if !publisher.status.success() {
        bail!("publisher failed: {}", String::from_utf8_lossy(&publisher.stderr));
    }
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("receiver wrote no report: {}", String::from_utf8_lossy(&received.stderr)))?;
    let report: ReceiveReport = serde_json::from_str(&text).context("parsing the receiver report")?;
    Ok(DdsResult { case: case.clone(), report })
}

/// The Markdown table of a benchmark run.
pub fn dds_table(results: &[DdsResult], machine: &str, command: &str) -> String {
    let mut out = format!(
        "DDS image transport, two processes on loopback, reliable QoS ({machine}; `{command}`)\n\n\
         | image | bytes | offered | received | lost/corrupt | frames/s | MiB/s | latency p50 | latency p95 |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for r in results {
        let offered = if r.case.rate_hz >= 1000.0 { "max".to_string() } else { format!("{} Hz", r.case.rate_hz) };
        let expected = ((r.case.rate_hz * r.case.seconds).round() as u64).max(1);
        out.push_str(&format!(
            "| {}x{} rgb8 | {} | {offered} | {}/{expected} | {}/{} | {:.1} | {:.1} | {:.2} ms | {:.2} ms |\n",
            r.case.width,
            r.case.height,
            r.report.frame_bytes,
            r.report.received,
            r.report.missing,
            r.report.corrupt,
            r.report.frames_per_s,
            r.report.mib_per_s,
            r.report.latency_ms_p50,
            r.report.latency_ms_p95,
        ));
    }
    out
}

/// A one-line description of this machine for benchmark output.
pub fn machine_description() -> String {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0);
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores} cores, {cpu}")
}
