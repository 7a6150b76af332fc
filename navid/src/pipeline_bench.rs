//! `navid bench pipeline`: the camera → /plan path through the real node processes over
//! loopback DDS, at camera rate.
//!
//! The simulator's expert drive is rendered first, in memory, so that rendering does not take
//! CPU from the stack while it is measured (on a robot the camera is a separate device). Then
//! depth_node, costmap_node and planner_node (point goal) start as their own processes, and
//! this process plays the frames as a camera driver would: odometry, TF and CameraInfo with
//! every image, paced at the camera rate by the wall clock. Each /plan is matched by its stamp
//! to the frame it planned; the latency is the time from publishing that frame to receiving
//! the plan. Frames published during a warm-up (the planner's context filling, first map) are
//! not counted.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use navid_msgs::diagnostic_msgs::DiagnosticArray;
use navid_msgs::nav_msgs::{Odometry, Path as PathMsg};
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::context::DdsEnvironment;
use navid_ros::{qos, NoParameters, RosNode, StartOptions};
use navid_sim_node::{SimCore, SimParams};

use crate::bench::quantile;
use crate::executables::loopback_node_command;

#[derive(Debug, Clone)]
pub struct PipelineCase {
    pub world: PathBuf,
    /// Camera sizes (width, height), measured one after the other.
    pub sizes: Vec<(u32, u32)>,
    pub camera_hz: f64,
    /// Measured frames span this long (wall time at the camera rate).
    pub seconds: f64,
    /// Frames before the measured ones (not counted).
    pub warmup_s: f64,
    pub depth_model: String,
    pub policy_model: String,
}

/// One frame as the camera driver publishes it.
struct Frame {
    odom: Odometry,
    tf: TFMessage,
    info: CameraInfo,
    image: Image,
}

#[derive(Debug, Clone, Default)]
pub struct PipelineResult {
    pub width: u32,
    pub height: u32,
    pub camera_hz: f64,
    /// Frames published in the measured window.
    pub frames: usize,
    /// Plans received for those frames.
    pub plans: usize,
    pub measured_s: f64,
    /// Camera frame published → its /plan received, per plan (ms).
    pub latency_ms: Vec<f64>,
    /// The planner's own stage times from /plan/diagnostics (ms), per plan.
    pub encode_ms: Vec<f64>,
    pub sampling_ms: Vec<f64>,
    pub cycle_ms: Vec<f64>,
}

impl PipelineResult {
    pub fn plan_rate_hz(&self) -> f64 {
        self.plans as f64 / self.measured_s.max(1e-9)
    }
}

/// "640x480" → (640, 480).
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    let parsed = text.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)));
    match parsed {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("size '{text}': expected WxH, e.g. 640x480"),
    }
}

/// Render the expert's drive: one Frame per camera period.
fn render_frames(case: &PipelineCase, (width, height): (u32, u32), count: usize) -> Result<(Vec<Frame>, TFMessage)> {
    let params = SimParams {
        world: case.world.display().to_string(),
        seed: 3,
        control_period_s: 1.0 / case.camera_hz,
        camera_rate_hz: case.camera_hz,
        width: width as i64,
        height: height as i64,
        autopilot: true,
        publish_depth: false,
        ..SimParams::default()
    };
    use navid_ros::NodeParameters;
    params.validate().map_err(|e| anyhow!("simulator settings: {e}"))?;
    let mut core = SimCore::new(&params).map_err(|e| anyhow!("{}: {e}", case.world.display()))?;
    let tf_static = core.static_transforms();
    let mut frames = Vec::with_capacity(count);
    while frames.len() < count {
        let out = core.outputs();
        if let Some((image, info, _)) = out.camera {
            frames.push(Frame { odom: out.odom, tf: out.tf, info, image });
        }
        core.advance(false);
    }
    Ok((frames, tf_static))
}

/// A node process with its log in `logs`, in `domain`, with `-p` parameters.
fn spawn_node(kind: &str, domain: u16, params: &[(&str, String)], logs: &Path) -> Result<Child> {
    let log = std::fs::File::create(logs.join(format!("{kind}.log"))).context("creating a node log")?;
    let mut cmd = loopback_node_command(kind, kind, domain)?;
    cmd.stdout(log.try_clone().context("node log")?).stderr(log);
    for (k, v) in params {
        cmd.args(["-p", &format!("{k}:={v}")]);
    }
    cmd.spawn().with_context(|| format!("starting {}", cmd.get_program().to_string_lossy()))
}

/// SIGINT, then SIGKILL after a grace period.
fn stop(children: &mut [Child]) {
    for c in children.iter() {
        // SAFETY: kill(2) on a child's pid; at worst the process is already gone.
        unsafe { libc::kill(c.id() as i32, libc::SIGINT) };
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    for c in children.iter_mut() {
        while Instant::now() < deadline {
            if let Ok(Some(_)) = c.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
}

fn send<T: navid_msgs::RosMessage>(p: &navid_ros::Publisher<T>, msg: T, what: &str) -> Result<()> {
    p.publish(msg).map_err(|e| anyhow!("publishing {what}: {e:?}"))
}

fn value_ms(status: &navid_msgs::diagnostic_msgs::DiagnosticStatus, key: &str) -> Option<f64> {
    status.values.iter().find(|kv| kv.key == key).and_then(|kv| kv.value.parse().ok())
}

/// Every size of `case`, size i in DDS domain `first_domain + i`, node logs under `logs/WxH`.
pub fn run(case: &PipelineCase, first_domain: u16, logs: &Path) -> Result<Vec<PipelineResult>> {
    let mut results = Vec::new();
    for (i, &(width, height)) in case.sizes.iter().enumerate() {
        let size_logs = logs.join(format!("{width}x{height}"));
        std::fs::create_dir_all(&size_logs).with_context(|| format!("creating {}", size_logs.display()))?;
        results.push(run_size(case, (width, height), first_domain + i as u16, &size_logs)?);
    }
    Ok(results)
}

/// The command that runs `case` alone.
pub fn command(case: &PipelineCase) -> String {
    let sizes: Vec<String> = case.sizes.iter().map(|(w, h)| format!("{w}x{h}")).collect();
    format!("navid bench pipeline --size {} --camera-hz {} --seconds {}", sizes.join(" "), case.camera_hz, case.seconds)
}

/// One camera size in DDS domain `domain`; node logs go to `logs`.
fn run_size(case: &PipelineCase, size: (u32, u32), domain: u16, logs: &Path) -> Result<PipelineResult> {
    let warmup = (case.warmup_s * case.camera_hz).round() as usize;
    let measured = (case.seconds * case.camera_hz).round() as usize;
    eprintln!("[bench pipeline] rendering {} frames at {}x{} ...", warmup + measured, size.0, size.1);
    let (frames, tf_static) = render_frames(case, size, warmup + measured)?;
    // A point goal in odom 10 m beyond where the drive ends, so that it is never reached (a
    // reached goal would turn plans into cheap stops).
    let end = &frames.last().context("no frames")?.odom.pose.pose;
    let yaw = end.orientation.yaw();
    let goal = [end.position.x + 10.0 * yaw.cos(), end.position.y + 10.0 * yaw.sin()];
    let mut children = vec![
        spawn_node("depth", domain, &[("model", case.depth_model.clone())], logs)?,
        spawn_node("costmap", domain, &[], logs)?,
        spawn_node(
            "planner",
            domain,
            &[
                ("model", case.policy_model.clone()),
                ("mode", "point_goal".into()),
                ("point_goal", format!("[{:.3},{:.3}]", goal[0], goal[1])),
                ("point_goal_frame", "odom".into()),
            ],
            logs,
        )?,
    ];
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let result = runtime.block_on(play(case, size, domain, &frames, tf_static, warmup, &mut children));
    stop(&mut children);
    result.map_err(|e| anyhow!("{e:#} (node logs in {})", logs.display()))
}

async fn play(
    case: &PipelineCase,
    (width, height): (u32, u32),
    domain: u16,
    frames: &[Frame],
    tf_static: TFMessage,
    warmup: usize,
    children: &mut [Child],
) -> Result<PipelineResult> {
    let mut node = RosNode::<NoParameters>::start(
        vec![],
        StartOptions::in_process("bench_camera", DdsEnvironment { domain_id: domain, localhost_only: true }),
    )?;
    let sensor = qos::reliable(10);
    let image_pub = node.publisher::<Image>("/camera/image_raw", &sensor)?;
    let info_pub = node.publisher::<CameraInfo>("/camera/camera_info", &sensor)?;
    let odom_pub = node.publisher::<Odometry>("/odom", &qos::reliable(100))?;
    let tf_pub = node.publisher::<TFMessage>("/tf", &qos::reliable(100))?;
    let static_pub = node.publisher::<TFMessage>("/tf_static", &qos::latched())?;
    let plans = node.subscription::<PathMsg>("/plan", &qos::reliable(10))?;
    let cycles = node.subscription::<DiagnosticArray>("/plan/diagnostics", &qos::reliable(10))?;
    send(&static_pub, tf_static, "/tf_static")?;

    // Wait until the planner publishes /plan and the nodes read the camera.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let found = node.discovered_publishers();
        let has = |t: &str| found.iter().any(|d| d.topic == t);
        if has("/plan") && has("/costmap/grid") && has("/depth/image") {
            break;
        }
        for c in children.iter_mut() {
            if let Ok(Some(status)) = c.try_wait() {
                bail!("a node exited during start-up ({status})");
            }
        }
        if Instant::now() > deadline {
            bail!("the nodes did not come up within 60 s");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_secs(1)).await;

    let period = Duration::from_secs_f64(1.0 / case.camera_hz);
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    let mut sent: HashMap<i64, (usize, Instant)> = HashMap::new();
    let mut result = PipelineResult { width, height, camera_hz: case.camera_hz, ..Default::default() };
    let mut next = 0usize;
    let mut window: Option<(Instant, Instant)> = None;
    let drain_until = |last: Instant| last + Duration::from_secs(2);
    loop {
        tokio::select! {
            _ = ticker.tick(), if next < frames.len() => {
                let f = &frames[next];
                let stamp = f.image.header.stamp.to_nanos();
                send(&odom_pub, f.odom.clone(), "/odom")?;
                send(&tf_pub, f.tf.clone(), "/tf")?;
                send(&info_pub, f.info.clone(), "/camera/camera_info")?;
                send(&image_pub, f.image.clone(), "/camera/image_raw")?;
                let now = Instant::now();
                sent.insert(stamp, (next, now));
                if next == warmup {
                    window = Some((now, now));
                }
                if let Some(w) = &mut window {
                    w.1 = now;
                }
                next += 1;
            }
            got = plans.async_take() => {
                let (plan, _) = got?;
                let now = Instant::now();
                if let Some((index, at)) = sent.get(&plan.header.stamp.to_nanos()) {
                    if *index >= warmup {
                        result.plans += 1;
                        result.latency_ms.push((now - *at).as_secs_f64() * 1e3);
                    }
                }
            }
            got = cycles.async_take() => {
                let (array, _) = got?;
                // Stamped like the frame it planned.
                let index = sent.get(&array.header.stamp.to_nanos()).map(|v| v.0);
                for s in array.status.iter().filter(|s| s.name == "planner: cycle") {
                    if index.is_some_and(|i| i >= warmup) {
                        let parts = ["preprocess_ms", "encode_ms", "sampling_ms", "selection_ms"].map(|k| value_ms(s, k));
                        if let [Some(p), Some(e), Some(g), Some(sel)] = parts {
                            result.encode_ms.push(e);
                            result.sampling_ms.push(g);
                            result.cycle_ms.push(p + e + g + sel);
                        }
                    }
                }
            }
            _ = tokio::time::sleep(Duration::from_millis(100)), if next >= frames.len() => {
                if window.is_none_or(|w| Instant::now() > drain_until(w.1)) {
                    break;
                }
            }
        }
    }
    let (first, last) = window.context("no measured frames")?;
    result.frames = frames.len() - warmup;
    // The window spans frames.len() - warmup camera periods.
    result.measured_s = (last - first).as_secs_f64() + period.as_secs_f64();
    Ok(result)
}

/// The results as a Markdown table.
pub fn table(results: &[PipelineResult], machine: &str, command: &str) -> String {
    let mut s = format!(
        "camera → /plan through depth_node, costmap_node and planner_node over loopback DDS ({machine}); `{command}`\n\n"
    );
    s += "| input | camera | /plan rate | frames planned | latency p50 (p95) | planner cycle p50 (p95) | encoders p50 | guided sampling p50 |\n";
    s += "|---|---|---|---|---|---|---|---|\n";
    for r in results {
        let q = |v: &[f64], p: f64| quantile(v, p);
        s += &format!(
            "| {}x{} | {:.0} Hz | {:.1} Hz | {} of {} | {:.1} ms ({:.1}) | {:.1} ms ({:.1}) | {:.1} ms | {:.1} ms |\n",
            r.width,
            r.height,
            r.camera_hz,
            r.plan_rate_hz(),
            r.plans,
            r.frames,
            q(&r.latency_ms, 0.5),
            q(&r.latency_ms, 0.95),
            q(&r.cycle_ms, 0.5),
            q(&r.cycle_ms, 0.95),
            q(&r.encode_ms, 0.5),
            q(&r.sampling_ms, 0.5),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_as_width_by_height() {
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        assert!(parse_size("640").is_err());
        assert!(parse_size("0x480").is_err());
    }

    #[test]
    fn the_table_reports_rate_and_latency_quantiles() {
        let r = PipelineResult {
            width: 160,
            height: 120,
            camera_hz: 30.0,
            frames: 300,
            plans: 150,
            measured_s: 10.0,
            latency_ms: vec![10.0, 20.0, 30.0],
            encode_ms: vec![4.0],
            sampling_ms: vec![9.0],
            cycle_ms: vec![14.0],
        };
        assert_eq!(r.plan_rate_hz(), 15.0);
        let t = table(&[r], "2 cores", "navid bench pipeline");
        assert!(
            t.contains(
                "| 160x120 | 30 Hz | 15.0 Hz | 150 of 300 | 20.0 ms (30.0) | 14.0 ms (14.0) | 4.0 ms | 9.0 ms |"
            ),
            "{t}"
        );
    }
}
