//! `navid bench dds`: image throughput and latency between two processes over loopback DDS.
//!
//! Each case starts an `image_probe` receiver and publisher pair (reliable QoS) in a domain of
//! its own, once at camera rate (30 Hz: latency) and once as fast as the publisher can go
//! (throughput), and reads the receiver's JSON report. Figures print as a Markdown table.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use navid_probe::ReceiveReport;

use crate::executables::loopback_node_command;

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
    let report_path = scratch.join(format!("dds_{}x{}_{}.json", case.width, case.height, case.rate_hz));
    let _ = std::fs::remove_file(&report_path);
    let expected = ((case.rate_hz * case.seconds).round() as u64).max(1);
    let common = |mode: &str, name: &str| {
        let mut cmd = loopback_node_command("probe", name, domain_id)?;
        cmd.stdout(Stdio::null())
            .stderr(Stdio::piped())
            .args(["-p", &format!("mode:={mode}")])
            .args(["-p", &format!("width:={}", case.width), "-p", &format!("height:={}", case.height)])
            .args(["-p", &format!("rate_hz:={}", case.rate_hz), "-p", &format!("duration_s:={}", case.seconds)]);
        Ok::<_, anyhow::Error>(cmd)
    };
    let receiver = common("receive", "bench_rx")?
        .args(["-p", &format!("expected_count:={expected}"), "-p", &format!("report_path:={}", report_path.display())])
        .spawn()
        .context("starting the receiver")?;
    std::thread::sleep(Duration::from_millis(300));
    let publisher = common("publish", "bench_tx")?.output().context("running the publisher")?;
    let received = receiver.wait_with_output().context("waiting for the receiver")?;
    if !publisher.status.success() {
        bail!("publisher failed: {}", String::from_utf8_lossy(&publisher.stderr));
    }
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("receiver wrote no report: {}", String::from_utf8_lossy(&received.stderr)))?;
    let report: ReceiveReport = serde_json::from_str(&text).context("parsing the receiver report")?;
    Ok(DdsResult { case: case.clone(), report })
}

/// Every image size of [`IMAGE_SIZES`] at camera rate (30 Hz: latency) and as fast as the
/// publisher goes (throughput), each case in its own domain from `first_domain` on.
pub fn dds_benchmark(seconds: f64, first_domain: u16, scratch: &Path) -> Result<Vec<DdsResult>> {
    let mut results = Vec::new();
    let mut domain = first_domain;
    for &(width, height) in IMAGE_SIZES {
        for rate_hz in [30.0, MAX_RATE_HZ] {
            let case = DdsCase { width, height, rate_hz, seconds };
            eprintln!(
                "navid bench dds: {width}x{height} at {} ...",
                if rate_hz >= MAX_RATE_HZ { "max rate".into() } else { format!("{rate_hz} Hz") }
            );
            results.push(run_dds_case(&case, domain, scratch)?);
            domain += 1;
        }
    }
    Ok(results)
}

/// The command that runs [`dds_benchmark`] alone.
pub fn dds_command(seconds: f64) -> String {
    format!("navid bench dds --seconds {seconds}")
}

/// The command that runs [`bag_benchmark`] alone.
pub fn bag_command(frames: u64, small: u64) -> String {
    format!("navid bench bag --frames {frames} --small {small}")
}

/// The offered rate that stands for "as fast as the publisher can go".
pub const MAX_RATE_HZ: f64 = 1000.0;

/// The Markdown table of a benchmark run.
pub fn dds_table(results: &[DdsResult], machine: &str, command: &str) -> String {
    let mut out = format!(
        "DDS image transport, two processes on loopback, reliable QoS ({machine}; `{command}`)\n\n\
         | image | bytes | offered | received | lost/corrupt | frames/s | MiB/s | latency p50 | latency p95 |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for r in results {
        let offered = if r.case.rate_hz >= MAX_RATE_HZ { "max".to_string() } else { format!("{} Hz", r.case.rate_hz) };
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

/// One row of `navid bench bag`.
#[derive(Debug, Clone)]
pub struct BagBenchRow {
    pub what: String,
    pub messages: u64,
    pub payload_mib: f64,
    pub file_mib: f64,
    pub write_s: f64,
    pub read_s: f64,
}

impl BagBenchRow {
    /// (MiB/s, messages/s) of a phase that took `seconds`.
    fn rates(&self, seconds: f64) -> (f64, f64) {
        (self.payload_mib / seconds, self.messages as f64 / seconds)
    }

    pub fn write_rates(&self) -> (f64, f64) {
        self.rates(self.write_s)
    }

    pub fn read_rates(&self) -> (f64, f64) {
        self.rates(self.read_s)
    }
}

/// Write a log of `count` messages made by `make` with zstd, then read it back (a full scan that
/// touches every payload byte, as a replay does), timing both.
fn bench_bag<T: navid_msgs::RosMessage>(
    scratch: &Path,
    what: &str,
    count: u64,
    make: impl Fn(u64) -> T,
) -> Result<BagBenchRow> {
    use navid_bag::{Bag, BagWriter, WriterOptions};
    let path = scratch.join(format!("bench_{}.mcap", T::NAME));
    let started = std::time::Instant::now();
    let mut writer = BagWriter::create(&path, &WriterOptions::default())?;
    let channel = writer.add_channel_for::<T>("/bench", &[])?;
    let mut payload = 0u64;
    for i in 0..count {
        let cdr = navid_msgs::cdr::to_cdr(&make(i))?;
        payload += cdr.len() as u64;
        writer.write_raw(channel, i * 33_000_000, i * 33_000_000, &cdr)?;
    }
    writer.finish()?;
    let write_s = started.elapsed().as_secs_f64();
    let file_mib = std::fs::metadata(&path)?.len() as f64 / (1024.0 * 1024.0);
    let started = std::time::Instant::now();
    let bag = Bag::open(&path)?;
    let mut checksum = 0u64;
    let report = bag.scan(|_, m| checksum = checksum.wrapping_add(m.data.iter().map(|&b| b as u64).sum::<u64>()));
    let read_s = started.elapsed().as_secs_f64();
    if report.messages != count || !report.damage.is_empty() {
        bail!("benchmark bag read back {} of {count} messages: {:?}", report.messages, report.damage);
    }
    std::hint::black_box(checksum);
    let _ = std::fs::remove_file(&path);
    Ok(BagBenchRow {
        what: what.into(),
        messages: count,
        payload_mib: payload as f64 / (1024.0 * 1024.0),
        file_mib,
        write_s,
        read_s,
    })
}

/// The rows of `navid bench bag`: 640x480 rgb8 images (incompressible pattern: zstd's worst
/// case) and small Odometry messages.
pub fn bag_benchmark(scratch: &Path, frames: u64, small: u64) -> Result<Vec<BagBenchRow>> {
    use navid_msgs::nav_msgs::Odometry;
    use navid_msgs::sensor_msgs::Image;
    let image = |i: u64| Image {
        height: 480,
        width: 640,
        encoding: "rgb8".into(),
        step: 1920,
        data: navid_probe::frame_payload(7, i, 640 * 480 * 3),
        ..Image::default()
    };
    let odom = |i: u64| {
        let mut o = Odometry { child_frame_id: "base_link".into(), ..Odometry::default() };
        o.header.frame_id = "odom".into();
        o.pose.pose.position.x = i as f64 * 0.01;
        o
    };
    Ok(vec![
        bench_bag(scratch, "640x480 rgb8 sensor_msgs/Image", frames, image)?,
        bench_bag(scratch, "nav_msgs/Odometry", small, odom)?,
    ])
}

pub fn bag_table(rows: &[BagBenchRow], machine: &str, command: &str) -> String {
    let mut out = format!(
        "MCAP write (zstd) and read, one process ({machine}; `{command}`)\n\n\
         | messages | count | payload | file | write MiB/s | write msg/s | read MiB/s | read msg/s |\n\
         |---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let ((write_mib, write_msg), (read_mib, read_msg)) = (r.write_rates(), r.read_rates());
        out.push_str(&format!(
            "| {} | {} | {:.0} MiB | {:.0} MiB | {write_mib:.0} | {write_msg:.0} | {read_mib:.0} | {read_msg:.0} |\n",
            r.what, r.messages, r.payload_mib, r.file_mib,
        ));
    }
    out
}

/// One renderer benchmark row.
pub struct SimBenchRow {
    pub world: String,
    pub width: u32,
    pub height: u32,
    pub frames: u64,
    pub fps: f64,
    pub p50_ms: f64,
    pub p95_ms: f64,
}

/// The `p` quantile (0..1) of `values` by nearest rank; NaN when there are none.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize]
}

/// Render `frames` frames per world and size on the calling thread (one core), the camera
/// driving a slow circle so views change.
pub fn sim_benchmark(worlds: &[navid_sim::World], sizes: &[(u32, u32)], frames: u64) -> Result<Vec<SimBenchRow>> {
    use navid_sim::*;
    let mut rows = Vec::new();
    for world in worlds {
        let config = navid_sim::episode::EpisodeConfig::default();
        let ctx = navid_sim::episode::WorldContext::new(world, &config);
        let geometry = &ctx.geometry;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let start = ctx.sample_task(&config, &mut rng).map(|t| t.0).unwrap_or_default();
        let scene = Scene::new(geometry, Appearance::randomised(geometry, &Randomisation::default(), 1));
        for &(width, height) in sizes {
            let mut renderer =
                Renderer::new(CameraConfig { width, height, ..CameraConfig::default() }).map_err(anyhow::Error::msg)?;
            let mut frame = renderer.render(&scene, start, 0);
            let mut times = Vec::with_capacity(frames as usize);
            let t0 = Instant::now();
            for i in 0..frames {
                let pose = Pose2::new(start.x, start.y, start.yaw + i as f64 * 0.02);
                let t = Instant::now();
                renderer.render_into(&scene, pose, i, &mut frame);
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let total = t0.elapsed().as_secs_f64();
            rows.push(SimBenchRow {
                world: world.name.clone(),
                width,
                height,
                frames,
                fps: frames as f64 / total,
                p50_ms: quantile(&times, 0.5),
                p95_ms: quantile(&times, 0.95),
            });
        }
    }
    Ok(rows)
}

pub fn sim_table(rows: &[SimBenchRow], machine: &str, command: &str) -> String {
    let mut s = format!("Renderer, one core ({machine}); `{command}`\n\n");
    s.push_str("| world | size | frames | frames/s | p50 ms | p95 ms |\n|---|---|---:|---:|---:|---:|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {}x{} | {} | {:.0} | {:.2} | {:.2} |\n",
            r.world, r.width, r.height, r.frames, r.fps, r.p50_ms, r.p95_ms
        ));
    }
    s
}
