//! `navid bench all`: every stage benchmark in one run, as one Markdown report — a summary of
//! p50/p95 per stage (image decode, depth, TSDF integration, cost grid, encoders, guided sampling,
//! selection, control, camera → /plan) and of the throughputs (plan rate, DDS images, MCAP),
//! followed by each benchmark's own table with the command that reproduces it alone. The
//! figures describe the machine they ran on; nothing here is a pass/fail check.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::bench::{quantile, BagBenchRow, DdsResult, MAX_RATE_HZ};
use crate::perception_bench::PerceptionRow;
use crate::pipeline_bench::{PipelineCase, PipelineResult};
use crate::planner_bench::PlannerBenchRow;

/// Camera sizes every per-frame stage and the end-to-end bench run at.
pub const SIZES: &[(u32, u32)] = &[(160, 120), (640, 480)];

#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// Repeats per in-process stage (decode, depth, map, planner).
    pub repeats: usize,
    /// Measured seconds per camera → /plan case, after `pipeline_warmup_s`.
    pub pipeline_seconds: f64,
    pub pipeline_warmup_s: f64,
    /// Seconds per DDS case.
    pub dds_seconds: f64,
    /// 640x480 frames and small messages in the MCAP logs.
    pub bag_frames: u64,
    pub bag_small: u64,
    pub depth_backend: navid_depth::Backend,
    pub depth_model: PathBuf,
    pub policy_model: PathBuf,
    pub world: PathBuf,
    /// ROS domain of the first case that needs one (the others count up from it).
    pub domain_id: u16,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            repeats: 30,
            pipeline_seconds: 10.0,
            pipeline_warmup_s: 4.0,
            dds_seconds: 5.0,
            bag_frames: 300,
            bag_small: 200_000,
            depth_backend: navid_depth::Backend::Auto,
            depth_model: PathBuf::from("models/navid_depth"),
            policy_model: PathBuf::from("models/navid_default"),
            world: PathBuf::from("worlds/eval/indoor_07.yaml"),
            domain_id: 100,
        }
    }
}

impl ReportOptions {
    /// Few repeats and short cases: the report's shape in about a minute, not its figures.
    pub fn quick() -> Self {
        ReportOptions {
            repeats: 5,
            pipeline_seconds: 2.0,
            pipeline_warmup_s: 2.0,
            dds_seconds: 1.0,
            bag_frames: 30,
            bag_small: 10_000,
            ..ReportOptions::default()
        }
    }
}

/// Every measurement of one report.
pub struct Measurements {
    pub perception: Vec<PerceptionRow>,
    pub image_goal: Vec<PlannerBenchRow>,
    pub point_goal: Vec<PlannerBenchRow>,
    pub pipeline: Vec<PipelineResult>,
    pub dds: Vec<DdsResult>,
    pub bag: Vec<BagBenchRow>,
    /// Each benchmark's title and own Markdown section.
    pub sections: Vec<(String, String)>,
}

/// Run every benchmark in turn (progress on stderr).
pub fn measure(opts: &ReportOptions) -> Result<Measurements> {
    let step = |what: &str| eprintln!("[bench all] {what} ...");
    let machine = crate::bench::machine_description();
    let mut sections = Vec::new();

    step("camera frame decoding, depth, TSDF and cost grid");
    let runtime = navid_depth::RuntimeOptions { backend: opts.depth_backend, ..Default::default() };
    let (text, perception) = crate::perception_bench::report(
        std::slice::from_ref(&opts.depth_model),
        &runtime,
        navid_depth::Augmentation::default(),
        SIZES,
        opts.repeats,
        false,
    )?;
    sections.push(("Perception".into(), text));

    let mut planner = |mode: &str| -> Result<Vec<PlannerBenchRow>> {
        step(&format!("planning cycle ({mode})"));
        let (text, rows) = crate::planner_bench::report(&opts.policy_model, 8, opts.repeats, mode, false)?;
        sections.push((format!("Planner ({mode})"), text));
        Ok(rows)
    };
    let image_goal = planner("image_goal")?;
    let point_goal = planner("point_goal")?;

    step("camera → /plan through the node processes");
    let scratch = tempfile::tempdir().context("creating a scratch folder")?;
    let case = PipelineCase {
        world: opts.world.clone(),
        sizes: SIZES.to_vec(),
        camera_hz: 30.0,
        seconds: opts.pipeline_seconds,
        warmup_s: opts.pipeline_warmup_s,
        depth_model: opts.depth_model.display().to_string(),
        policy_model: opts.policy_model.display().to_string(),
    };
    let pipeline = crate::pipeline_bench::run(&case, opts.domain_id, scratch.path())?;
    let command = crate::pipeline_bench::command(&case);
    sections.push(("Camera → /plan".into(), crate::pipeline_bench::table(&pipeline, &machine, &command)));

    step("DDS image transport");
    let dds_domain = opts.domain_id + SIZES.len() as u16;
    let dds = crate::bench::dds_benchmark(opts.dds_seconds, dds_domain, scratch.path())?;
    let command = crate::bench::dds_command(opts.dds_seconds);
    sections.push(("DDS image transport".into(), crate::bench::dds_table(&dds, &machine, &command)));

    step("MCAP write and read");
    let bag = crate::bench::bag_benchmark(scratch.path(), opts.bag_frames, opts.bag_small)?;
    let command = crate::bench::bag_command(opts.bag_frames, opts.bag_small);
    sections.push(("MCAP logs".into(), crate::bench::bag_table(&bag, &machine, &command)));

    Ok(Measurements { perception, image_goal, point_goal, pipeline, dds, bag, sections })
}

/// What the report says it is and where it ran.
pub struct ReportHeader {
    pub machine: String,
    pub command: String,
    /// navid's version, and the git commit when the binary runs from a checkout.
    pub version: String,
}

/// navid's version and, when run inside a git checkout, its commit (and whether the checkout
/// has changes beyond it).
pub fn version_string(repo: &Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(repo)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short", "HEAD"]).filter(|c| !c.is_empty()) {
        Some(commit) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            let note = if dirty { ", with local changes" } else { "" };
            format!("navid {} (commit {commit}{note})", env!("CARGO_PKG_VERSION"))
        }
        None => format!("navid {}", env!("CARGO_PKG_VERSION")),
    }
}

/// Milliseconds, with two decimals below 1 ms so that fast stages do not read as 0.
fn ms(v: f64) -> String {
    match v {
        v if !v.is_finite() => "–".into(),
        v if v < 1.0 => format!("{v:.2} ms"),
        v => format!("{v:.1} ms"),
    }
}

/// The whole report: header, the per-stage summary, the throughput summary, then each section.
pub fn markdown(m: &Measurements, header: &ReportHeader) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# navid benchmark report\n");
    let _ = writeln!(s, "- Machine: {}", header.machine);
    let _ = writeln!(s, "- Build: {}", header.version);
    let _ = writeln!(s, "- Command: `{}`\n", header.command);
    s += &stage_summary(m);
    s += "\n";
    s += &throughput_summary(m);
    s += "\n## Each benchmark\n";
    for (title, section) in &m.sections {
        let _ = write!(s, "\n### {title}\n\n{section}");
    }
    s
}

/// p50/p95 of every stage, in the order a camera frame meets them.
pub fn stage_summary(m: &Measurements) -> String {
    let mut s = String::from(
        "## Per stage (p50 / p95)\n\n| stage | input | p50 | p95 | measured by |\n|---|---|---|---|---|\n",
    );
    let mut row = |stage: &str, input: &str, p50: f64, p95: f64, by: &str| {
        let _ = writeln!(s, "| {stage} | {input} | {} | {} | {by} |", ms(p50), ms(p95));
    };
    for r in &m.perception {
        row(&r.stage, &r.size, r.p50_ms, r.p95_ms, "`navid bench perception`");
    }
    for (mode, rows) in [("image goal", &m.image_goal), ("point goal", &m.point_goal)] {
        for r in rows.iter().filter(|r| r.stage != "control") {
            let input = format!("{}x{} policy input", r.input[0], r.input[1]);
            row(&format!("{} ({mode})", r.stage), &input, r.p50_ms, r.p95_ms, "`navid bench planner`");
        }
    }
    if let Some(r) = m.image_goal.iter().find(|r| r.stage == "control") {
        row("control (one controller tick)", "a plan", r.p50_ms, r.p95_ms, "`navid bench planner`");
    }
    for p in &m.pipeline {
        row(
            "camera → /plan (end to end, node processes)",
            &format!("{}x{} at {:.0} Hz", p.width, p.height, p.camera_hz),
            quantile(&p.latency_ms, 0.5),
            quantile(&p.latency_ms, 0.95),
            "`navid bench pipeline`",
        );
    }
    s
}

/// Rates: /plan against the camera, DDS images, MCAP write and read.
pub fn throughput_summary(m: &Measurements) -> String {
    let mut s = String::from("## Throughput\n\n| what | input | rate | note |\n|---|---|---|---|\n");
    for p in &m.pipeline {
        let _ = writeln!(
            s,
            "| /plan frequency | {}x{} camera at {:.0} Hz | {:.1} Hz | {} of {} frames planned |",
            p.width,
            p.height,
            p.camera_hz,
            p.plan_rate_hz(),
            p.plans,
            p.frames
        );
    }
    for d in m.dds.iter().filter(|d| d.case.rate_hz >= MAX_RATE_HZ) {
        let _ = writeln!(
            s,
            "| DDS images, two processes, reliable | {}x{} rgb8 | {:.1} frames/s ({:.1} MiB/s) | {} lost or corrupt |",
            d.case.width,
            d.case.height,
            d.report.frames_per_s,
            d.report.mib_per_s,
            d.report.missing + d.report.corrupt
        );
    }
    for b in &m.bag {
        let ((write_mib, write_msg), (read_mib, read_msg)) = (b.write_rates(), b.read_rates());
        let _ = writeln!(
            s,
            "| MCAP write (zstd) | {} | {write_mib:.0} MiB/s ({write_msg:.0} msg/s) | {} messages |",
            b.what, b.messages
        );
        let _ = writeln!(
            s,
            "| MCAP read (replay) | {} | {read_mib:.0} MiB/s ({read_msg:.0} msg/s) | every payload byte touched |",
            b.what
        );
    }
    s
}
