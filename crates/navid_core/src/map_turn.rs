//! Turns in place that a topological map recorded. A route drive often starts (and sometimes
//! goes on) by turning on the spot: its nodes there share one position and differ in heading.
//! An image-conditioned policy cannot tell from the view ahead which way the route lies behind
//! it, and drives off in its start heading instead. The map's own odometry between nodes says
//! it: [`map_turn_at`] gives, from the closest node, the bearing of the route where the drive
//! set off again, and [`TurnAligner`] turns the robot in place toward that bearing, in odom,
//! before the policy takes over again.
//!
//! Only the relative poses of neighbouring nodes are used (the teach drive's odometry), never
//! a global alignment between the map and the robot's odometry.

use serde::{Deserialize, Serialize};

use crate::checks::{within, FieldError};
use crate::control::wrap_angle;

/// Where a map's nodes count as a turn in place (topomap_node's `turn_goal.*` parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapTurnConfig {
    /// A turn is reported only when the route ahead lies at least this far off the closest
    /// node's heading.
    pub min_rad: f64,
    /// The node after the closest one lies within this of it: the drive turned in place there.
    pub max_shift_m: f64,
    /// The route's bearing is taken to the first node at least this far from the closest one.
    pub ahead_m: f64,
}

impl Default for MapTurnConfig {
    fn default() -> Self {
        MapTurnConfig { min_rad: 0.35, max_shift_m: 0.1, ahead_m: 0.4 }
    }
}

impl MapTurnConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("min_rad", self.min_rad, 0.0, std::f64::consts::PI, "rad")?;
        within("max_shift_m", self.max_shift_m, 0.0, 10.0, "m")?;
        within("ahead_m", self.ahead_m, 0.01, 100.0, "m")
    }
}

/// When the drive turned in place at node `closest` of `poses` ([x, y, yaw] in one odometry
/// frame, route order): the bearing (rad, + left) in that node's frame of the first node at
/// least `ahead_m` from it, up to `goal`. None when the next node moved on, the bearing is
/// under `min_rad`, or no node before the goal is that far.
pub fn map_turn_at(poses: &[[f64; 3]], closest: usize, goal: usize, cfg: &MapTurnConfig) -> Option<f64> {
    let here = poses.get(closest)?;
    let last = goal.min(poses.len().saturating_sub(1));
    let next = poses.get(closest + 1).filter(|_| closest < last)?;
    let dist = |p: &[f64; 3]| (p[0] - here[0]).hypot(p[1] - here[1]);
    // A NaN distance is no turn either.
    if dist(next).is_nan() || dist(next) > cfg.max_shift_m {
        return None;
    }
    let ahead = poses[closest + 1..=last].iter().find(|p| dist(p) >= cfg.ahead_m)?;
    let bearing = wrap_angle((ahead[1] - here[1]).atan2(ahead[0] - here[0]) - here[2]);
    (bearing.is_finite() && bearing.abs() >= cfg.min_rad).then_some(bearing)
}

/// How the planner turns toward a map turn (planner_node's `turn_goal.*` parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurnAlignConfig {
    /// Off: map turns are ignored and the policy's path is followed throughout.
    pub enabled: bool,
    /// The turn is done once the heading is within this of its target.
    pub tolerance_rad: f64,
    /// A turn not done after this long (stamps) is given up.
    pub timeout_s: f64,
}

impl Default for TurnAlignConfig {
    fn default() -> Self {
        TurnAlignConfig { enabled: true, tolerance_rad: 0.2, timeout_s: 12.0 }
    }
}

impl TurnAlignConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("tolerance_rad", self.tolerance_rad, 0.01, std::f64::consts::PI, "rad")?;
        within("timeout_s", self.timeout_s, 0.1, 3600.0, "s")
    }
}

/// The state of a turn toward a map heading, in the odometry frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TurnAligner {
    config: TurnAlignConfig,
    /// Target yaw (odom) and the stamp the turn was asked for.
    target: Option<(f64, f64)>,
    turns: u64,
    given_up: u64,
}

impl TurnAligner {
    pub fn new(config: TurnAlignConfig) -> TurnAligner {
        TurnAligner { config, target: None, turns: 0, given_up: 0 }
    }

    /// A map turn of `bearing` (rad, + left) seen at `stamp_s`, when the robot's yaw (odom) was
    /// `yaw_then`. It replaces any turn under way.
    pub fn request(&mut self, bearing: f64, yaw_then: f64, stamp_s: f64) {
        if self.config.enabled && bearing.is_finite() && yaw_then.is_finite() && stamp_s.is_finite() {
            self.target = Some((wrap_angle(yaw_then + bearing), stamp_s));
            self.turns += 1;
        }
    }

    /// The turn still to go (rad, + left) for a robot at `yaw` (odom) at `stamp_s`; None once
    /// it is within the tolerance (the turn ends) or timed out (given up), or when there is none.
    pub fn remaining(&mut self, yaw: f64, stamp_s: f64) -> Option<f64> {
        let (target, since) = self.target?;
        let left = wrap_angle(target - yaw);
        if stamp_s - since > self.config.timeout_s {
            self.target = None;
            self.given_up += 1;
            return None;
        }
        if left.is_nan() || left.abs() <= self.config.tolerance_rad {
            self.target = None;
            return None;
        }
        Some(left)
    }

    /// Turns asked for, and those given up after `timeout_s`.
    pub fn counts(&self) -> (u64, u64) {
        (self.turns, self.given_up)
    }
}

/// A plan that makes a pure-pursuit controller turn in place toward `left` (rad, + left):
/// `points` waypoints `spacing_m` apart straight to that side, which is neither ahead nor
/// behind, so no forward motion is asked for (navid_core::control turns in place for a
/// target that is not ahead).
pub fn turn_in_place_path(left: f64, points: usize, spacing_m: f64) -> Vec<[f64; 2]> {
    let side = if left >= 0.0 { 1.0 } else { -1.0 };
    (1..=points).map(|k| [0.0, side * spacing_m * k as f64]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// A drive that turns in place at the origin from yaw 0 to +π/2 (4 nodes), then drives up +y.
    fn turn_then_drive() -> Vec<[f64; 3]> {
        let mut poses: Vec<[f64; 3]> = (0..4).map(|k| [0.0, 0.0, k as f64 * FRAC_PI_2 / 3.0]).collect();
        poses.extend((1..6).map(|k| [0.0, 0.5 * k as f64, FRAC_PI_2]));
        poses
    }

    #[test]
    fn the_bearing_of_the_route_after_a_turn_in_place_is_given_from_each_turning_node() {
        let poses = turn_then_drive();
        let cfg = MapTurnConfig::default();
        let at0 = map_turn_at(&poses, 0, 8, &cfg).expect("a turn at node 0");
        assert!((at0 - FRAC_PI_2).abs() < 1e-9, "{at0}");
        let at1 = map_turn_at(&poses, 1, 8, &cfg).expect("a turn at node 1");
        assert!((at1 - FRAC_PI_2 * 2.0 / 3.0).abs() < 1e-9, "{at1}");
        // Node 2 faces 30° off the way ahead, more than min_rad (20°): still a turn.
        assert!(map_turn_at(&poses, 2, 8, &cfg).is_some());
        // Node 3 faces the route and the next node is 0.5 m on: no turn.
        assert_eq!(map_turn_at(&poses, 3, 8, &cfg), None);
        assert_eq!(map_turn_at(&poses, 5, 8, &cfg), None, "driving, not turning");
    }

    #[test]
    fn no_turn_is_reported_past_the_goal_or_without_a_node_far_enough() {
        let poses = turn_then_drive();
        let cfg = MapTurnConfig::default();
        assert_eq!(map_turn_at(&poses, 0, 3, &cfg), None, "the goal is still on the spot");
        assert_eq!(map_turn_at(&poses, 8, 8, &cfg), None, "the goal node itself");
        assert_eq!(map_turn_at(&poses, 20, 8, &cfg), None, "beyond the map");
        let nan = vec![[0.0, 0.0, f64::NAN], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        assert_eq!(map_turn_at(&nan, 0, 2, &cfg), None);
    }

    #[test]
    fn a_turn_to_the_right_behind_is_negative() {
        let poses = vec![[0.0, 0.0, 0.0], [0.0, 0.0, -0.4], [-0.2, -0.5, -2.0], [-0.4, -1.0, -2.0]];
        let b = map_turn_at(&poses, 0, 3, &MapTurnConfig::default()).expect("turn");
        assert!(b < -FRAC_PI_2 && b > -PI, "{b}");
    }

    #[test]
    fn the_aligner_turns_until_within_tolerance_then_lets_go() {
        let mut a = TurnAligner::new(TurnAlignConfig::default());
        assert_eq!(a.remaining(0.0, 0.0), None, "nothing asked");
        a.request(FRAC_PI_2, 1.0, 10.0);
        let left = a.remaining(1.0, 10.1).expect("turning");
        assert!((left - FRAC_PI_2).abs() < 1e-9);
        // Turned most of the way (odom yaw 1 + 1.45): 0.12 rad to go, within 0.2: done.
        assert_eq!(a.remaining(2.45, 12.0), None);
        assert_eq!(a.remaining(1.0, 12.1), None, "a finished turn does not start again");
        assert_eq!(a.counts(), (1, 0));
    }

    #[test]
    fn a_turn_that_never_finishes_is_given_up() {
        let mut a = TurnAligner::new(TurnAlignConfig { timeout_s: 5.0, ..Default::default() });
        a.request(-2.0, 3.0, 0.0);
        let left = a.remaining(3.0, 1.0).expect("turning");
        assert!((left + 2.0).abs() < 1e-9, "the target wraps: {left}");
        assert_eq!(a.remaining(3.0, 5.5), None);
        assert_eq!(a.counts(), (1, 1));
    }

    #[test]
    fn a_disabled_aligner_never_turns() {
        let mut a = TurnAligner::new(TurnAlignConfig { enabled: false, ..Default::default() });
        a.request(1.0, 0.0, 0.0);
        assert_eq!(a.remaining(0.0, 0.1), None);
        assert_eq!(a.counts(), (0, 0));
    }

    #[test]
    fn the_turn_path_points_straight_to_the_side() {
        let p = turn_in_place_path(-0.7, 3, 0.1);
        assert_eq!(p.len(), 3);
        assert!(p.iter().all(|w| w[0] == 0.0 && w[1] < 0.0));
        assert!((p[2][1] + 0.3).abs() < 1e-12);
    }
}
