//! A look around before driving to a new point goal. The cost map starts with what the camera
//! sees ahead (90° of 360°), and the grid path plans through unobserved space as if it were
//! open: indoors, a goal behind a wall then leads the robot along the wall toward whichever
//! end is unobserved, and each metre it drives shows more wall and moves the path on, into the
//! wrong room (the failures of basic point goals in the evaluation world indoor_08). Turning in
//! place once at the start shows the walls around the robot and the openings in them before the
//! path is chosen (Nav2's Spin behaviour, run as a start-up scan).
//!
//! The scan turns away from the goal and ends facing it: 2π − |bearing|, between π (goal
//! behind) and 2π (goal ahead). A fixed turn toward the goal's side ends wherever it ends, and
//! the robot then turns back to the goal: 3π in all for a goal ahead, 2π for one behind.

use serde::{Deserialize, Serialize};

use crate::checks::{within, FieldError};
use crate::control::wrap_angle;

/// planner_node's `scan.*` parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanConfig {
    /// Off: the robot drives off toward a new point goal at once.
    pub enabled: bool,
    /// Turn away from the goal and end facing it (2π − |bearing|). Off: turn `turn_rad`
    /// toward the goal's side, wherever that ends.
    pub end_facing_goal: bool,
    /// How far to turn when `end_facing_goal` is off (rad): 3π/2 with a 90° camera sees all
    /// around. 0 turns the scan off in either mode.
    pub turn_rad: f64,
    /// A scan not done after this long (stamps) is given up.
    pub timeout_s: f64,
}

impl Default for ScanConfig {
    fn default() -> Self {
        ScanConfig { enabled: true, end_facing_goal: true, turn_rad: 1.5 * std::f64::consts::PI, timeout_s: 20.0 }
    }
}

impl ScanConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("turn_rad", self.turn_rad, 0.0, 4.0 * std::f64::consts::PI, "rad")?;
        within("timeout_s", self.timeout_s, 0.1, 3600.0, "s")
    }
}

#[derive(Clone, Debug, PartialEq)]
enum State {
    Idle,
    /// Asked for; starts at the next planning cycle, which knows the goal's side.
    Armed,
    /// Under way: +1 left or −1 right, the whole turn (rad), the yaw last seen (odom), the
    /// angle turned so far in that direction, and the stamp it started at.
    Turning {
        direction: f64,
        total: f64,
        last_yaw: f64,
        turned: f64,
        since: f64,
    },
}

/// One scan per goal: [`StartScan::arm`] when a goal comes, then [`StartScan::remaining`] every
/// planning cycle until it returns None.
#[derive(Clone, Debug)]
pub struct StartScan {
    config: ScanConfig,
    state: State,
    scans: u64,
    given_up: u64,
}

impl StartScan {
    pub fn new(config: ScanConfig) -> StartScan {
        StartScan { config, state: State::Idle, scans: 0, given_up: 0 }
    }

    /// A new goal: scan before driving to it (when enabled and the turn is not 0).
    pub fn arm(&mut self) {
        if self.config.enabled && self.config.turn_rad > 0.0 {
            self.state = State::Armed;
        }
    }

    /// Drops a scan asked for or under way (the goal was reached or withdrawn).
    pub fn cancel(&mut self) {
        self.state = State::Idle;
    }

    /// The turn still to go (rad, + left) for a robot at `yaw` (odom) at `stamp_s`, with the
    /// goal at bearing `goal_bearing` (rad, + left) in base_link; None when no scan is under
    /// way, once it has turned `turn_rad`, or when it timed out.
    pub fn remaining(&mut self, yaw: f64, stamp_s: f64, goal_bearing: f64) -> Option<f64> {
        if !(yaw.is_finite() && stamp_s.is_finite()) {
            return None;
        }
        match &mut self.state {
            State::Idle => None,
            State::Armed => {
                let goal_side = if goal_bearing.is_nan() || goal_bearing >= 0.0 { 1.0 } else { -1.0 };
                let (direction, total) = if self.config.end_facing_goal && goal_bearing.is_finite() {
                    let bearing = wrap_angle(goal_bearing);
                    (-goal_side, 2.0 * std::f64::consts::PI - bearing.abs())
                } else {
                    (goal_side, self.config.turn_rad)
                };
                self.state = State::Turning { direction, total, last_yaw: yaw, turned: 0.0, since: stamp_s };
                self.scans += 1;
                Some(direction * total)
            }
            State::Turning { direction, total, last_yaw, turned, since } => {
                // Yaw steps between cycles are far below π, so the wrapped difference is the turn.
                *turned += *direction * wrap_angle(yaw - *last_yaw);
                *last_yaw = yaw;
                let (direction, left, since) = (*direction, *total - *turned, *since);
                if stamp_s - since > self.config.timeout_s {
                    self.state = State::Idle;
                    self.given_up += 1;
                    None
                } else if left <= 0.0 {
                    self.state = State::Idle;
                    None
                } else {
                    Some(direction * left)
                }
            }
        }
    }

    /// Scans started, and those given up after `timeout_s`.
    pub fn counts(&self) -> (u64, u64) {
        (self.scans, self.given_up)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Drives a scan with a robot that turns `rate` rad per 0.1 s cycle; returns the cycles it
    /// asked for a turn and the sign of each request.
    fn run(scan: &mut StartScan, yaw0: f64, rate: f64, goal_bearing: f64) -> Vec<f64> {
        let mut asked = Vec::new();
        let mut yaw = yaw0;
        for k in 0..1000 {
            match scan.remaining(wrap_angle(yaw), k as f64 * 0.1, goal_bearing) {
                Some(left) => {
                    asked.push(left);
                    yaw += rate * left.signum();
                }
                None => break,
            }
        }
        asked
    }

    #[test]
    fn a_scan_turns_away_from_the_goal_and_ends_facing_it() {
        for (yaw0, bearing) in [(3.0, -0.5), (0.0, 2.0), (-1.0, 0.0), (0.5, PI)] {
            let mut scan = StartScan::new(ScanConfig::default());
            scan.arm();
            // 0.04 rad a 0.1 s cycle: the longest scan, 2π, is done in 15.7 s, within the timeout.
            let rate = 0.04;
            let asked = run(&mut scan, yaw0, rate, bearing);
            let away = if bearing >= 0.0 { -1.0 } else { 1.0 };
            assert!(asked.iter().all(|l| l.signum() == away), "away from a goal at {bearing}: {asked:?}");
            let total = 2.0 * PI - bearing.abs();
            assert!((asked[0].abs() - total).abs() < 1e-12, "{} against {total}", asked[0]);
            // The robot turned `asked.len()` steps of `rate`: it ends facing the goal.
            let end = yaw0 + away * rate * asked.len() as f64;
            let goal = yaw0 + bearing;
            assert!(wrap_angle(end - goal).abs() <= rate + 1e-9, "ends at {end}, goal at {goal}");
        }
    }

    #[test]
    fn a_fixed_scan_turns_three_quarters_toward_the_goals_side_then_ends() {
        let mut scan = StartScan::new(ScanConfig { end_facing_goal: false, ..Default::default() });
        assert_eq!(scan.remaining(0.0, 0.0, 1.0), None, "nothing until armed");
        scan.arm();
        // Starting at 3 rad, so the turn wraps past ±π on the way.
        let asked = run(&mut scan, 3.0, 0.04, -0.5);
        assert!(asked.iter().all(|l| *l < 0.0), "the goal is to the right: {asked:?}");
        // 1.5π at 0.04 rad a cycle: 118 cycles that ask for a turn.
        assert_eq!(asked.len(), (1.5 * PI / 0.04).ceil() as usize, "{}", asked.len());
        assert!((asked[0] + 1.5 * PI).abs() < 1e-12);
        assert_eq!(scan.remaining(1.0, 500.0, 1.0), None, "one scan per goal");
        assert_eq!(scan.counts(), (1, 0));
        scan.arm();
        assert!(run(&mut scan, 0.0, 0.04, 2.0).iter().all(|l| *l > 0.0), "a goal on the left");
        assert_eq!(scan.counts(), (2, 0));
    }

    #[test]
    fn a_robot_that_cannot_turn_gives_the_scan_up() {
        let mut scan = StartScan::new(ScanConfig { timeout_s: 5.05, ..Default::default() });
        // The goal straight ahead: a 2π turn, which a robot that stands still never finishes.
        scan.arm();
        let asked = run(&mut scan, 0.0, 0.0, 1.0);
        assert_eq!(asked.len(), 51, "cycles 0 to 5.0 s ask, 5.1 s gives up");
        assert_eq!(scan.counts(), (1, 1));
    }

    #[test]
    fn disabled_cancelled_or_zero_scans_never_turn() {
        for config in
            [ScanConfig { enabled: false, ..Default::default() }, ScanConfig { turn_rad: 0.0, ..Default::default() }]
        {
            let mut scan = StartScan::new(config);
            scan.arm();
            assert_eq!(scan.remaining(0.0, 0.0, 1.0), None);
            assert_eq!(scan.counts(), (0, 0));
        }
        let mut scan = StartScan::new(ScanConfig::default());
        scan.arm();
        assert!(scan.remaining(0.0, 0.0, 1.0).is_some());
        scan.cancel();
        assert_eq!(scan.remaining(0.1, 0.1, 1.0), None);
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(ScanConfig { turn_rad: -1.0, ..Default::default() }.validate().is_err());
        assert!(ScanConfig { turn_rad: f64::NAN, ..Default::default() }.validate().is_err());
        assert!(ScanConfig { timeout_s: 0.0, ..Default::default() }.validate().is_err());
        assert!(ScanConfig::default().validate().is_ok());
    }
}
