//! The planner's outputs as ROS messages: the chosen path (nav_msgs/Path), every candidate as
//! line strips (visualization_msgs/MarkerArray: guided in blue, unguided in grey, the chosen path
//! in green), and one diagnostic status per cycle (costs per candidate, chosen index, rule,
//! stage times).

use navid_model::planner::{Candidate, CycleOutput, GoalMode};
use navid_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use navid_msgs::geometry_msgs::{Point, Pose, PoseStamped, Vector3};
use navid_msgs::nav_msgs::Path;
use navid_msgs::std_msgs::{ColorRGBA, Header};
use navid_msgs::visualization_msgs::{Marker, MarkerArray};

/// Waypoints as a path; each pose faces along the path (toward the next waypoint).
pub fn path_msg(waypoints: &[[f64; 2]], header: Header) -> Path {
    let mut from = [0.0, 0.0];
    let poses = waypoints
        .iter()
        .map(|w| {
            let yaw = (w[1] - from[1]).atan2(w[0] - from[0]);
            from = *w;
            PoseStamped { header: header.clone(), pose: Pose::planar(w[0], w[1], yaw) }
        })
        .collect();
    Path { header, poses }
}

fn strip(header: &Header, ns: &str, id: i32, points: &[[f64; 2]], width: f64, color: [f32; 4]) -> Marker {
    let mut pts = vec![Point { x: 0.0, y: 0.0, z: 0.0 }];
    pts.extend(points.iter().map(|p| Point { x: p[0], y: p[1], z: 0.0 }));
    Marker {
        header: header.clone(),
        ns: ns.into(),
        id,
        type_: Marker::LINE_STRIP,
        action: Marker::ADD,
        pose: Pose::planar(0.0, 0.0, 0.0),
        scale: Vector3 { x: width, y: 0.0, z: 0.0 },
        color: ColorRGBA { r: color[0], g: color[1], b: color[2], a: color[3] },
        points: pts,
        ..Default::default()
    }
}

/// All candidates of a cycle: a DELETEALL first (so old strips vanish), then `guided/i`,
/// `unguided/i` and `chosen/0`.
pub fn candidate_markers(cycle: &CycleOutput, header: Header) -> MarkerArray {
    let mut markers = vec![Marker { header: header.clone(), action: Marker::DELETEALL, ..Default::default() }];
    for (i, c) in cycle.candidates.iter().enumerate() {
        markers.push(strip(&header, "guided", i as i32, &c.waypoints, 0.01, [0.2, 0.4, 1.0, 0.8]));
    }
    for (i, c) in cycle.unguided.iter().flatten().enumerate() {
        markers.push(strip(&header, "unguided", i as i32, &c.waypoints, 0.01, [0.6, 0.6, 0.6, 0.6]));
    }
    markers.push(strip(&header, "chosen", 0, &cycle.selection.path, 0.03, [0.1, 0.9, 0.2, 1.0]));
    MarkerArray { markers }
}

fn describe(c: &Candidate, consistent: Option<bool>, blocked: Option<bool>) -> String {
    let mut s = format!("total={:.5} collision={:.4} goal={:.4}", c.costs.total, c.costs.collision, c.costs.goal);
    if let Some(ok) = consistent {
        s += &format!(" consistent={ok}");
    }
    if let Some(b) = blocked {
        s += &format!(" blocked={b}");
    }
    s
}

/// One cycle as a diagnostic status (stamped like the frame it planned).
pub fn cycle_status(cycle: &CycleOutput, mode: GoalMode, header: &Header) -> DiagnosticStatus {
    let t = &cycle.times;
    let mut values = vec![
        KeyValue::new("stamp", format!("{:.3}", header.stamp.to_secs_f64())),
        KeyValue::new("mode", format!("{mode:?}")),
        KeyValue::new("goal_input", cycle.goal_input.as_str()),
        KeyValue::new("chosen", cycle.selection.index),
        KeyValue::new("rule", format!("{:?}", cycle.selection.rule)),
        KeyValue::new("all_blocked", cycle.selection.all_blocked),
        KeyValue::new("preprocess_ms", format!("{:.2}", t.preprocess_ms)),
        KeyValue::new("encode_ms", format!("{:.2}", t.encode_ms)),
        KeyValue::new("sampling_ms", format!("{:.2}", t.sampling_ms)),
        KeyValue::new("selection_ms", format!("{:.2}", t.selection_ms)),
    ];
    if let Some(d) = cycle.goal_distance {
        values.push(KeyValue::new("goal_distance", format!("{d:.2}")));
    }
    for (i, c) in cycle.candidates.iter().enumerate() {
        let (consistent, blocked) = (cycle.selection.consistent.get(i), cycle.selection.blocked.get(i));
        values.push(KeyValue::new(format!("candidate_{i}"), describe(c, consistent.copied(), blocked.copied())));
    }
    for (i, c) in cycle.unguided.iter().flatten().enumerate() {
        values.push(KeyValue::new(format!("unguided_{i}"), describe(c, None, None)));
    }
    let (level, message) = if cycle.selection.all_blocked {
        (
            DiagnosticStatus::WARN,
            format!("every candidate is blocked; chose {} ({:?})", cycle.selection.index, cycle.selection.rule),
        )
    } else {
        (DiagnosticStatus::OK, format!("chose candidate {} ({:?})", cycle.selection.index, cycle.selection.rule))
    };
    DiagnosticStatus { level, name: "planner: cycle".into(), message, hardware_id: String::new(), values }
}

/// The route's state in a cycle's status: the point being driven to, and a WARN when it is
/// unreachable (no progress toward it for `route.stall_s`).
pub fn add_route_status(status: &mut DiagnosticStatus, route: &navid_core::route::RouteStatus) {
    status.values.push(KeyValue::new("route_index", route.index));
    status.values.push(KeyValue::new("route_points", route.points));
    status.values.push(KeyValue::new("route_subgoal", format!("{:.2}, {:.2}", route.subgoal[0], route.subgoal[1])));
    status.values.push(KeyValue::new("route_unreachable", route.unreachable));
    if route.unreachable {
        status.level = status.level.max(DiagnosticStatus::WARN);
        status.message = format!("route point {} of {} unreachable; {}", route.index + 1, route.points, status.message);
    }
}

/// The point goal's grid path in a cycle's status: the carrot the goal cost pulled toward (odom),
/// the path's length, whether the plan is the final approach along it, and a WARN when it had to
/// cross lethal cells (no free way known).
pub fn add_grid_path_status(status: &mut DiagnosticStatus, s: &navid_core::grid_path::GridSubgoal, approach: bool) {
    status.values.push(KeyValue::new("grid_subgoal", format!("{:.2}, {:.2}", s.subgoal[0], s.subgoal[1])));
    status.values.push(KeyValue::new("grid_path_length_m", format!("{:.2}", s.path_length_m)));
    status.values.push(KeyValue::new("grid_path_goal_in_grid", s.goal_in_grid));
    status.values.push(KeyValue::new("grid_path_goal_moved_m", format!("{:.2}", s.goal_moved_m)));
    status.values.push(KeyValue::new("grid_path_blocked", s.blocked));
    status.values.push(KeyValue::new("final_approach", approach));
    if approach {
        status.message = format!("final approach along the grid path (policy's {})", status.message);
    }
    if s.blocked {
        status.level = status.level.max(DiagnosticStatus::WARN);
        status.message = format!("no free way to the goal in the cost grid; {}", status.message);
    }
}

/// A frame that was not planned (skipped, or the point goal reached), as a diagnostic status
/// stamped like the frame: every camera frame gets one answer on /plan/diagnostics.
pub fn frame_status(level: u8, message: String, header: &Header) -> DiagnosticStatus {
    DiagnosticStatus {
        level,
        name: "planner: cycle".into(),
        message,
        hardware_id: String::new(),
        values: vec![KeyValue::new("stamp", format!("{:.3}", header.stamp.to_secs_f64()))],
    }
}
