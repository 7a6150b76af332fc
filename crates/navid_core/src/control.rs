//! The path follower: a look-ahead law on the planner's path (pure pursuit, or the reference's
//! one-step PD), hard speed limits, acceleration limits, and the safe stops — no plan, a stale
//! plan, the goal reached, or an arc about to cross high cost (a simple collision monitor).
//! Time is the caller's (message stamps or sim time); nothing here reads a clock.

use std::sync::Arc;

use nalgebra::{Isometry2, Point2};
use serde::{Deserialize, Serialize};

use crate::costgrid::CostGrid;

/// The robot's limits, which parameters may lower but never raise.
pub const HARD_MAX_LINEAR_MPS: f64 = 0.5;
pub const HARD_MAX_ANGULAR_RPS: f64 = 0.4;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// Steer on the arc through the first waypoint at least `lookahead_m` away.
    PurePursuit,
    /// NoMaD's `pd_controller`: v = dx / dt, ω = atan(dy / dx) / dt toward waypoint `pd_waypoint`.
    OneStepPd,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    pub law: ControlLaw,
    pub lookahead_m: f64,
    pub pd_waypoint: usize,
    pub pd_period_s: f64,
    pub max_linear_mps: f64,
    pub max_angular_rps: f64,
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_rps2: f64,
    pub allow_reverse: bool,
    pub rate_hz: f64,
    /// A plan older than this (by the caller's clock) stops the robot.
    pub plan_timeout_s: f64,
    pub collision_monitor: bool,
    /// How far ahead, in time, the commanded arc is checked.
    pub monitor_horizon_s: f64,
    /// Cost at or above which a point of the arc blocks motion. 0.45 is the default cost map's
    /// value 0.2 m from an obstacle (obstacle_cost 1, safety distance 0.6 m): a 0.2 m-radius
    /// robot's centre that close touches it.
    pub monitor_cost: f32,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            law: ControlLaw::PurePursuit,
            lookahead_m: 0.5,
            pd_waypoint: 2,
            pd_period_s: 0.25,
            max_linear_mps: HARD_MAX_LINEAR_MPS,
            max_angular_rps: HARD_MAX_ANGULAR_RPS,
            max_linear_accel_mps2: 1.0,
            max_angular_accel_rps2: 2.0,
            allow_reverse: false,
            rate_hz: 20.0,
            plan_timeout_s: 0.5,
            collision_monitor: true,
            monitor_horizon_s: 1.0,
            monitor_cost: 0.45,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ControlError {
    #[error("{key} = {value} is above the hard limit {limit}")]
    AboveHardLimit { key: &'static str, value: f64, limit: f64 },
    #[error("{key} = {value} must be positive and finite")]
    NotPositive { key: &'static str, value: f64 },
}

impl ControllerConfig {
    pub fn validate(&self) -> Result<(), ControlError> {
        for (key, value, limit) in [
            ("max_linear_mps", self.max_linear_mps, HARD_MAX_LINEAR_MPS),
            ("max_angular_rps", self.max_angular_rps, HARD_MAX_ANGULAR_RPS),
        ] {
            if value > limit {
                return Err(ControlError::AboveHardLimit { key, value, limit });
            }
        }
        for (key, value) in [
            ("max_linear_mps", self.max_linear_mps),
            ("max_angular_rps", self.max_angular_rps),
            ("max_linear_accel_mps2", self.max_linear_accel_mps2),
            ("max_angular_accel_rps2", self.max_angular_accel_rps2),
            ("rate_hz", self.rate_hz),
            ("plan_timeout_s", self.plan_timeout_s),
            ("lookahead_m", self.lookahead_m),
            ("pd_period_s", self.pd_period_s),
            ("monitor_horizon_s", self.monitor_horizon_s),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(ControlError::NotPositive { key, value });
            }
        }
        Ok(())
    }

    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// A planar velocity command: forward m/s and yaw rate rad/s (REP-103: positive turns left).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Twist2 {
    pub linear: f64,
    pub angular: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    NoPlan,
    StalePlan,
    /// The plan has no finite waypoint away from the robot.
    EmptyPlan,
    GoalReached,
    CollisionAhead,
}

impl StopReason {
    pub fn describe(&self) -> &'static str {
        match self {
            StopReason::NoPlan => "no plan received yet",
            StopReason::StalePlan => "plan is stale",
            StopReason::EmptyPlan => "plan has no usable waypoint",
            StopReason::GoalReached => "goal reached",
            StopReason::CollisionAhead => "commanded arc crosses high cost",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Command {
    pub twist: Twist2,
    pub stop: Option<StopReason>,
}

#[derive(Clone, Debug, PartialEq)]
struct Plan {
    stamp_s: f64,
    waypoints: Vec<[f64; 2]>,
}

/// The controller's state: the latest plan, goal flag, cost grid and pose, and the last command
/// (for the acceleration limits).
#[derive(Clone, Debug)]
pub struct Controller {
    config: ControllerConfig,
    plan: Option<Plan>,
    goal_reached: bool,
    grid: Option<Arc<CostGrid>>,
    grid_from_base: Option<Isometry2<f64>>,
    last: Twist2,
    last_tick_s: Option<f64>,
}

impl Controller {
    pub fn new(config: ControllerConfig) -> Result<Controller, ControlError> {
        config.validate()?;
        Ok(Controller {
            config,
            plan: None,
            goal_reached: false,
            grid: None,
            grid_from_base: None,
            last: Twist2::default(),
            last_tick_s: None,
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// A new path in base_link (as it was at `stamp_s`).
    pub fn set_plan(&mut self, stamp_s: f64, waypoints: Vec<[f64; 2]>) {
        self.plan = Some(Plan { stamp_s, waypoints });
    }

    pub fn set_goal_reached(&mut self, reached: bool) {
        self.goal_reached = reached;
    }

    /// The cost grid for the collision monitor and where base_link is in its frame.
    /// Shared, not copied: a lockstep controller hands over one of its recent grids per plan.
    pub fn set_grid(&mut self, grid: impl Into<Arc<CostGrid>>) {
        self.grid = Some(grid.into());
    }

    pub fn set_pose(&mut self, grid_from_base: Isometry2<f64>) {
        self.grid_from_base = Some(grid_from_base);
    }

    fn stop(&mut self, now_s: f64, reason: StopReason) -> Command {
        self.last = Twist2::default();
        self.last_tick_s = Some(now_s);
        Command { twist: self.last, stop: Some(reason) }
    }

    /// The command at `now_s`.
    pub fn tick(&mut self, now_s: f64) -> Command {
        if self.goal_reached {
            return self.stop(now_s, StopReason::GoalReached);
        }
        let Some(plan) = &self.plan else { return self.stop(now_s, StopReason::NoPlan) };
        let age = now_s - plan.stamp_s;
        // A plan from the future by more than the timeout means clocks disagree: not trusted.
        if age.is_nan() || age.abs() > self.config.plan_timeout_s {
            return self.stop(now_s, StopReason::StalePlan);
        }
        let Some(raw) = self.law(&plan.waypoints) else { return self.stop(now_s, StopReason::EmptyPlan) };
        let wanted = self.clamp_to_limits(raw);
        let dt = match self.last_tick_s {
            Some(t) if now_s > t => (now_s - t).min(self.config.period_s() * 4.0),
            _ => self.config.period_s(),
        };
        let ramp = |last: f64, want: f64, accel: f64| last + (want - last).clamp(-accel * dt, accel * dt);
        let twist = self.clamp_to_limits(Twist2 {
            linear: ramp(self.last.linear, wanted.linear, self.config.max_linear_accel_mps2),
            angular: ramp(self.last.angular, wanted.angular, self.config.max_angular_accel_rps2),
        });
        if self.config.collision_monitor && self.arc_crosses_high_cost(twist) {
            return self.stop(now_s, StopReason::CollisionAhead);
        }
        self.last = twist;
        self.last_tick_s = Some(now_s);
        Command { twist, stop: None }
    }

    fn clamp_to_limits(&self, t: Twist2) -> Twist2 {
        let v_max = self.config.max_linear_mps.min(HARD_MAX_LINEAR_MPS);
        let w_max = self.config.max_angular_rps.min(HARD_MAX_ANGULAR_RPS);
        let v_min = if self.config.allow_reverse { -v_max } else { 0.0 };
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        Twist2 { linear: finite(t.linear).clamp(v_min, v_max), angular: finite(t.angular).clamp(-w_max, w_max) }
    }

    /// The unlimited command of the configured law, `None` without a usable waypoint.
    fn law(&self, waypoints: &[[f64; 2]]) -> Option<Twist2> {
        let usable: Vec<[f64; 2]> =
            waypoints.iter().copied().filter(|w| w[0].is_finite() && w[1].is_finite()).collect();
        let v_max = self.config.max_linear_mps;
        let w_max = self.config.max_angular_rps;
        match self.config.law {
            ControlLaw::PurePursuit => {
                let far = |w: &[f64; 2]| w[0].hypot(w[1]) >= self.config.lookahead_m;
                let target = usable.iter().find(|w| far(w)).or(usable.last())?;
                let l2 = target[0] * target[0] + target[1] * target[1];
                if l2 < 1e-6 {
                    return None;
                }
                if target[0] <= 0.0 && !self.config.allow_reverse {
                    // Behind: turn in place toward it.
                    let side = if target[1] >= 0.0 { 1.0 } else { -1.0 };
                    return Some(Twist2 { linear: 0.0, angular: side * w_max });
                }
                let curvature = 2.0 * target[1] / l2;
                let direction = if target[0] < 0.0 { -1.0 } else { 1.0 };
                let speed = if curvature.abs() * v_max > w_max { w_max / curvature.abs() } else { v_max };
                Some(Twist2 { linear: direction * speed, angular: curvature * speed })
            }
            ControlLaw::OneStepPd => {
                let w = usable.get(self.config.pd_waypoint).or(usable.last())?;
                let (dx, dy, dt) = (w[0], w[1], self.config.pd_period_s);
                const EPS: f64 = 1e-8;
                if dx.abs() < EPS && dy.abs() < EPS {
                    None
                } else if dx.abs() < EPS {
                    Some(Twist2 { linear: 0.0, angular: dy.signum() * std::f64::consts::FRAC_PI_2 / dt })
                } else {
                    Some(Twist2 { linear: dx / dt, angular: (dy / dx).atan() / dt })
                }
            }
        }
    }

    /// Whether driving `twist` for the monitor horizon brings the robot's centre onto a cell
    /// costing at least `monitor_cost`. Turning in place never does; without a grid or pose
    /// there is nothing to check.
    fn arc_crosses_high_cost(&self, twist: Twist2) -> bool {
        let (Some(grid), Some(pose)) = (&self.grid, &self.grid_from_base) else { return false };
        if twist.linear.abs() < 1e-9 {
            return false;
        }
        let steps = ((self.config.monitor_horizon_s / 0.05).ceil() as usize).max(1);
        let dt = self.config.monitor_horizon_s / steps as f64;
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
        (0..steps).any(|_| {
            x += twist.linear * dt * yaw.cos();
            y += twist.linear * dt * yaw.sin();
            yaw += twist.angular * dt;
            let p = pose * Point2::new(x, y);
            let cost = match grid.cell_of([p.x, p.y]) {
                Some((i, j)) => grid.cells[j * grid.width + i],
                None => grid.outside_cost,
            };
            cost >= self.config.monitor_cost
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn ahead(n: usize, step: f64, lateral: f64) -> Vec<[f64; 2]> {
        (1..=n).map(|i| [step * i as f64, lateral * i as f64]).collect()
    }

    #[test]
    fn configs_may_lower_the_hard_limits_but_not_raise_them() {
        let raise = ControllerConfig { max_linear_mps: 0.6, ..Default::default() };
        assert!(matches!(raise.validate(), Err(ControlError::AboveHardLimit { key: "max_linear_mps", .. })));
        let raise = ControllerConfig { max_angular_rps: 1.0, ..Default::default() };
        assert!(raise.validate().is_err());
        assert!(ControllerConfig { max_linear_mps: 0.2, ..Default::default() }.validate().is_ok());
        assert!(ControllerConfig { rate_hz: 0.0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn pure_pursuit_drives_toward_the_path_and_ramps_up() {
        let mut c = Controller::new(ControllerConfig::default()).expect("config");
        c.set_plan(0.0, ahead(8, 0.125, 0.02));
        let first = c.tick(0.05);
        assert_eq!(first.stop, None);
        // 1 m/s² over one 20 Hz period.
        assert!((first.twist.linear - 0.05).abs() < 1e-9, "{first:?}");
        assert!(first.twist.angular > 0.0, "path bends left");
        let mut last = first;
        for k in 2..10 {
            last = c.tick(0.05 * k as f64);
        }
        assert!((last.twist.linear - 0.45).abs() < 1e-9, "{last:?}");
    }

    #[test]
    fn a_path_behind_turns_in_place_without_reversing() {
        let mut c = Controller::new(ControllerConfig::default()).expect("config");
        c.set_plan(0.0, vec![[-0.5, -0.3], [-1.0, -0.6]]);
        let cmd = c.tick(0.0);
        assert_eq!(cmd.twist.linear, 0.0);
        assert!(cmd.twist.angular < 0.0);
    }

    #[test]
    fn stale_plans_goal_reached_and_empty_plans_stop_the_robot() {
        let mut c = Controller::new(ControllerConfig::default()).expect("config");
        assert_eq!(c.tick(0.0).stop, Some(StopReason::NoPlan));
        c.set_plan(1.0, ahead(8, 0.125, 0.0));
        assert_eq!(c.tick(1.2).stop, None);
        let stale = c.tick(1.6);
        assert_eq!((stale.stop, stale.twist), (Some(StopReason::StalePlan), Twist2::default()));
        c.set_plan(2.0, vec![[f64::NAN, 0.0], [0.0, 0.0]]);
        assert_eq!(c.tick(2.0).stop, Some(StopReason::EmptyPlan));
        c.set_plan(3.0, ahead(8, 0.125, 0.0));
        c.set_goal_reached(true);
        assert_eq!(c.tick(3.0).stop, Some(StopReason::GoalReached));
    }

    #[test]
    fn the_collision_monitor_stops_before_a_wall_but_lets_the_robot_turn() {
        // A wall 0.3 m ahead: cells at x ≥ 0.3 cost 1.
        let cells: Vec<f32> = (0..40)
            .flat_map(|_| (0..40).map(|i| if -2.0 + (i as f64 + 0.5) * 0.1 >= 0.3 { 1.0 } else { 0.0 }))
            .collect();
        let grid = CostGrid::new(0.1, [-2.0, -2.0], 40, 40, cells, 0.3).expect("grid");
        let mut c =
            Controller::new(ControllerConfig { max_linear_accel_mps2: 100.0, ..Default::default() }).expect("config");
        c.set_grid(grid);
        c.set_pose(Isometry2::new(Vector2::new(0.0, 0.0), 0.0));
        c.set_plan(0.0, ahead(8, 0.125, 0.0));
        assert_eq!(c.tick(0.0).stop, Some(StopReason::CollisionAhead));
        // Facing away from the wall the same plan drives.
        c.set_pose(Isometry2::new(Vector2::new(0.0, 0.0), std::f64::consts::PI));
        assert_eq!(c.tick(0.05).stop, None);
        // Turning in place in front of it is allowed.
        c.set_pose(Isometry2::new(Vector2::new(0.0, 0.0), 0.0));
        c.set_plan(0.1, vec![[-0.5, 0.5]]);
        assert_eq!(c.tick(0.1).stop, None);
    }

    #[test]
    fn one_step_pd_follows_the_reference_law() {
        let config = ControllerConfig {
            law: ControlLaw::OneStepPd,
            max_linear_accel_mps2: 100.0,
            max_angular_accel_rps2: 100.0,
            ..Default::default()
        };
        let mut c = Controller::new(config).expect("config");
        // Waypoint 2 at (0.06, 0.006): v = 0.24 m/s, ω = atan(0.1) / 0.25.
        c.set_plan(0.0, ahead(8, 0.02, 0.002));
        let cmd = c.tick(0.0).twist;
        assert!((cmd.linear - 0.24).abs() < 1e-9 && (cmd.angular - 0.1f64.atan() / 0.25).abs() < 1e-9, "{cmd:?}");
    }

    /// Property: whatever plans, stamps, goal flags and tick times arrive, the command stays
    /// within the limits, never reverses, changes no faster than the acceleration limits while
    /// moving, and is zero whenever the plan is stale.
    #[test]
    fn no_input_sequence_breaks_the_limits_or_moves_on_a_stale_plan() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for law in [ControlLaw::PurePursuit, ControlLaw::OneStepPd] {
            let config = ControllerConfig { law, max_linear_mps: 0.4, ..Default::default() };
            let mut c = Controller::new(config.clone()).expect("config");
            let mut now = 0.0f64;
            let mut plan_stamp: Option<f64> = None;
            let mut goal = false;
            let mut prev = Twist2::default();
            let mut last_tick: Option<f64> = None;
            for _ in 0..20_000 {
                match rng.random_range(0..10) {
                    0..=2 => {
                        let n = rng.random_range(0..10);
                        let scale = [0.01, 1.0, 100.0, 1e9][rng.random_range(0..4)];
                        let mut w: Vec<[f64; 2]> = (0..n)
                            .map(|_| [rng.random_range(-1.0..1.0) * scale, rng.random_range(-1.0..1.0) * scale])
                            .collect();
                        if n > 0 && rng.random_bool(0.05) {
                            w[0] = [f64::NAN, f64::INFINITY];
                        }
                        let stamp = now + rng.random_range(-1.0..0.3);
                        c.set_plan(stamp, w);
                        plan_stamp = Some(stamp);
                    }
                    3 => {
                        goal = rng.random_bool(0.2);
                        c.set_goal_reached(goal);
                    }
                    _ => {
                        now += rng.random_range(0.0..0.2);
                        let cmd = c.tick(now);
                        let t = cmd.twist;
                        assert!(t.linear >= 0.0 && t.linear <= 0.4 && t.angular.abs() <= 0.4, "{t:?}");
                        let stale = plan_stamp.is_none_or(|s| (now - s).abs() > config.plan_timeout_s);
                        if stale || goal {
                            assert_eq!(t, Twist2::default(), "moved on a stale plan or at the goal");
                        }
                        if cmd.stop.is_none() {
                            let dt = match last_tick {
                                Some(t) if now > t => (now - t).min(4.0 * config.period_s()),
                                _ => config.period_s(),
                            };
                            assert!((t.linear - prev.linear).abs() <= config.max_linear_accel_mps2 * dt + 1e-9);
                            assert!((t.angular - prev.angular).abs() <= config.max_angular_accel_rps2 * dt + 1e-9);
                        }
                        prev = t;
                        last_tick = Some(now);
                    }
                }
            }
        }
    }
}
