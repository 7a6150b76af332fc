//! `navid report`: the outcome of a recorded closed-loop run — goal reached, collisions, path
//! length, sim time, plans and commands, the largest commanded speeds — from the simulator's
//! ground truth and the stack's topics in the log. With a goal, "reached" is the ground truth
//! (the run ends within `radius` of it); what the stack itself declared on /goal_reached is kept
//! apart, since an image-goal localiser can declare arrival in the wrong place.

use std::path::Path;

use anyhow::{Context, Result};
use navid_bag::Bag;
use navid_msgs::cdr::from_cdr;
use navid_msgs::diagnostic_msgs::DiagnosticArray;
use navid_msgs::geometry_msgs::{PoseStamped, TwistStamped};
use navid_msgs::std_msgs::{Bool, UInt32};
use serde::{Deserialize, Serialize};

use crate::run_outcome::{classify, longest_still_s, Classification, CommandState, RunTrace};

#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// The run ended within the radius of the goal (without a goal: as declared).
    pub goal_reached: bool,
    /// The stack published /goal_reached true.
    pub declared_reached: bool,
    /// Distance from the last true pose to `goal` (map), when one was given.
    pub final_goal_distance_m: Option<f64>,
    pub collisions: u32,
    pub path_length_m: f64,
    pub sim_time_s: f64,
    pub plans: usize,
    pub commands: usize,
    pub max_linear_mps: f64,
    pub max_angular_rps: f64,
    /// Sim time from the start until the true pose first came within the radius of the goal.
    #[serde(default)]
    pub time_to_goal_s: Option<f64>,
    /// Why the run ended as it did (with a goal; see [`crate::run_outcome`]).
    #[serde(default)]
    pub classification: Option<Classification>,
    /// The longest stretch the controller stood still outside a recovery and not at the goal.
    #[serde(default)]
    pub longest_still_s: f64,
    /// Commands sent by a recovery (spin, back up, wait).
    #[serde(default)]
    pub recovery_commands: usize,
    /// Distance from the true pose to the goal when the stack first declared it reached.
    #[serde(default)]
    pub declared_goal_distance_m: Option<f64>,
    /// Image goals: how well the localisation held ([`crate::localisation_score`]).
    #[serde(default)]
    pub localisation: Option<crate::localisation_score::LocalisationScore>,
}

/// The radius of "reached" when none is given (`navid report --radius`).
pub const DEFAULT_GOAL_RADIUS_M: f64 = 0.5;

pub fn report(bag: &Path, goal: Option<[f64; 2]>, radius_m: f64) -> Result<RunReport> {
    let bag_file = Bag::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    let mut r = RunReport::default();
    let mut poses: Vec<(f64, [f64; 2])> = Vec::new();
    let mut collisions: Vec<(f64, u32)> = Vec::new();
    let mut commands: Vec<CommandState> = Vec::new();
    let mut errors = 0usize;
    let mut declared_at_s: Option<f64> = None;
    bag_file.scan(|channel, msg| match channel.topic.as_str() {
        "/sim/pose" => match from_cdr::<PoseStamped>(msg.data) {
            Ok(p) => poses.push((p.header.stamp.to_secs_f64(), [p.pose.position.x, p.pose.position.y])),
            Err(_) => errors += 1,
        },
        "/sim/collisions" => match from_cdr::<UInt32>(msg.data) {
            Ok(c) => {
                r.collisions = r.collisions.max(c.data);
                collisions.push((msg.log_time as f64 * 1e-9, c.data));
            }
            Err(_) => errors += 1,
        },
        "/controller/diagnostics" => {
            if let Ok(array) = from_cdr::<DiagnosticArray>(msg.data) {
                commands.extend(array.status.iter().map(|s| command_state(array.header.stamp.to_secs_f64(), s)));
            }
        }
        "/goal_reached" if from_cdr::<Bool>(msg.data).is_ok_and(|b| b.data) => {
            r.declared_reached = true;
            let t = msg.log_time as f64 * 1e-9;
            declared_at_s = Some(declared_at_s.map_or(t, |d: f64| d.min(t)));
        }
        "/plan" => r.plans += 1,
        "/cmd_vel" => {
            r.commands += 1;
            // Either command type: TwistStamped or plain Twist.
            let twist = from_cdr::<TwistStamped>(msg.data)
                .map(|t| t.twist)
                .or_else(|_| from_cdr::<navid_msgs::geometry_msgs::Twist>(msg.data));
            if let Ok(t) = twist {
                r.max_linear_mps = r.max_linear_mps.max(t.linear.x.abs());
                r.max_angular_rps = r.max_angular_rps.max(t.angular.z.abs());
            }
        }
        _ => {}
    });
    if errors > 0 {
        anyhow::bail!("{}: {errors} undecodable /sim messages", bag.display());
    }
    if poses.is_empty() {
        anyhow::bail!("{}: no /sim/pose (a run recorded from the simulator is needed)", bag.display());
    }
    poses.sort_by(|a, b| a.0.total_cmp(&b.0));
    r.path_length_m = poses.windows(2).map(|w| (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1])).sum();
    r.sim_time_s = poses[poses.len() - 1].0 - poses[0].0;
    let last = poses[poses.len() - 1].1;
    r.final_goal_distance_m = goal.map(|g| (last[0] - g[0]).hypot(last[1] - g[1]));
    r.goal_reached = match r.final_goal_distance_m {
        Some(d) => d <= radius_m,
        None => r.declared_reached,
    };
    let t0 = poses[0].0;
    if let (Some(g), Some(t)) = (goal, declared_at_s) {
        let i = poses.partition_point(|p| p.0 <= t).saturating_sub(1);
        r.declared_goal_distance_m = Some((poses[i].1[0] - g[0]).hypot(poses[i].1[1] - g[1]));
    }
    if let Some(g) = goal {
        r.time_to_goal_s =
            poses.iter().find(|(_, p)| (p[0] - g[0]).hypot(p[1] - g[1]) <= radius_m).map(|(t, _)| t - t0);
        collisions.sort_by(|a, b| a.0.total_cmp(&b.0));
        commands.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let trace = RunTrace {
            poses: &poses,
            collisions: &collisions,
            commands: &commands,
            goal: g,
            reached: r.goal_reached,
            declared: r.declared_reached,
        };
        r.classification = Some(classify(&trace));
    }
    r.longest_still_s = longest_still_s(&commands);
    r.recovery_commands = commands.iter().filter(|c| c.state == "recovery").count();
    Ok(r)
}

/// A controller status of /controller/diagnostics as the classification reads it.
fn command_state(t_s: f64, status: &navid_msgs::diagnostic_msgs::DiagnosticStatus) -> CommandState {
    let value = |key: &str| status.values.iter().find(|v| v.key == key).map(|v| v.value.clone());
    let number = |key: &str| value(key).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    CommandState {
        t_s,
        linear: number("linear_mps"),
        angular: number("angular_rps"),
        state: value("state").unwrap_or_default(),
        stop_reason: value("stop_reason"),
    }
}

pub fn text(r: &RunReport) -> String {
    let reached = match (r.goal_reached, r.declared_reached, r.final_goal_distance_m.is_some()) {
        (true, _, _) => "yes",
        (false, true, true) => "no (the stack declared it)",
        (false, _, _) => "no",
    };
    let mut s = format!(
        "goal reached: {}\ncollisions: {}\npath length: {:.2} m in {:.1} s of sim time\nplans: {}, commands: {} (max {:.2} m/s, {:.2} rad/s)\n",
        reached,
        r.collisions,
        r.path_length_m,
        r.sim_time_s,
        r.plans,
        r.commands,
        r.max_linear_mps,
        r.max_angular_rps
    );
    if let Some(d) = r.final_goal_distance_m {
        s += &format!("final distance to the goal: {d:.2} m\n");
    }
    if let Some(t) = r.time_to_goal_s {
        s += &format!("time to goal: {t:.1} s\n");
    }
    if let Some(d) = r.declared_goal_distance_m {
        s += &format!("declared reached {d:.2} m from the goal\n");
    }
    if let Some(l) = &r.localisation {
        s += &crate::localisation_score::text(l);
    }
    if let Some(c) = &r.classification {
        let why = c.still_reason.map(|w| format!(" ({})", w.label())).unwrap_or_default();
        s += &format!("outcome: {}{why}\n", c.outcome.label());
    }
    s += &format!(
        "longest stand-still outside recoveries: {:.1} s; recovery commands: {}\n",
        r.longest_still_s, r.recovery_commands
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_bag::{BagWriter, WriterOptions};
    use navid_msgs::builtin_interfaces::Time;
    use navid_msgs::geometry_msgs::{Point, Pose};
    use navid_msgs::std_msgs::Header;

    /// A run that drives 3 m along x and declares the goal reached at the end.
    fn run(path: &Path) {
        let mut w = BagWriter::create(path, &WriterOptions::default()).expect("bag");
        let pose = w.add_channel_for::<PoseStamped>("/sim/pose", &[]).expect("channel");
        let reached = w.add_channel_for::<Bool>("/goal_reached", &[]).expect("channel");
        for i in 0..=30 {
            let t = Time::from_secs_f64(i as f64 * 0.1);
            let msg = PoseStamped {
                header: Header::new(t, "map"),
                pose: Pose { position: Point { x: i as f64 * 0.1, y: 0.0, z: 0.0 }, ..Default::default() },
            };
            w.write(pose, t.to_nanos() as u64, t.to_nanos() as u64, &msg).expect("write");
        }
        w.write(reached, 3_000_000_000, 3_000_000_000, &Bool { data: true }).expect("write");
        w.finish().expect("finish");
    }

    #[test]
    fn reached_is_the_ground_truth_and_the_stacks_claim_is_kept_apart() {
        let dir = tempfile::tempdir().expect("tempdir");
        let bag = dir.path().join("run.mcap");
        run(&bag);
        let near = report(&bag, Some([3.2, 0.0]), 0.5).expect("report");
        assert!(near.goal_reached && near.declared_reached, "{near:?}");
        let declared = near.declared_goal_distance_m.expect("declared at 3 s, at x = 3 m");
        assert!((declared - 0.2).abs() < 1e-9, "{declared}");
        assert!((near.path_length_m - 3.0).abs() < 1e-9);
        let far = report(&bag, Some([9.0, 0.0]), 0.5).expect("report");
        assert!(!far.goal_reached && far.declared_reached, "{far:?}");
        assert!(text(&far).starts_with("goal reached: no (the stack declared it)"), "{}", text(&far));
        // Without a goal only the claim is known.
        assert!(report(&bag, None, 0.5).expect("report").goal_reached);
    }
}
