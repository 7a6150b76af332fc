//! `navid bench planner`: one planning cycle of the bundled (or a given) policy per stage —
//! preprocessing, encoders, the guided reverse loop (10 steps × N samples, with the cost
//! gradient after each guided step; with `--unguided` also the unguided twin, which shares the
//! guided chain until guidance first changes it), selection — as p50/p95 over repeats, on a
//! synthetic camera context and a cost grid with an obstacle on the way.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::Device;
use nalgebra::{Isometry2, Vector2};
use navid_core::guidance::GridInBase;
use navid_core::CostGrid;
use navid_model::load_policy;
use navid_model::planner::{CycleInputs, GoalMode, Planner, PlannerConfig};

use crate::bench::quantile;

pub struct PlannerBenchRow {
    pub stage: &'static str,
    /// The policy's input image (camera frames are resized to it before preprocessing).
    pub input: [usize; 2],
    pub p50_ms: f64,
    pub p95_ms: f64,
}

fn frame(w: usize, h: usize, phase: usize) -> Vec<u8> {
    (0..w * h)
        .flat_map(|i| {
            let (x, y) = (i % w, i / w);
            let v = if y > h / 2 { 80 + (y * 120 / h) as u8 } else { 140 + (((x + phase) / 6) % 2) as u8 * 50 };
            [v, v, v.saturating_sub(30)]
        })
        .collect()
}

/// A 12 m grid at 5 cm (the costmap default) with a blob of cost 0.6 m ahead.
fn grid() -> Result<CostGrid> {
    let (n, res) = (240usize, 0.05);
    let cells = (0..n * n)
        .map(|k| {
            let p = [-6.0 + ((k % n) as f64 + 0.5) * res, -6.0 + ((k / n) as f64 + 0.5) * res];
            let d = ((p[0] - 0.6).hypot(p[1]) - 0.1).max(0.0);
            (1.0 - d / 0.6).max(0.0).powi(2) as f32
        })
        .collect();
    Ok(CostGrid::new(res, [-6.0, -6.0], n, n, cells, 0.3)?)
}

pub fn bench_planner(
    model: &Path,
    samples: usize,
    repeats: usize,
    mode: GoalMode,
    unguided: bool,
) -> Result<Vec<PlannerBenchRow>> {
    let (config, policy) = load_policy(model, &Device::Cpu).with_context(|| format!("loading {}", model.display()))?;
    let planner_config = PlannerConfig { samples, publish_unguided: unguided, ..Default::default() };
    let planner = Planner::new(config, policy, planner_config)?;
    let [w, h] = planner.model.image_size;
    // A camera: every cycle's context is the previous one shifted by one new frame, so the
    // observation-token cache works as it does live (one frame encoded per cycle).
    let context = planner.model.context_size + 1;
    let frames: Vec<Vec<u8>> = (0..repeats + 2 + context).map(|k| frame(w, h, k)).collect();
    let goal_image = frame(w, h, 7);
    let grid = grid()?;
    let mut stages: Vec<(&'static str, Vec<f64>)> =
        ["preprocess", "encoders", "guided sampling", "selection", "cycle", "control"]
            .into_iter()
            .map(|s| (s, Vec::new()))
            .collect();
    // The controller that follows the plans: one tick per plan, collision monitor on the grid.
    let mut controller = navid_core::control::Controller::new(navid_core::control::ControllerConfig::default())
        .map_err(|e| anyhow::anyhow!("controller: {e}"))?;
    controller.set_grid(grid.clone());
    for r in 0..repeats + 2 {
        let refs: Vec<&[u8]> = frames[r..r + context].iter().map(Vec::as_slice).collect();
        let inputs = CycleInputs {
            observations: &refs,
            mode,
            goal_image: Some(&goal_image),
            goal_in_base: Some([2.0, 0.5]),
            grid: Some(GridInBase { grid: &grid, grid_from_base: Isometry2::new(Vector2::zeros(), 0.0) }),
            previous: None,
            stamp_ns: r as i64 * 250_000_000,
        };
        let t0 = Instant::now();
        let out = planner.plan(&inputs)?;
        let total = t0.elapsed().as_secs_f64() * 1e3;
        let stamp_s = r as f64 * 0.25;
        let t1 = Instant::now();
        controller.set_plan(stamp_s, out.selection.path.clone());
        controller.set_pose(Isometry2::new(Vector2::zeros(), 0.0));
        std::hint::black_box(controller.tick(stamp_s + 0.05));
        let control_ms = t1.elapsed().as_secs_f64() * 1e3;
        if r < 2 {
            continue; // warm-up
        }
        let t = out.times;
        for (k, v) in
            [t.preprocess_ms, t.encode_ms, t.sampling_ms, t.selection_ms, total, control_ms].into_iter().enumerate()
        {
            stages[k].1.push(v);
        }
    }
    Ok(stages
        .into_iter()
        .map(|(stage, v)| PlannerBenchRow {
            stage,
            input: [w, h],
            p50_ms: quantile(&v, 0.5),
            p95_ms: quantile(&v, 0.95),
        })
        .collect())
}

pub fn table(rows: &[PlannerBenchRow], heading: &str) -> String {
    let mut out = format!("{heading}\n\n| stage | p50 (ms) | p95 (ms) |\n|---|---|---|\n");
    for r in rows {
        out += &format!("| {} | {:.1} | {:.1} |\n", r.stage, r.p50_ms, r.p95_ms);
    }
    if let Some(c) = rows.iter().find(|r| r.stage == "cycle") {
        out += &format!("\nplanning rate at the p50 cycle: {:.1} Hz\n", 1e3 / c.p50_ms.max(1e-9));
    }
    out
}

/// `navid bench planner` as one Markdown section (its command in the heading) with its rows.
pub fn report(
    model: &Path,
    samples: usize,
    repeats: usize,
    mode: &str,
    unguided: bool,
) -> Result<(String, Vec<PlannerBenchRow>)> {
    let goal_mode: GoalMode = serde_yaml::from_str(mode).map_err(|e| anyhow::anyhow!("--mode {mode}: {e}"))?;
    let rows = bench_planner(model, samples, repeats, goal_mode, unguided)?;
    let command = format!(
        "navid bench planner --samples {samples} --repeats {repeats} --mode {mode}{}",
        if unguided { " --unguided" } else { "" }
    );
    let heading = format!(
        "Planning cycle of {} ({mode}, {samples} samples, 10 DDPM steps, guidance after t <= 6); `{command}`",
        model.display()
    );
    Ok((table(&rows, &heading), rows))
}
