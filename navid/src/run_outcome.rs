//! Why a closed-loop run ended as it did: reached, declared reached away from the goal, stuck
//! (with the reason the robot stood still), collided and stuck, or timed out while moving. Read
//! from the run's ground truth (/sim/pose, /sim/collisions) and the controller's per-command
//! statuses (/controller/diagnostics), so the taxonomy is the same for every stack that logs them.

use serde::{Deserialize, Serialize};

/// A run without `STUCK_PROGRESS_M` of progress toward the goal over its last `STUCK_WINDOW_S`
/// is stuck.
pub const STUCK_WINDOW_S: f64 = 10.0;
pub const STUCK_PROGRESS_M: f64 = 0.3;
/// A collision up to this long before the stuck window counts as its cause.
const COLLISION_LEAD_S: f64 = 5.0;
/// A command slower than this (m/s, rad/s) stands still.
const STILL: f64 = 1e-3;

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Reached,
    /// The stack declared the goal reached, but the robot ended outside the radius.
    DeclaredAway,
    /// No progress toward the goal at the end; `still_reason` says what held the robot.
    Stuck,
    /// Stuck right after a collision.
    CollidedStuck,
    /// Still making progress when time ran out.
    TimedOutMoving,
}

impl Outcome {
    pub const ALL: [Outcome; 5] =
        [Outcome::Reached, Outcome::DeclaredAway, Outcome::Stuck, Outcome::CollidedStuck, Outcome::TimedOutMoving];

    pub fn label(self) -> &'static str {
        match self {
            Outcome::Reached => "reached",
            Outcome::DeclaredAway => "declared away",
            Outcome::Stuck => "stuck",
            Outcome::CollidedStuck => "collided, stuck",
            Outcome::TimedOutMoving => "timed out moving",
        }
    }
}

/// What the controller did while the robot made no progress (the most frequent state of the
/// stuck window's commands).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum StillReason {
    /// The collision monitor held the robot.
    MonitorHolding,
    /// No plan, a stale plan or an empty one.
    NoPlan,
    /// Following plans that only turn it in place.
    TurningInPlace,
    /// Recoveries were running.
    Recovery,
    /// Moving, but not toward the goal.
    Wandering,
    /// The log has no controller statuses.
    Unknown,
}

impl StillReason {
    pub const ALL: [StillReason; 6] = [
        StillReason::MonitorHolding,
        StillReason::NoPlan,
        StillReason::TurningInPlace,
        StillReason::Recovery,
        StillReason::Wandering,
        StillReason::Unknown,
    ];

    pub fn label(self) -> &'static str {
        match self {
            StillReason::MonitorHolding => "monitor holding",
            StillReason::NoPlan => "no plan",
            StillReason::TurningInPlace => "turning in place",
            StillReason::Recovery => "recovery",
            StillReason::Wandering => "wandering",
            StillReason::Unknown => "unknown",
        }
    }
}

/// One controller command as its status on /controller/diagnostics gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandState {
    pub t_s: f64,
    pub linear: f64,
    pub angular: f64,
    /// `following`, `stopped` or `recovery`.
    pub state: String,
    pub stop_reason: Option<String>,
}

impl CommandState {
    fn still_reason(&self) -> StillReason {
        match (self.state.as_str(), self.stop_reason.as_deref()) {
            ("recovery", _) => StillReason::Recovery,
            ("stopped", Some("collision_ahead")) => StillReason::MonitorHolding,
            ("stopped", _) => StillReason::NoPlan,
            _ if self.linear.abs() < 0.02 && self.angular.abs() > 0.05 => StillReason::TurningInPlace,
            _ => StillReason::Wandering,
        }
    }

    /// Standing still by choice of nobody: a zero command outside a recovery and not at the goal.
    fn stands_still(&self) -> bool {
        self.linear.abs() < STILL
            && self.angular.abs() < STILL
            && self.state != "recovery"
            && self.stop_reason.as_deref() != Some("goal_reached")
    }
}

/// What the classification reads from a run.
pub struct RunTrace<'a> {
    /// (t, x, y) of the true pose, in time order.
    pub poses: &'a [(f64, [f64; 2])],
    /// (t, collision count so far), in time order.
    pub collisions: &'a [(f64, u32)],
    /// The controller's commands, in time order (empty for logs without them).
    pub commands: &'a [CommandState],
    pub goal: [f64; 2],
    pub reached: bool,
    pub declared: bool,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct Classification {
    pub outcome: Outcome,
    pub still_reason: Option<StillReason>,
}

pub fn classify(trace: &RunTrace) -> Classification {
    let plain = |outcome| Classification { outcome, still_reason: None };
    if trace.reached {
        return plain(Outcome::Reached);
    }
    if trace.declared {
        return plain(Outcome::DeclaredAway);
    }
    let Some(&(end, last)) = trace.poses.last() else { return plain(Outcome::TimedOutMoving) };
    let window_start = end - STUCK_WINDOW_S;
    let distance = |p: [f64; 2]| (p[0] - trace.goal[0]).hypot(p[1] - trace.goal[1]);
    // The pose at the window's start (the first one when the run is shorter).
    let before = trace.poses.iter().rev().find(|(t, _)| *t <= window_start).unwrap_or(&trace.poses[0]).1;
    if distance(before) - distance(last) >= STUCK_PROGRESS_M {
        return plain(Outcome::TimedOutMoving);
    }
    let mut counts = [0usize; 6];
    for c in trace.commands.iter().filter(|c| c.t_s >= window_start) {
        counts[StillReason::ALL.iter().position(|r| *r == c.still_reason()).unwrap_or(5)] += 1;
    }
    // The most frequent state; ties to the earlier reason in `ALL`.
    let reason = match counts.iter().enumerate().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0))) {
        Some((i, n)) if *n > 0 => StillReason::ALL[i],
        _ => StillReason::Unknown,
    };
    let count_at = |t: f64| trace.collisions.iter().rev().find(|(s, _)| *s <= t).map_or(0, |c| c.1);
    let collided = count_at(end) > count_at(window_start - COLLISION_LEAD_S);
    let outcome = if collided { Outcome::CollidedStuck } else { Outcome::Stuck };
    Classification { outcome, still_reason: Some(reason) }
}

/// The longest stretch (s) of commands standing still outside recoveries and not at the goal:
/// the "no run stands still for more than 10 s without a recovery under way" target.
pub fn longest_still_s(commands: &[CommandState]) -> f64 {
    let mut longest = 0.0f64;
    let mut since: Option<f64> = None;
    for c in commands {
        if c.stands_still() {
            let start = *since.get_or_insert(c.t_s);
            longest = longest.max(c.t_s - start);
        } else {
            since = None;
        }
    }
    longest
}

#[cfg(test)]
mod tests {
    use super::*;

    fn command(t_s: f64, state: &str, stop: Option<&str>, linear: f64, angular: f64) -> CommandState {
        CommandState { t_s, linear, angular, state: state.into(), stop_reason: stop.map(Into::into) }
    }

    fn trace<'a>(
        poses: &'a [(f64, [f64; 2])],
        collisions: &'a [(f64, u32)],
        commands: &'a [CommandState],
    ) -> RunTrace<'a> {
        RunTrace { poses, collisions, commands, goal: [10.0, 0.0], reached: false, declared: false }
    }

    #[test]
    fn a_robot_held_by_the_monitor_in_front_of_a_box_is_stuck_for_that_reason() {
        let poses: Vec<(f64, [f64; 2])> =
            (0..=300).map(|i| (i as f64 * 0.1, [(i as f64 * 0.1).min(1.4), 0.0])).collect();
        let commands: Vec<CommandState> =
            (0..120).map(|i| command(i as f64 * 0.25, "stopped", Some("collision_ahead"), 0.0, 0.0)).collect();
        let c = classify(&trace(&poses, &[], &commands));
        assert_eq!((c.outcome, c.still_reason), (Outcome::Stuck, Some(StillReason::MonitorHolding)));
        assert!((longest_still_s(&commands) - 29.75).abs() < 1e-9);
        // The same after a collision in the window: collided and stuck.
        let c = classify(&trace(&poses, &[(0.0, 0), (22.0, 1)], &commands));
        assert_eq!(c.outcome, Outcome::CollidedStuck);
    }

    #[test]
    fn progress_at_the_end_is_a_time_out_and_the_ground_truth_decides_reached() {
        let poses: Vec<(f64, [f64; 2])> = (0..=300).map(|i| (i as f64 * 0.1, [i as f64 * 0.03, 0.0])).collect();
        assert_eq!(classify(&trace(&poses, &[], &[])).outcome, Outcome::TimedOutMoving);
        let mut t = trace(&poses, &[], &[]);
        t.declared = true;
        assert_eq!(classify(&t).outcome, Outcome::DeclaredAway);
        t.reached = true;
        assert_eq!(classify(&t).outcome, Outcome::Reached);
    }

    #[test]
    fn recoveries_and_goal_stops_do_not_count_as_standing_still() {
        let commands = vec![
            command(0.0, "recovery", None, 0.0, 0.0),
            command(5.0, "recovery", None, 0.0, 0.0),
            command(6.0, "stopped", Some("no_plan"), 0.0, 0.0),
            command(9.0, "stopped", Some("no_plan"), 0.0, 0.0),
            command(9.5, "following", None, 0.3, 0.0),
            command(10.0, "stopped", Some("goal_reached"), 0.0, 0.0),
            command(40.0, "stopped", Some("goal_reached"), 0.0, 0.0),
        ];
        assert!((longest_still_s(&commands) - 3.0).abs() < 1e-9);
        let poses = [(0.0, [0.0, 0.0]), (12.0, [0.0, 0.0])];
        // The window (t >= 2 s) holds one recovery command and two without a plan.
        let c = classify(&trace(&poses, &[], &commands[..4]));
        assert_eq!((c.outcome, c.still_reason), (Outcome::Stuck, Some(StillReason::NoPlan)));
    }
}
