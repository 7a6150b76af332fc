//! The planning cycle with the bundled model: cost guidance lowers the collision cost of the
//! samples against a cost grid (compared with the same noise unguided), goal guidance pulls the
//! samples toward a point goal, and a stamp fixes the result.

mod common;

use common::bundled_planner;
use nalgebra::{Isometry2, Vector2};
use navid_core::guidance::GridInBase;
use navid_core::CostGrid;
use navid_model::planner::{Candidate, CycleInputs, CycleOutput, GoalMode, Planner, PlannerConfig};

/// A deterministic textured frame (a floor-like gradient with stripes), `w` x `h` RGB8.
fn frame(w: usize, h: usize, phase: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let stripe = if ((x + phase) / 8).is_multiple_of(2) { 40 } else { 0 };
            let floor = if y > h / 2 { 60 + (y * 100 / h) as u8 } else { 150 };
            out.extend([floor + stripe, floor, floor.saturating_sub(stripe)]);
        }
    }
    out
}

/// Cost 1 in a disc of radius `r` around `c`, falling smoothly to 0 at `r + 0.5` m.
fn disc_grid(c: [f64; 2], r: f64) -> CostGrid {
    let (n, res) = (80usize, 0.05);
    let origin = [-2.0, -2.0];
    let cells = (0..n * n)
        .map(|k| {
            let p = [origin[0] + ((k % n) as f64 + 0.5) * res, origin[1] + ((k / n) as f64 + 0.5) * res];
            let d = ((p[0] - c[0]).hypot(p[1] - c[1]) - r).max(0.0);
            (1.0 - d / 0.5).max(0.0).powi(2) as f32
        })
        .collect();
    CostGrid::new(res, origin, n, n, cells, 0.0).expect("grid")
}

fn run(
    planner: &Planner,
    mode: GoalMode,
    grid: Option<&CostGrid>,
    goal: Option<[f64; 2]>,
    stamp_ns: i64,
) -> CycleOutput {
    let [w, h] = planner.model.image_size;
    let frames: Vec<Vec<u8>> = (0..=planner.model.context_size).map(|k| frame(w, h, k)).collect();
    let refs: Vec<&[u8]> = frames.iter().map(|f| f.as_slice()).collect();
    let goal_image = frame(w, h, 3);
    let inputs = CycleInputs {
        observations: &refs,
        mode,
        goal_image: Some(&goal_image),
        goal_in_base: goal,
        grid: grid.map(|g| GridInBase { grid: g, grid_from_base: Isometry2::new(Vector2::zeros(), 0.0) }),
        previous: None,
        stamp_ns,
    };
    planner.plan(&inputs).expect("a plan")
}

fn mean(c: &[Candidate], f: impl Fn(&Candidate) -> f64) -> f64 {
    c.iter().map(f).sum::<f64>() / c.len() as f64
}

#[test]
fn collision_guidance_lowers_the_collision_cost_of_the_same_noise() {
    let config = PlannerConfig { publish_unguided: true, ..Default::default() };
    let planner = bundled_planner(config);
    // Where the model goes unguided, put an obstacle across the middle of its paths.
    let free = run(&planner, GoalMode::Explore, None, None, 1_000);
    let unguided = free.unguided.clone().expect("unguided samples");
    let mid: [f64; 2] = [0, 1].map(|k| mean(&unguided, |c| c.waypoints[4][k]));
    let grid = disc_grid(mid, 0.1);
    let out = run(&planner, GoalMode::Explore, Some(&grid), None, 1_000);
    let unguided = out.unguided.as_ref().expect("unguided samples");
    let paths = |c: &[Candidate]| c.iter().map(|c| c.waypoints.clone()).collect::<Vec<_>>();
    assert_eq!(paths(unguided), paths(&free.unguided.expect("same")), "unguided samples do not depend on the grid");
    let before = mean(unguided, |c| c.costs.collision);
    let after = mean(&out.candidates, |c| c.costs.collision);
    assert!(before > 1.0, "the obstacle sits on the unguided paths (mean collision cost {before})");
    assert!(after < 0.9 * before, "guided {after} vs unguided {before}");
    assert!(out.candidates[out.selection.index].costs.collision <= after + 1e-12, "the cheapest is chosen");
}

#[test]
fn goal_guidance_pulls_samples_toward_a_point_goal() {
    let planner = bundled_planner(PlannerConfig { publish_unguided: true, ..Default::default() });
    let goal = [0.3, 1.5];
    let out = run(&planner, GoalMode::PointGoal, None, Some(goal), 2_000);
    let unguided = out.unguided.as_ref().expect("unguided samples");
    let before = mean(unguided, |c| c.costs.goal);
    let after = mean(&out.candidates, |c| c.costs.goal);
    assert!(after < 0.9 * before, "guided {after} vs unguided {before}");
}

#[test]
fn a_stamp_and_a_seed_fix_the_plan() {
    let planner = bundled_planner(PlannerConfig::default());
    let grid = disc_grid([0.6, 0.0], 0.1);
    let a = run(&planner, GoalMode::ImageGoal, Some(&grid), None, 5_000);
    let b = run(&planner, GoalMode::ImageGoal, Some(&grid), None, 5_000);
    let c = run(&planner, GoalMode::ImageGoal, Some(&grid), None, 5_001);
    assert_eq!(a.candidates, b.candidates);
    assert_eq!(a.selection, b.selection);
    assert_ne!(a.candidates, c.candidates);
    assert!(a.goal_distance.is_some_and(|d| d.is_finite()), "image goals get a distance");
    // Missing inputs are errors, not guesses.
    let [w, h] = planner.model.image_size;
    let f = frame(w, h, 0);
    let refs = vec![f.as_slice(); planner.model.context_size + 1];
    let inputs = CycleInputs {
        observations: &refs,
        mode: GoalMode::PointGoal,
        goal_image: None,
        goal_in_base: None,
        grid: None,
        previous: None,
        stamp_ns: 0,
    };
    assert!(planner.plan(&inputs).is_err());
}

/// The bundled model takes point goals: without any guidance, the same noise bends toward a goal
/// on the left or on the right; `point_goal_input: masked` hides the goal and the side no longer
/// matters.
#[test]
fn the_point_goal_input_alone_steers_the_samples_toward_the_goal_side() {
    use navid_model::planner::{GoalInputKind, PointGoalInput};
    let unguided = |input| {
        let mut config = PlannerConfig { point_goal_input: input, ..Default::default() };
        config.guidance.enabled = false;
        bundled_planner(config)
    };
    let planner = unguided(PointGoalInput::Auto);
    let end_y = |out: &CycleOutput| mean(&out.candidates, |c| c.waypoints[7][1]);
    let left = run(&planner, GoalMode::PointGoal, None, Some([2.0, 2.0]), 3_000);
    let right = run(&planner, GoalMode::PointGoal, None, Some([2.0, -2.0]), 3_000);
    assert_eq!(left.goal_input, GoalInputKind::Point);
    assert!(end_y(&left) > end_y(&right) + 0.2, "left {} right {}", end_y(&left), end_y(&right));
    assert!(end_y(&left) > 0.0 && end_y(&right) < 0.0, "left {} right {}", end_y(&left), end_y(&right));

    let masked = unguided(PointGoalInput::Masked);
    let left = run(&masked, GoalMode::PointGoal, None, Some([2.0, 2.0]), 3_000);
    let right = run(&masked, GoalMode::PointGoal, None, Some([2.0, -2.0]), 3_000);
    assert_eq!(left.goal_input, GoalInputKind::Masked);
    assert_eq!(
        left.candidates.iter().map(|c| &c.waypoints).collect::<Vec<_>>(),
        right.candidates.iter().map(|c| &c.waypoints).collect::<Vec<_>>()
    );
}
