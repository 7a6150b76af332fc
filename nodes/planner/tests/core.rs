//! PlannerCore driven directly with the bundled model: frames wait for odometry, the context
//! fills at the training rate, missing inputs are reported, point goals are reached, and the
//! same inputs give the same plans.

use navid_core::CostGrid;
use navid_model::planner::GoalMode;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::{Pose, PoseStamped};
use navid_msgs::image::{PixelBuffer, PixelEncoding};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::std_msgs::Header;
use navid_planner_node::{FrameResult, GridSync, InputError, PlannerCore, PlannerParams, Skip};
use navid_ros::cost_grid::cost_grid_msg;
use navid_ros::ReceivedImage;

/// The bundled model, exact grid sync, and no start scan (what follows the scan is what these
/// tests check; `a_new_point_goal_starts_with_a_scan_toward_its_side` checks the scan).
fn params(mode: GoalMode) -> PlannerParams {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/navid_default");
    let mut p = PlannerParams { model: model.into(), mode, grid_sync: GridSync::Exact, ..Default::default() };
    p.scan.enabled = false;
    p
}

fn image(stamp_s: f64) -> ReceivedImage {
    let (w, h) = (160u32, 120u32);
    let k = (stamp_s * 10.0).round() as usize;
    let data: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            let (x, y) = ((i % w) as usize, (i / w) as usize);
            let v = if y > 60 { 90 + y as u8 } else { 150 + (((x + k) / 10) % 2) as u8 * 40 };
            [v, v, v.saturating_sub(20)]
        })
        .collect();
    ReceivedImage {
        header: Header::new(Time::from_secs_f64(stamp_s), "camera_optical_frame"),
        pixels: PixelBuffer::new(w, h, PixelEncoding::Rgb8, data).expect("pixels"),
    }
}

fn odom(stamp_s: f64, x: f64) -> Odometry {
    let mut o = Odometry {
        header: Header::new(Time::from_secs_f64(stamp_s), "odom"),
        child_frame_id: "base_link".into(),
        ..Default::default()
    };
    o.pose.pose = Pose::planar(x, 0.0, 0.0);
    o
}

fn grid(stamp_s: f64) -> navid_msgs::navid::CostGrid {
    let g = CostGrid::new(0.05, [-3.0, -3.0], 120, 120, vec![0.0; 120 * 120], 0.3).expect("grid");
    cost_grid_msg(&g, Header::new(Time::from_secs_f64(stamp_s), "odom"))
}

/// Feed 10 Hz frames with odometry and grids after each frame; the plans' paths.
fn drive(core: &mut PlannerCore, frames: usize) -> (Vec<Vec<[f64; 2]>>, Vec<Skip>) {
    let (mut plans, mut skips) = (Vec::new(), Vec::new());
    for i in 0..frames {
        let t = 10.0 + i as f64 * 0.1;
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&odom(t, 0.02 * i as f64)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        for r in results {
            match r {
                FrameResult::Plan(p) => {
                    plans.push(p.path.poses.iter().map(|q| [q.pose.position.x, q.pose.position.y]).collect())
                }
                FrameResult::Skipped { why, .. } => skips.push(why),
                FrameResult::GoalReached { .. } => panic!("no goal in this test"),
            }
        }
    }
    (plans, skips)
}

#[test]
fn frames_plan_once_the_context_is_full_and_replays_repeat() {
    let mut core = PlannerCore::new(params(GoalMode::Explore)).expect("planner");
    let (plans, skips) = drive(&mut core, 14);
    // 4 frames 0.25 s apart need 0.75 s of history: frames 0..=6 (0.6 s) are still collecting.
    assert!(skips.iter().all(|s| matches!(s, Skip::Context(_))), "{skips:?}");
    assert_eq!(skips.len(), 7, "{skips:?}");
    assert_eq!(plans.len(), 7);
    // /diagnostics counts the skipped frames by reason.
    let status = core.status("/planner_node", 0);
    let value = |k: &str| status.values.iter().find(|v| v.key == k).map(|v| v.value.clone());
    assert_eq!(
        (value("frames_skipped").as_deref(), value("frames_skipped.context").as_deref()),
        (Some("7"), Some("7"))
    );
    assert!(plans.iter().all(|p| p.len() == 8 && p.iter().all(|w| w[0].is_finite() && w[1].is_finite())));
    let mut again = PlannerCore::new(params(GoalMode::Explore)).expect("planner");
    assert_eq!(drive(&mut again, 14).0, plans, "same inputs, same plans");
}

#[test]
fn missing_inputs_are_reported_not_guessed() {
    let mut core = PlannerCore::new(params(GoalMode::PointGoal)).expect("planner");
    let (plans, skips) = drive(&mut core, 10);
    assert!(plans.is_empty());
    assert!(matches!(skips.last(), Some(Skip::NoGoal)), "{skips:?}");
    // A grid in the wrong frame is refused.
    let mut g = grid(0.0);
    g.header.frame_id = "map".into();
    assert!(matches!(core.on_grid(&g), Err(Skip::GridFrame { .. })));

    let mut core = PlannerCore::new(params(GoalMode::ImageGoal)).expect("planner");
    let (_, skips) = drive(&mut core, 10);
    assert!(matches!(skips.last(), Some(Skip::NoGoalImage)), "{skips:?}");
}

#[test]
fn a_point_goal_is_planned_toward_then_reached_once() {
    let mut core = PlannerCore::new(params(GoalMode::PointGoal)).expect("planner");
    let goal =
        PoseStamped { header: Header::new(Time::from_secs_f64(10.0), "odom"), pose: Pose::planar(2.0, 0.5, 0.0) };
    // Before any odometry a goal in odom is fine; one in base_link needs a pose.
    assert!(core.on_goal(&goal).is_ok());
    let mut rel = goal.clone();
    rel.header.frame_id = "base_link".into();
    assert!(matches!(core.on_goal(&rel), Err(InputError::NoOdometry { .. })));
    rel.header.frame_id = "map".into();
    assert!(matches!(core.on_goal(&rel), Err(InputError::NoTransform { .. })), "map needs /tf_static");
    let (plans, _) = drive(&mut core, 10);
    assert!(!plans.is_empty());
    // A goal right under the robot is reached: the first frame says so, every frame after it
    // gets an empty stop path.
    let near = PoseStamped { header: goal.header.clone(), pose: Pose::planar(0.3, 0.05, 0.0) };
    core.on_goal(&near).expect("goal");
    let mut reached = 0;
    for i in 10..14 {
        let t = 10.0 + i as f64 * 0.1;
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&odom(t, 0.2)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        for r in &results {
            match r {
                FrameResult::GoalReached { first, stop_plan } => {
                    reached += usize::from(*first);
                    assert!(stop_plan.poses.is_empty() && stop_plan.header.frame_id == "base_link");
                }
                FrameResult::Plan(_) => panic!("planned past the goal"),
                FrameResult::Skipped { why, .. } => panic!("skipped: {why}"),
            }
        }
    }
    assert_eq!(reached, 1);
}

#[test]
fn a_goal_in_map_waits_for_tf_static_then_lands_in_odom() {
    use navid_msgs::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
    use navid_msgs::tf2_msgs::TFMessage;
    let p = PlannerParams { point_goal: vec![3.0, 1.0], point_goal_frame: "map".into(), ..params(GoalMode::PointGoal) };
    let mut core = PlannerCore::new(p).expect("planner");
    assert_eq!(core.goal_from_params(), None, "map is unknown before /tf_static");
    // odom's origin at map (1, 1), yawed +90°: map (3, 1) is odom (0, -2).
    core.on_tf_static(&TFMessage {
        transforms: vec![TransformStamped {
            header: Header::new(Time::default(), "map"),
            child_frame_id: "odom".into(),
            transform: Transform {
                translation: Vector3 { x: 1.0, y: 1.0, z: 0.0 },
                rotation: Quaternion::from_yaw(std::f64::consts::FRAC_PI_2),
            },
        }],
    });
    let goal = PoseStamped { header: Header::new(Time::default(), "map"), pose: Pose::planar(3.0, 1.0, 0.0) };
    let g = core.on_goal(&goal).expect("map goal");
    assert!((g[0] - 0.0).abs() < 1e-9 && (g[1] + 2.0).abs() < 1e-9, "{g:?}");
}

/// With `grid_sync:=exact` a frame waits for its own grid even when newer frames arrive first
/// (a lockstep replay sends the next frame before the cost map has answered), and every frame
/// gets exactly one result, in order.
#[test]
fn exact_grid_sync_waits_for_each_frames_grid_in_order() {
    let mut core = PlannerCore::new(params(GoalMode::Explore)).expect("planner");
    let stamp = |r: &FrameResult| match r {
        FrameResult::Plan(p) => p.path.header.stamp.to_secs_f64(),
        FrameResult::Skipped { stamp_ns, .. } => *stamp_ns as f64 * 1e-9,
        FrameResult::GoalReached { stop_plan, .. } => stop_plan.header.stamp.to_secs_f64(),
    };
    let mut answered = Vec::new();
    let mut t = 1.0;
    answered.extend(core.on_image(&image(t)));
    answered.extend(core.on_odom(&odom(t, 0.0)));
    for k in 1..8 {
        let next = 1.0 + k as f64 * 0.25;
        answered.extend(core.on_odom(&odom(next - 0.1, 0.0)));
        answered.extend(core.on_image(&image(next)));
        answered.extend(core.on_odom(&odom(next, 0.0)));
        // The grid of the previous frame comes after the next frame.
        answered.extend(core.on_grid(&grid(t)).expect("grid"));
        t = next;
    }
    let stamps: Vec<f64> = answered.iter().map(stamp).collect();
    let want: Vec<f64> = (0..7).map(|k| 1.0 + k as f64 * 0.25).collect();
    assert_eq!(stamps, want);
    assert!(answered.iter().skip(3).all(|r| matches!(r, FrameResult::Plan(_))), "frames after the context plan");
}

/// With `grid_sync:=exact` a newer frame does not make an older one plan with a clamped pose:
/// it waits for odometry at or after its stamp, whichever topic arrives first.
#[test]
fn exact_sync_waits_for_odometry_even_behind_a_newer_frame() {
    let mut core = PlannerCore::new(params(GoalMode::Explore)).expect("planner");
    let mut early = core.on_odom(&odom(0.95, 0.0));
    early.extend(core.on_image(&image(1.0)));
    early.extend(core.on_grid(&grid(1.0)).expect("grid"));
    early.extend(core.on_image(&image(1.25)));
    early.extend(core.on_grid(&grid(1.25)).expect("grid"));
    assert!(early.is_empty(), "{} results before odometry covered the first frame", early.len());
    let released = core.on_odom(&odom(1.3, 0.0));
    assert_eq!(released.len(), 2, "both frames once odometry passes them");
}

/// With `goal_image_sync:=exact` an image-goal frame waits for the subgoal image stamped at or
/// after it (topomap_node's answer for that frame), not the one that happened to be there, and
/// for the frame's turn goal and subgoal path.
#[test]
fn exact_goal_image_sync_waits_for_the_frames_subgoal() {
    let p = PlannerParams { goal_image_sync: GridSync::Exact, ..params(GoalMode::ImageGoal) };
    let mut core = PlannerCore::new(p).expect("planner");
    core.on_goal_image(&image(0.5)).expect("goal image");
    let mut early = core.on_image(&image(1.0));
    early.extend(core.on_odom(&odom(1.0, 0.0)));
    early.extend(core.on_grid(&grid(1.0)).expect("grid"));
    assert!(early.is_empty(), "planned before its subgoal arrived");
    let released = core.on_goal_image(&image(1.0)).expect("goal image");
    assert!(released.is_empty(), "the frame's turn goal has not come yet");
    let released = core.on_turn_goal(&turn_goal(1.0, 0.0)).expect("turn goal");
    assert!(released.is_empty(), "the frame's subgoal path has not come yet");
    let released = core.on_subgoal_path(&subgoal_path(1.0, &[])).expect("subgoal path");
    assert_eq!(released.len(), 1);
}

/// topomap_node's turn goal (the route's bearing where the map turns in place), in base_link.
fn turn_goal(stamp_s: f64, bearing: f64) -> PoseStamped {
    PoseStamped {
        header: Header::new(Time::from_secs_f64(stamp_s), "base_link"),
        pose: Pose::planar(0.0, 0.0, bearing),
    }
}

/// A turn goal makes the plan a turn in place (a path straight to that side) until the robot's
/// heading is within `turn_goal.tolerance_rad` of it, then the policy's paths come back; the
/// same bearing repeated on every frame is the same turn, not a new one.
#[test]
fn a_turn_goal_turns_the_robot_in_place_before_the_policy_drives() {
    // Without the map's point subgoals, so that a frame waits for its turn goal alone.
    let p = PlannerParams { goal_image_sync: GridSync::Exact, point_subgoals: false, ..params(GoalMode::ImageGoal) };
    let mut core = PlannerCore::new(p).expect("planner");
    core.on_goal_image(&image(100.0)).expect("goal image");
    let mut kinds = Vec::new();
    for i in 0..20 {
        let t = 10.0 + i as f64 * 0.1;
        // The robot turns left at 0.1 rad per frame from yaw 0.
        let yaw = 0.1 * i as f64;
        let mut o = odom(t, 0.0);
        o.pose.pose = Pose::planar(0.0, 0.0, yaw);
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&o));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        results.extend(core.on_turn_goal(&turn_goal(t, 1.25)).expect("turn goal"));
        for r in results {
            if let FrameResult::Plan(p) = r {
                let pts: Vec<[f64; 2]> = p.path.poses.iter().map(|q| [q.pose.position.x, q.pose.position.y]).collect();
                let sideways = pts.iter().all(|w| w[0] == 0.0 && w[1] > 0.0);
                kinds.push((yaw, sideways));
            }
        }
    }
    assert!(!kinds.is_empty());
    for (yaw, sideways) in &kinds {
        // Asked at yaw 0 for +1.25 rad: turning while more than 0.2 rad short of it.
        assert_eq!(*sideways, *yaw < 1.05, "yaw {yaw}: sideways {sideways} ({kinds:?})");
    }
    assert!(kinds.iter().any(|k| k.1) && kinds.iter().any(|k| !k.1), "{kinds:?}");
    assert!(matches!(core.on_turn_goal(&turn_goal(12.0, f64::NAN)), Err(InputError::TurnNotFinite { .. })));
    let mut wrong_frame = turn_goal(12.0, 1.0);
    wrong_frame.header.frame_id = "odom".into();
    let refused = core.on_turn_goal(&wrong_frame);
    assert!(matches!(refused, Err(InputError::WrongFrame { what: "turn goal", .. })), "a turn goal is in base_link");
}

/// A new point goal starts with a turn in place away from the goal (plans straight beside the
/// robot, `scan_remaining_rad` on the cycle) until the robot faces the goal again, 2π − |bearing|
/// later; then the policy drives. A goal on the other side scans the other way.
#[test]
fn a_new_point_goal_starts_with_a_scan_that_ends_facing_it() {
    let mut p = params(GoalMode::PointGoal);
    p.scan = navid_core::scan::ScanConfig::default();
    let mut core = PlannerCore::new(p).expect("planner");
    // A Cell, so the test can read the yaw between runs of the closure that turns it.
    let yaw = std::cell::Cell::new(0.0f64);
    let run = |core: &mut PlannerCore, goal: [f64; 2], from: usize, frames: usize| {
        let goal = PoseStamped {
            header: Header::new(Time::from_secs_f64(10.0), "odom"),
            pose: Pose::planar(goal[0], goal[1], 0.0),
        };
        core.on_goal(&goal).expect("goal");
        let mut kinds = Vec::new();
        for i in from..from + frames {
            let t = 10.0 + i as f64 * 0.1;
            let mut o = odom(t, 0.0);
            o.pose.pose = Pose::planar(0.0, 0.0, yaw.get());
            let mut results = core.on_image(&image(t));
            results.extend(core.on_odom(&o));
            results.extend(core.on_grid(&grid(t)).expect("grid"));
            for r in results {
                if let FrameResult::Plan(p) = r {
                    let pts: Vec<[f64; 2]> =
                        p.path.poses.iter().map(|q| [q.pose.position.x, q.pose.position.y]).collect();
                    let side = if pts.iter().all(|w| w[0] == 0.0 && w[1] > 0.0) {
                        1
                    } else if pts.iter().all(|w| w[0] == 0.0 && w[1] < 0.0) {
                        -1
                    } else {
                        0
                    };
                    assert_eq!(side != 0, status_value(&p.cycle, "scan_remaining_rad").is_some());
                    // The robot turns 0.3 rad a frame the way the plan points.
                    yaw.set(yaw.get() + 0.3 * side as f64);
                    kinds.push(side);
                }
            }
        }
        kinds
    };
    // A goal behind on the left, at bearing 2.03 rad: the scan turns right 2π − 2.03 = 4.25 rad,
    // at 0.3 rad a frame 15 frames of turning, and ends within a frame's turn of the goal.
    let bearing = 2.0f64.atan2(-1.0);
    let kinds = run(&mut core, [-1.0, 2.0], 0, 40);
    let turning: Vec<i32> = kinds.iter().copied().take_while(|k| *k != 0).collect();
    assert_eq!(turning, vec![-1; 15], "{kinds:?}");
    assert!(kinds[15..].iter().all(|k| *k == 0), "then the policy drives: {kinds:?}");
    assert!(
        navid_core::control::wrap_angle(yaw.get() - bearing).abs() < 0.3,
        "faces yaw {}, the goal {bearing}",
        yaw.get()
    );
    // A new goal (the robot faces yaw −4.5, about 1.78) at bearing −3.82, that is 2.47 on the
    // left: the scan turns right again, away from it.
    let kinds = run(&mut core, [-1.0, -2.0], 40, 20);
    assert!(kinds.first() == Some(&-1) && kinds.iter().all(|k| *k != 1), "{kinds:?}");
    let status = core.status("/planner_node", 0);
    assert_eq!(status_value(&status, "scans").as_deref(), Some("2"));
}

/// A route (a `nav_msgs/Path` on goal_path) is followed point by point: the cycle status names
/// the point being driven to, it advances as the robot comes near, and only the last point is
/// the goal that gets reached.
#[test]
fn a_route_advances_its_points_in_order_and_only_the_last_is_reached() {
    use navid_msgs::nav_msgs::Path;
    let mut core = PlannerCore::new(params(GoalMode::PointGoal)).expect("planner");
    let points = [[2.5, 0.0], [4.0, 0.0]];
    let route = Path {
        header: Header::new(Time::from_secs_f64(10.0), "odom"),
        poses: points
            .iter()
            .map(|p| PoseStamped { header: Header::new(Time::default(), "odom"), pose: Pose::planar(p[0], p[1], 0.0) })
            .collect(),
    };
    assert_eq!(core.on_goal_path(&route), Ok(2));
    let empty = Path { header: route.header.clone(), poses: Vec::new() };
    assert!(
        matches!(core.on_goal_path(&empty), Err(InputError::Route(navid_core::route::RouteError::Empty))),
        "an empty route is refused"
    );
    let value = |status: &navid_msgs::diagnostic_msgs::DiagnosticStatus, key: &str| {
        status.values.iter().find(|v| v.key == key).map(|v| v.value.clone())
    };
    let mut indices = Vec::new();
    let mut reached = 0;
    // The robot moves 0.15 m per frame along x; plans start at frame 7 (1.05 m).
    for i in 0..30 {
        let t = 10.0 + i as f64 * 0.1;
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&odom(t, 0.15 * i as f64)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        for r in results {
            match r {
                FrameResult::Plan(p) => {
                    assert_eq!(value(&p.cycle, "route_points").as_deref(), Some("2"));
                    indices.push(value(&p.cycle, "route_index").expect("route_index"));
                }
                FrameResult::GoalReached { first, .. } => reached += usize::from(first),
                FrameResult::Skipped { .. } => {}
            }
        }
    }
    // Point 0 until the robot is within 1 m of (2.5, 0), then point 1; the goal once, at the end.
    assert!(indices.first().is_some_and(|i| i == "0") && indices.last().is_some_and(|i| i == "1"), "{indices:?}");
    assert!(indices.windows(2).all(|w| w[0] <= w[1]), "the index never goes back: {indices:?}");
    assert_eq!(reached, 1);
}

/// A wall across the straight line to a point goal, open above y = 1: the goal cost pulls toward
/// a carrot on the grid's way round (reported on the cycle, the path in odom on `grid_path`);
/// with `grid_path.enabled:=false` it pulls straight at the goal and no grid path is made.
/// The 6 m grid of `grid` with cost 1 wherever `obstacle(x, y)` (odom, cell centres).
fn grid_with(stamp_s: f64, obstacle: impl Fn(f64, f64) -> bool) -> navid_msgs::navid::CostGrid {
    let (n, r, origin) = (120, 0.05, [-3.0, -3.0]);
    let cells = (0..n * n)
        .map(|k| {
            let (x, y) = (origin[0] + ((k % n) as f64 + 0.5) * r, origin[1] + ((k / n) as f64 + 0.5) * r);
            if obstacle(x, y) {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let g = CostGrid::new(r, origin, n, n, cells, 0.3).expect("grid");
    cost_grid_msg(&g, Header::new(Time::from_secs_f64(stamp_s), "odom"))
}

fn status_value(status: &navid_msgs::diagnostic_msgs::DiagnosticStatus, key: &str) -> Option<String> {
    status.values.iter().find(|v| v.key == key).map(|v| v.value.clone())
}

/// `frames` cycles of a robot standing at the origin with a point goal at `goal` (odom) and the
/// grid `grid_with(obstacle)`: the plans made.
fn plans_toward(
    p: PlannerParams,
    goal: [f64; 2],
    frames: usize,
    obstacle: impl Fn(f64, f64) -> bool + Copy,
) -> Vec<navid_planner_node::PlanOutput> {
    let mut core = PlannerCore::new(p).expect("planner");
    let goal = PoseStamped {
        header: Header::new(Time::from_secs_f64(10.0), "odom"),
        pose: Pose::planar(goal[0], goal[1], 0.0),
    };
    core.on_goal(&goal).expect("goal");
    let mut plans = Vec::new();
    for i in 0..frames {
        let t = 10.0 + i as f64 * 0.1;
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&odom(t, 0.0)));
        results.extend(core.on_grid(&grid_with(t, obstacle)).expect("grid"));
        plans.extend(results.into_iter().filter_map(|r| match r {
            FrameResult::Plan(p) => Some(*p),
            _ => None,
        }));
    }
    plans
}

#[test]
fn a_point_goal_behind_a_wall_is_approached_along_the_grid_path() {
    let value = status_value;
    let run = |enabled: bool| {
        let mut p = params(GoalMode::PointGoal);
        p.grid_path.enabled = enabled;
        plans_toward(p, [2.0, 0.0], 8, |x, y| (x - 1.0).abs() < 0.1 && y < 1.0)
    };
    let plans = run(true);
    assert!(!plans.is_empty());
    for p in &plans {
        let carrot = value(&p.cycle, "grid_subgoal").expect("grid_subgoal");
        let y: f64 = carrot.split(", ").nth(1).and_then(|v| v.parse().ok()).expect("y");
        assert!(y > 0.5, "the carrot leads round the wall's open end: {carrot}");
        assert_eq!(value(&p.cycle, "grid_path_blocked").as_deref(), Some("false"));
        let path = p.grid_path.as_ref().expect("grid path");
        assert_eq!(path.header.frame_id, "odom");
        assert!(path.poses.iter().all(|q| !((q.pose.position.x - 1.0).abs() < 0.1 && q.pose.position.y < 1.0)));
    }
    for p in run(false) {
        assert!(p.grid_path.is_none() && value(&p.cycle, "grid_subgoal").is_none());
    }
}

/// A point goal nearer than `grid_path.final_approach_m` along a free grid path: `/plan` is that
/// path (ending at the goal, in base_link), not the policy's fixed-length one.
#[test]
fn a_near_point_goal_is_approached_along_the_grid_path() {
    let value = status_value;
    let mut core = PlannerCore::new(params(GoalMode::PointGoal)).expect("planner");
    let goal =
        PoseStamped { header: Header::new(Time::from_secs_f64(10.0), "odom"), pose: Pose::planar(0.8, 0.3, 0.0) };
    core.on_goal(&goal).expect("goal");
    let mut planned = 0;
    for i in 0..8 {
        let t = 10.0 + i as f64 * 0.1;
        let mut results = core.on_image(&image(t));
        results.extend(core.on_odom(&odom(t, 0.0)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        for r in results {
            if let FrameResult::Plan(p) = r {
                planned += 1;
                assert_eq!(value(&p.cycle, "final_approach").as_deref(), Some("true"));
                let end = p.path.poses.last().expect("a path").pose.position;
                assert!((end.x - 0.8).abs() < 1e-9 && (end.y - 0.3).abs() < 1e-9, "ends at the goal: {end:?}");
                assert!(p.path.poses.windows(2).all(|w| {
                    let (a, b) = (&w[0].pose.position, &w[1].pose.position);
                    (a.x - b.x).hypot(a.y - b.y) < 0.2
                }));
            }
        }
    }
    assert!(planned > 0);
}

/// A 160x120 view of a scene whose columns are bearings, looking `shift_px` columns to the
/// right of the view at shift 0.
fn scene(stamp_s: f64, shift_px: i32) -> ReceivedImage {
    let (w, h) = (160u32, 120u32);
    let data: Vec<u8> = (0..w * h)
        .flat_map(|i| {
            let (x, y) = (f64::from((i % w) as i32 + shift_px), f64::from(i / w));
            let v = 120.0 + 50.0 * (0.21 * x).sin() + 40.0 * (0.053 * x + 0.02 * y).cos() + 20.0 * (0.5 * x).sin();
            let g = v.clamp(0.0, 255.0) as u8;
            [g, g, g.saturating_sub(10)]
        })
        .collect();
    ReceivedImage {
        header: Header::new(Time::from_secs_f64(stamp_s), "camera_optical_frame"),
        pixels: PixelBuffer::new(w, h, PixelEncoding::Rgb8, data).expect("pixels"),
    }
}

/// The cycle statuses of image-goal cycles whose subgoal image is the scene at shift 0 and
/// whose frames look `shift_px` to its right.
fn compass_cycles(enabled: bool, shift_px: i32) -> Vec<navid_planner_node::PlanOutput> {
    let mut p = params(GoalMode::ImageGoal);
    p.compass.enabled = enabled;
    let mut core = PlannerCore::new(p).expect("planner");
    core.on_goal_image(&scene(5.0, 0)).expect("goal image");
    let mut plans = Vec::new();
    for i in 0..12 {
        let t = 10.0 + i as f64 * 0.25;
        let mut results = core.on_image(&scene(t, shift_px));
        results.extend(core.on_odom(&odom(t, 0.0)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        plans.extend(results.into_iter().filter_map(|r| match r {
            FrameResult::Plan(p) => Some(*p),
            _ => None,
        }));
    }
    plans
}

/// With `compass.enabled` a view turned off its subgoal image's is read as the turn back, and
/// the policy gets a point goal along it: a view to the right of the subgoal's (the scene moved
/// left) bends the plan left. Off, the image goes to the policy as before.
#[test]
fn the_compass_turns_an_image_goal_into_a_point_goal_along_the_subgoals_bearing() {
    let end_y = |plans: &[navid_planner_node::PlanOutput]| {
        plans.last().expect("plans").path.poses.last().expect("a path").pose.position.y
    };
    let right_of_it = compass_cycles(true, 20);
    assert!(!right_of_it.is_empty());
    for p in &right_of_it {
        assert_eq!(status_value(&p.cycle, "goal_input").as_deref(), Some("point"));
        assert_eq!(status_value(&p.cycle, "compass_used").as_deref(), Some("true"));
        let yaw: f64 = status_value(&p.cycle, "compass_yaw_rad").expect("reading").parse().expect("a number");
        // 20 of 160 px across 90°: atan(20 / 80) = 0.245 rad to the left.
        assert!((yaw - 0.245).abs() < 0.05, "read {yaw}");
    }
    let left_of_it = compass_cycles(true, -20);
    assert!(end_y(&right_of_it) > end_y(&left_of_it) + 0.1, "{} vs {}", end_y(&right_of_it), end_y(&left_of_it));
    for p in compass_cycles(false, 20) {
        assert_eq!(status_value(&p.cycle, "goal_input").as_deref(), Some("image"));
        assert_eq!(status_value(&p.cycle, "compass_used"), None);
    }
}

/// topomap_node's point subgoals (`topomap/subgoal_path`, odom) as image-goal cycles see them.
fn subgoal_path(stamp_s: f64, points: &[[f64; 2]]) -> navid_msgs::nav_msgs::Path {
    let header = Header::new(Time::from_secs_f64(stamp_s), "odom");
    let poses =
        points.iter().map(|p| PoseStamped { header: header.clone(), pose: Pose::planar(p[0], p[1], 0.0) }).collect();
    navid_msgs::nav_msgs::Path { header, poses }
}

/// A map point 2 m to the left turns image-goal cycles into point goals toward it (the plan
/// ends to the left, the compass is not read); the first point within `point_subgoal_lead_m` is
/// passed over for the next; an empty path gives the image back; a path in another frame is
/// refused; and with `goal_image_sync: exact` a frame waits for its path.
#[test]
fn the_maps_point_subgoals_replace_the_image_until_an_empty_path_comes() {
    let mut p = params(GoalMode::ImageGoal);
    p.goal_image_sync = GridSync::Exact;
    let mut core = PlannerCore::new(p).expect("planner");
    let mut plans = Vec::new();
    for i in 0..12 {
        let t = 10.0 + i as f64 * 0.25;
        let mut results = core.on_image(&scene(t, 0));
        results.extend(core.on_goal_image(&scene(t, 0)).expect("goal image"));
        results.extend(core.on_turn_goal(&turn_goal(t, 0.0)).expect("turn goal"));
        results.extend(core.on_odom(&odom(t, 0.0)));
        results.extend(core.on_grid(&grid(t)).expect("grid"));
        assert!(results.is_empty(), "frame {i} waits for its subgoal path: {} results", results.len());
        // Frames 0-7 follow the map's points (the first, 0.3 m off, is within the lead); 8-11 the image.
        let points: &[[f64; 2]] = if i < 8 { &[[0.0, 0.3], [0.0, 2.0]] } else { &[] };
        results.extend(core.on_subgoal_path(&subgoal_path(t, points)).expect("subgoal path"));
        plans.extend(results.into_iter().filter_map(|r| match r {
            FrameResult::Plan(p) => Some((i, *p)),
            _ => None,
        }));
    }
    assert!(plans.iter().any(|(i, _)| *i < 8) && plans.iter().any(|(i, _)| *i >= 8), "{}", plans.len());
    for (i, plan) in &plans {
        let used = status_value(&plan.cycle, "point_subgoal");
        if *i < 8 {
            assert_eq!(used.as_deref(), Some("[0.000, 2.000]"), "frame {i}");
            assert_eq!(status_value(&plan.cycle, "point_subgoal_last").as_deref(), Some("true"));
            assert_eq!(status_value(&plan.cycle, "goal_input").as_deref(), Some("point"));
            assert_eq!(status_value(&plan.cycle, "compass_used"), None);
            let end = plan.path.poses.last().expect("a path").pose.position.y;
            assert!(end > 0.2, "frame {i}: the plan bends toward the point on the left, ends at y = {end}");
        } else {
            assert_eq!(used, None, "frame {i}: an empty path gives the image back");
        }
    }
    let mut wrong = subgoal_path(20.0, &[[1.0, 0.0]]);
    wrong.header.frame_id = "map".into();
    assert!(matches!(core.on_subgoal_path(&wrong), Err(InputError::WrongFrame { .. })), "only odom is taken");
    let nan = core.on_subgoal_path(&subgoal_path(20.0, &[[f64::NAN, 0.0]]));
    assert_eq!(nan.err(), Some(InputError::SubgoalOutOfRange { stamp: 20.0 }));
}
