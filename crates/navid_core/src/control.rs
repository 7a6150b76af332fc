//! The path follower: a look-ahead law on the planner's path (pure pursuit, or the reference's
//! one-step PD), hard speed limits, acceleration limits, and the safe stops — no plan, a stale
//! plan, the goal reached, or an arc about to cross high cost (a simple collision monitor).
//! Time is the caller's (message stamps or sim time); nothing here reads a clock.

use std::sync::Arc;

use nalgebra::{Isometry2, Point2};
use serde::{Deserialize, Serialize};

use crate::checks::{count_within, within, FieldError};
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
    /// robot's centre that close touches it. A margin (0.35: 4.5 cm) reached fewer goals on
    /// the quick protocol with as many collisions (README, Evaluation).
    pub monitor_cost: f32,
    /// What to do when the robot cannot follow its plan (see [`RecoveryConfig`]).
    pub recovery: RecoveryConfig,
}

/// Recovery behaviours after Nav2's (spin, back up, wait): when the collision monitor has held
/// the robot for `blocked_trigger_s`, or the robot moved less than `progress_m` in
/// `no_progress_s` while following fresh plans, it turns in place toward the freest heading of
/// the cost grid, backs up a little if the way ahead is still blocked, then stands still for
/// `wait_s` so the planner can plan from the new view. At most `max_tries` recoveries run
/// without progress in between; then the controller only follows plans (and says so) until it
/// has been held `rearm_s`, when one more try runs (so no robot stands for good).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecoveryConfig {
    pub enabled: bool,
    pub blocked_trigger_s: f64,
    pub no_progress_s: f64,
    pub progress_m: f64,
    /// Headings closer than this to the current one are not "away from the blockage".
    pub min_spin_rad: f64,
    pub max_spin_rad: f64,
    /// How far the rays that find the freest heading look.
    pub scan_range_m: f64,
    /// 0 disables backing up.
    pub backup_m: f64,
    pub backup_mps: f64,
    pub wait_s: f64,
    pub max_tries: u32,
    /// After `max_tries`, one more try once a trigger has held this long (0: never).
    pub rearm_s: f64,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        RecoveryConfig {
            enabled: true,
            blocked_trigger_s: 2.0,
            no_progress_s: 8.0,
            progress_m: 0.3,
            min_spin_rad: 0.35,
            max_spin_rad: std::f64::consts::PI,
            scan_range_m: 1.5,
            backup_m: 0.3,
            backup_mps: 0.15,
            wait_s: 1.0,
            max_tries: 6,
            rearm_s: 6.0,
        }
    }
}

impl RecoveryConfig {
    /// Every field in its range (times up to an hour, distances up to 100 m).
    pub fn validate(&self) -> Result<(), FieldError> {
        within("blocked_trigger_s", self.blocked_trigger_s, 0.001, 3600.0, "s")?;
        within("no_progress_s", self.no_progress_s, 0.001, 3600.0, "s")?;
        within("progress_m", self.progress_m, 0.001, 100.0, "m")?;
        within("max_spin_rad", self.max_spin_rad, 0.01, 2.0 * std::f64::consts::PI, "rad")?;
        within("min_spin_rad", self.min_spin_rad, 0.0, self.max_spin_rad, "rad (up to max_spin_rad)")?;
        within("scan_range_m", self.scan_range_m, 0.01, 100.0, "m")?;
        within("backup_m", self.backup_m, 0.0, 100.0, "m")?;
        within("backup_mps", self.backup_mps, 0.001, HARD_MAX_LINEAR_MPS, "m/s")?;
        within("wait_s", self.wait_s, 0.0, 3600.0, "s")?;
        count_within("max_tries", self.max_tries as usize, 0, 1000)?;
        within("rearm_s", self.rearm_s, 0.0, 3600.0, "s")
    }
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
            recovery: RecoveryConfig::default(),
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ControlError {
    #[error("{key} = {value} is above the hard limit {limit}")]
    AboveHardLimit { key: &'static str, value: f64, limit: f64 },
    #[error(transparent)]
    Field(#[from] FieldError),
}

impl ControllerConfig {
    /// The hard limits first (named as such), then every field in its range.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (key, value, limit) in [
            ("max_linear_mps", self.max_linear_mps, HARD_MAX_LINEAR_MPS),
            ("max_angular_rps", self.max_angular_rps, HARD_MAX_ANGULAR_RPS),
        ] {
            if value > limit {
                return Err(ControlError::AboveHardLimit { key, value, limit });
            }
        }
        // Slower than these the robot cannot get anywhere; the bounds above are generous but
        // keep every product of speed, time and distance finite.
        within("max_linear_mps", self.max_linear_mps, 0.01, HARD_MAX_LINEAR_MPS, "m/s")?;
        within("max_angular_rps", self.max_angular_rps, 0.01, HARD_MAX_ANGULAR_RPS, "rad/s")?;
        within("max_linear_accel_mps2", self.max_linear_accel_mps2, 0.01, 100.0, "m/s²")?;
        within("max_angular_accel_rps2", self.max_angular_accel_rps2, 0.01, 100.0, "rad/s²")?;
        within("rate_hz", self.rate_hz, 0.1, 1000.0, "Hz")?;
        within("plan_timeout_s", self.plan_timeout_s, 0.001, 3600.0, "s")?;
        within("lookahead_m", self.lookahead_m, 0.01, 10.0, "m")?;
        within("pd_period_s", self.pd_period_s, 0.001, 10.0, "s")?;
        count_within("pd_waypoint", self.pd_waypoint, 0, 1024)?;
        within("monitor_horizon_s", self.monitor_horizon_s, 0.01, 10.0, "s")?;
        within("monitor_cost", f64::from(self.monitor_cost), 1e-6, 1e6, "")?;
        if self.recovery.backup_mps > self.max_linear_mps {
            return Err(ControlError::AboveHardLimit {
                key: "recovery.backup_mps",
                value: self.recovery.backup_mps,
                limit: self.max_linear_mps,
            });
        }
        self.recovery.validate().map_err(|e| e.within("recovery"))?;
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
    /// The snake_case name (as serde writes it), for machine-read statuses.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::NoPlan => "no_plan",
            StopReason::StalePlan => "stale_plan",
            StopReason::EmptyPlan => "empty_plan",
            StopReason::GoalReached => "goal_reached",
            StopReason::CollisionAhead => "collision_ahead",
        }
    }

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

/// The step of a recovery a command belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryPhase {
    /// Turning in place toward the freest heading.
    Spin,
    /// Reversing a little because the way ahead is still blocked.
    BackUp,
    /// Standing still for a plan from the new view.
    Wait,
}

impl RecoveryPhase {
    pub fn name(&self) -> &'static str {
        match self {
            RecoveryPhase::Spin => "spin",
            RecoveryPhase::BackUp => "back_up",
            RecoveryPhase::Wait => "wait",
        }
    }
}

/// Why a recovery started.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryTrigger {
    /// The collision monitor held the robot for `blocked_trigger_s`.
    Blocked,
    /// The robot moved less than `progress_m` in `no_progress_s`.
    NoProgress,
    /// Commanded `progress_m` forward in `blocked_trigger_s` and moved less than
    /// [`STALL_MOVED_M`]: pushing against something the cost grid does not show.
    Stalled,
}

/// A robot that moved less than this while commanded `progress_m` over `blocked_trigger_s` has
/// stalled (odometry is all a controller has to tell contact by).
pub const STALL_MOVED_M: f64 = 0.05;

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Command {
    pub twist: Twist2,
    pub stop: Option<StopReason>,
    /// Set while a recovery drives the robot (its phase and try, counted from 1).
    pub recovery: Option<(RecoveryPhase, u32)>,
}

impl Command {
    pub fn zero() -> Command {
        Command { twist: Twist2::default(), stop: None, recovery: None }
    }
}

/// A recovery under way.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Recovery {
    phase: RecoveryPhase,
    phase_started_s: f64,
    /// Spin: the yaw to turn to (grid frame).
    target_yaw: f64,
    /// Back up: where it started.
    from: [f64; 2],
    try_number: u32,
    /// Steps done: a stalled robot backs up first and spins after.
    spun: bool,
    backed_up: bool,
}

/// Recovery counters for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RecoveryStats {
    /// Recoveries started since the controller started.
    pub started: u32,
    /// Recoveries since the robot last made progress.
    pub tries_without_progress: u32,
    pub last_trigger: Option<RecoveryTrigger>,
    /// `max_tries` recoveries ran without progress: no more until the robot makes some, or
    /// until a trigger has held `rearm_s`.
    pub exhausted: bool,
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
    /// Since when the collision monitor has been holding the robot.
    blocked_since_s: Option<f64>,
    /// Where and when the robot last made progress (moved `progress_m` from the previous anchor).
    progress_anchor: Option<(f64, [f64; 2])>,
    /// Where and when the robot last moved [`STALL_MOVED_M`], and the forward distance
    /// commanded since.
    stall_anchor: Option<(f64, [f64; 2])>,
    commanded_since_m: f64,
    recovery: Option<Recovery>,
    recovery_stats: RecoveryStats,
    /// When the tries ran out (for `rearm_s`).
    exhausted_since_s: Option<f64>,
}

/// A plan straight beside the robot (every waypoint at x = 0 and none at the robot, as
/// `map_turn::turn_in_place_path` makes it): the planner asks for a turn in place.
pub fn is_turn_request(waypoints: &[[f64; 2]]) -> bool {
    !waypoints.is_empty() && waypoints.iter().all(|p| p[0] == 0.0 && p[1] != 0.0)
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
            blocked_since_s: None,
            progress_anchor: None,
            stall_anchor: None,
            commanded_since_m: 0.0,
            recovery: None,
            recovery_stats: RecoveryStats::default(),
            exhausted_since_s: None,
        })
    }

    pub fn recovery_stats(&self) -> RecoveryStats {
        self.recovery_stats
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
        Command { twist: self.last, stop: Some(reason), recovery: None }
    }

    /// The command at `now_s`.
    pub fn tick(&mut self, now_s: f64) -> Command {
        if self.goal_reached {
            self.recovery = None;
            return self.stop(now_s, StopReason::GoalReached);
        }
        let Some(plan_stamp_s) = self.plan.as_ref().map(|p| p.stamp_s) else {
            return self.stop(now_s, StopReason::NoPlan);
        };
        let age = now_s - plan_stamp_s;
        // A plan from the future by more than the timeout means clocks disagree: not trusted.
        // Recoveries need fresh plans too: a planner that stopped answering stops the robot.
        if age.is_nan() || age.abs() > self.config.plan_timeout_s {
            self.recovery = None;
            self.blocked_since_s = None;
            return self.stop(now_s, StopReason::StalePlan);
        }
        self.track_progress(now_s);
        self.track_stall(now_s);
        let (raw, phase) = match self.recovery_twist(now_s) {
            Some((twist, phase)) => (twist, Some(phase)),
            None => match self.plan.as_ref().and_then(|p| self.law(&p.waypoints)) {
                Some(t) => (t, None),
                None => return self.stop(now_s, StopReason::EmptyPlan),
            },
        };
        let reverse_allowed = self.config.allow_reverse || phase == Some(RecoveryPhase::BackUp);
        let wanted = self.clamp_to_limits(raw, reverse_allowed);
        let dt = match self.last_tick_s {
            Some(t) if now_s > t => (now_s - t).min(self.config.period_s() * 4.0),
            _ => self.config.period_s(),
        };
        let ramp = |last: f64, want: f64, accel: f64| last + (want - last).clamp(-accel * dt, accel * dt);
        let twist = self.clamp_to_limits(
            Twist2 {
                linear: ramp(self.last.linear, wanted.linear, self.config.max_linear_accel_mps2),
                angular: ramp(self.last.angular, wanted.angular, self.config.max_angular_accel_rps2),
            },
            reverse_allowed,
        );
        // The monitor checks the arc of the speed the law asks for, not only of the ramped-up
        // command: after a stop the ramp starts slow, and a slow command's short arc would let
        // the robot creep up to the obstacle stop by stop.
        let checked = if phase.is_none() && wanted.linear.abs() > twist.linear.abs() { wanted } else { twist };
        if self.config.collision_monitor && self.arc_crosses_high_cost(checked) {
            if phase == Some(RecoveryPhase::BackUp) {
                // Something behind as well: stop reversing and wait for a plan instead.
                self.enter_phase(RecoveryPhase::Wait, now_s);
            } else if phase.is_none() {
                let since = *self.blocked_since_s.get_or_insert(now_s);
                if now_s - since >= self.config.recovery.blocked_trigger_s {
                    self.start_recovery(now_s, RecoveryTrigger::Blocked);
                }
            }
            return self.stop(now_s, StopReason::CollisionAhead);
        }
        if phase.is_none() {
            self.blocked_since_s = None;
            self.commanded_since_m += twist.linear.abs() * dt;
            if self.plan.as_ref().is_some_and(|p| is_turn_request(&p.waypoints)) {
                // Turning as the planner asks (a map turn, a start scan) is not lack of progress.
                self.progress_anchor = self.position().map(|p| (now_s, p));
            }
            if self.stalled(now_s) {
                self.start_recovery(now_s, RecoveryTrigger::Stalled);
            } else if self.no_progress(now_s) {
                self.start_recovery(now_s, RecoveryTrigger::NoProgress);
            }
        }
        self.last = twist;
        self.last_tick_s = Some(now_s);
        let recovery = phase.zip(self.recovery.map(|r| r.try_number));
        Command { twist, stop: None, recovery }
    }

    fn position(&self) -> Option<[f64; 2]> {
        self.grid_from_base.map(|p| [p.translation.x, p.translation.y])
    }

    /// Moves the progress anchor once the robot is `progress_m` from it; progress also ends a
    /// run of recoveries.
    fn track_progress(&mut self, now_s: f64) {
        let Some(here) = self.position() else { return };
        match self.progress_anchor {
            Some((_, at)) if (here[0] - at[0]).hypot(here[1] - at[1]) < self.config.recovery.progress_m => {}
            Some(_) => {
                self.progress_anchor = Some((now_s, here));
                if self.recovery.is_none() {
                    self.recovery_stats.tries_without_progress = 0;
                    self.recovery_stats.exhausted = false;
                }
            }
            None => self.progress_anchor = Some((now_s, here)),
        }
    }

    /// Restarts the stall window once the robot has moved [`STALL_MOVED_M`].
    fn track_stall(&mut self, now_s: f64) {
        let Some(here) = self.position() else { return };
        let moved = self.stall_anchor.is_none_or(|(_, at)| (here[0] - at[0]).hypot(here[1] - at[1]) >= STALL_MOVED_M);
        if moved {
            self.stall_anchor = Some((now_s, here));
            self.commanded_since_m = 0.0;
        }
    }

    fn stalled(&self, now_s: f64) -> bool {
        let r = &self.config.recovery;
        self.stall_anchor.is_some_and(|(t, _)| now_s - t >= r.blocked_trigger_s)
            && self.commanded_since_m >= r.progress_m
    }

    fn no_progress(&self, now_s: f64) -> bool {
        self.progress_anchor.is_some_and(|(t, _)| now_s - t >= self.config.recovery.no_progress_s)
    }

    fn start_recovery(&mut self, now_s: f64, trigger: RecoveryTrigger) {
        let r = &self.config.recovery;
        let stats = &mut self.recovery_stats;
        if !r.enabled || self.grid_from_base.is_none() {
            return;
        }
        if stats.exhausted {
            let rearmed = r.rearm_s > 0.0 && self.exhausted_since_s.is_some_and(|t| now_s - t >= r.rearm_s);
            if !rearmed {
                return;
            }
            // One more try; it counts as the last, so the next wait starts when it ends.
            stats.exhausted = false;
            stats.tries_without_progress = r.max_tries.saturating_sub(1);
        }
        if stats.tries_without_progress >= r.max_tries {
            stats.exhausted = true;
            self.exhausted_since_s = Some(now_s);
            return;
        }
        stats.tries_without_progress += 1;
        stats.started += 1;
        stats.last_trigger = Some(trigger);
        let try_number = stats.tries_without_progress;
        // Stalled against something unseen: back away from it before turning.
        let phase = if trigger == RecoveryTrigger::Stalled && r.backup_m > 0.0 {
            RecoveryPhase::BackUp
        } else {
            RecoveryPhase::Spin
        };
        self.recovery = Some(Recovery {
            phase,
            phase_started_s: now_s,
            target_yaw: self.spin_target(try_number),
            from: self.position().unwrap_or([0.0, 0.0]),
            try_number,
            spun: false,
            backed_up: false,
        });
        self.blocked_since_s = None;
        self.stall_anchor = None;
    }

    /// The yaw (grid frame) a spin turns to from here.
    fn spin_target(&self, try_number: u32) -> f64 {
        let yaw = self.grid_from_base.map_or(0.0, |p| p.rotation.angle());
        yaw + self.freest_turn(try_number)
    }

    fn enter_phase(&mut self, phase: RecoveryPhase, now_s: f64) {
        let from = self.position().unwrap_or([0.0, 0.0]);
        if let Some(r) = &mut self.recovery {
            r.phase = phase;
            r.phase_started_s = now_s;
            r.from = from;
        }
    }

    /// The twist the recovery under way asks for, advancing its phases; `None` when there is
    /// none (or it just ended: then the progress window restarts).
    fn recovery_twist(&mut self, now_s: f64) -> Option<(Twist2, RecoveryPhase)> {
        let r = self.recovery?;
        let cfg = self.config.recovery.clone();
        let w_max = self.config.max_angular_rps.min(HARD_MAX_ANGULAR_RPS);
        let elapsed = now_s - r.phase_started_s;
        match r.phase {
            RecoveryPhase::Spin => {
                let yaw = self.grid_from_base.map_or(r.target_yaw, |p| p.rotation.angle());
                let left = wrap_angle(r.target_yaw - yaw);
                // A spin that cannot finish (slipping, a pose that stopped coming) gives up.
                let timeout = cfg.max_spin_rad / w_max + 2.0;
                if left.abs() > 0.05 && elapsed < timeout {
                    return Some((Twist2 { linear: 0.0, angular: left.signum() * w_max }, RecoveryPhase::Spin));
                }
                let v = self.config.max_linear_mps.min(HARD_MAX_LINEAR_MPS);
                let ahead_blocked = self.arc_crosses_high_cost(Twist2 { linear: v, angular: 0.0 });
                let next = if ahead_blocked && cfg.backup_m > 0.0 && !r.backed_up {
                    RecoveryPhase::BackUp
                } else {
                    RecoveryPhase::Wait
                };
                self.enter_phase(next, now_s);
                if let Some(rec) = &mut self.recovery {
                    rec.spun = true;
                }
                self.recovery_twist(now_s)
            }
            RecoveryPhase::BackUp => {
                let here = self.position().unwrap_or(r.from);
                let moved = (here[0] - r.from[0]).hypot(here[1] - r.from[1]);
                if moved < cfg.backup_m && elapsed < cfg.backup_m / cfg.backup_mps + 2.0 {
                    return Some((Twist2 { linear: -cfg.backup_mps, angular: 0.0 }, RecoveryPhase::BackUp));
                }
                // A stalled robot spins after backing up, toward the freest heading from here.
                let spin_to = (!r.spun).then(|| self.spin_target(r.try_number));
                self.enter_phase(if spin_to.is_some() { RecoveryPhase::Spin } else { RecoveryPhase::Wait }, now_s);
                if let Some(rec) = &mut self.recovery {
                    rec.backed_up = true;
                    rec.target_yaw = spin_to.unwrap_or(rec.target_yaw);
                }
                self.recovery_twist(now_s)
            }
            RecoveryPhase::Wait => {
                if elapsed < cfg.wait_s {
                    return Some((Twist2::default(), RecoveryPhase::Wait));
                }
                self.recovery = None;
                self.progress_anchor = self.position().map(|p| (now_s, p));
                None
            }
        }
    }

    /// The turn (rad, + left) to the freest heading: the smallest turn of at least
    /// `min_spin_rad` whose ray stays below `monitor_cost` for `scan_range_m`, trying the side
    /// with more free space around it first (the other side first on even tries, so repeated
    /// recoveries do not repeat one turn); without a clear ray, the ray that runs farthest.
    fn freest_turn(&self, try_number: u32) -> f64 {
        let r = &self.config.recovery;
        let step = 15f64.to_radians();
        let n = (r.max_spin_rad / step).floor() as i64;
        let turns: Vec<f64> = (-n..=n).map(|k| k as f64 * step).filter(|t| t.abs() >= r.min_spin_rad - 1e-9).collect();
        if turns.is_empty() {
            return 0.0;
        }
        let free: Vec<f64> = turns.iter().map(|&t| self.free_distance(t)).collect();
        let side_room =
            |sign: f64| -> f64 { turns.iter().zip(&free).filter(|(t, _)| t.signum() == sign).map(|(_, f)| f).sum() };
        let mut first = if side_room(1.0) >= side_room(-1.0) { 1.0 } else { -1.0 };
        if try_number.is_multiple_of(2) {
            first = -first;
        }
        let clear = |i: &usize| free[*i] >= r.scan_range_m - 1e-9;
        let order = |i: &usize| (turns[*i].abs(), if turns[*i].signum() == first { 0 } else { 1 });
        let mut idx: Vec<usize> = (0..turns.len()).collect();
        idx.sort_by(|a, b| order(a).partial_cmp(&order(b)).unwrap_or(std::cmp::Ordering::Equal));
        if let Some(i) = idx.iter().find(|i| clear(i)) {
            return turns[*i];
        }
        // Farthest ray; ties to the smaller turn on the preferred side.
        let best = idx.iter().copied().fold(idx[0], |b, i| if free[i] > free[b] + 1e-9 { i } else { b });
        turns[best]
    }

    /// How far the robot's centre can go from here along heading `turn` (relative) before a
    /// cell of at least `monitor_cost`, up to `scan_range_m`.
    fn free_distance(&self, turn: f64) -> f64 {
        let (Some(grid), Some(pose)) = (&self.grid, &self.grid_from_base) else { return 0.0 };
        let range = self.config.recovery.scan_range_m;
        let step = (grid.resolution_m * 0.5).max(0.01);
        let (c, s) = (turn.cos(), turn.sin());
        let mut d = step;
        while d <= range + 1e-9 {
            let p = pose * Point2::new(d * c, d * s);
            if grid.cell_value([p.x, p.y]) >= self.config.monitor_cost {
                return d - step;
            }
            d += step;
        }
        range
    }

    fn clamp_to_limits(&self, t: Twist2, reverse_allowed: bool) -> Twist2 {
        let v_max = self.config.max_linear_mps.min(HARD_MAX_LINEAR_MPS);
        let w_max = self.config.max_angular_rps.min(HARD_MAX_ANGULAR_RPS);
        let v_min = if reverse_allowed { -v_max } else { 0.0 };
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
            grid.cell_value([p.x, p.y]) >= self.config.monitor_cost
        })
    }
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn angles_wrap_into_the_half_open_interval() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
    }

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

    /// A wall across the robot's way 0.4 m ahead (x >= 0.4 in odom), open to the left and right,
    /// in a grid 20 m across.
    fn wall_ahead() -> CostGrid {
        let cells: Vec<f32> = (0..200)
            .flat_map(|_| (0..200).map(|i| if -10.0 + (i as f64 + 0.5) * 0.1 >= 0.4 { 1.0 } else { 0.0 }))
            .collect();
        CostGrid::new(0.1, [-10.0, -10.0], 200, 200, cells, 0.0).expect("grid")
    }

    /// Drive the controller on unicycle kinematics for `seconds` at 20 Hz, the planner always
    /// asking for 1 m straight ahead of wherever the robot faces; returns the final pose and
    /// the recovery phases seen, and checks that the robot's centre never reached a cell of
    /// cost 1.
    /// The pose after every tick, with the recovery phase that drove it.
    type Track = Vec<([f64; 3], Option<RecoveryPhase>)>;

    /// Drive the controller on unicycle kinematics toward a straight plan for `seconds`; x is
    /// held below `wall_x` (a wall the grid need not show). The final pose, the recovery phases
    /// in order, and the track.
    fn drive_until_wall(c: &mut Controller, seconds: f64, wall_x: f64) -> ([f64; 3], Vec<RecoveryPhase>, Track) {
        let grid = c.grid.clone().expect("a grid");
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
        let (mut phases, mut track) = (Vec::new(), Vec::new());
        let dt = 0.05;
        for k in 0..(seconds / dt) as usize {
            let now = k as f64 * dt;
            c.set_pose(Isometry2::new(Vector2::new(x, y), yaw));
            c.set_plan(now, ahead(8, 0.125, 0.0));
            let cmd = c.tick(now);
            let phase = cmd.recovery.map(|(p, _)| p);
            if let Some(p) = phase {
                if phases.last() != Some(&p) {
                    phases.push(p);
                }
            }
            x = (x + cmd.twist.linear * dt * yaw.cos()).min(wall_x);
            y += cmd.twist.linear * dt * yaw.sin();
            yaw += cmd.twist.angular * dt;
            assert!(grid.cell_value([x, y]) < 1.0, "drove into a wall at ({x}, {y}), t = {now}");
            track.push(([x, y, yaw], phase));
        }
        ([x, y, yaw], phases, track)
    }

    fn drive_into(c: &mut Controller, seconds: f64) -> ([f64; 3], Vec<RecoveryPhase>) {
        let (pose, phases, _) = drive_until_wall(c, seconds, f64::INFINITY);
        (pose, phases)
    }

    #[test]
    fn a_robot_blocked_on_every_side_it_plans_turns_away_and_then_moves_on() {
        let mut c = Controller::new(ControllerConfig::default()).expect("config");
        c.set_grid(wall_ahead());
        let (pose, phases) = drive_into(&mut c, 30.0);
        let stats = c.recovery_stats();
        assert!(stats.started >= 1 && stats.last_trigger == Some(RecoveryTrigger::Blocked), "{stats:?}");
        assert_eq!(phases.first(), Some(&RecoveryPhase::Spin), "{phases:?}");
        // Turned at least 60° away from the wall, and drove on along it for more than a metre.
        assert!(pose[2].abs() > 1.0, "final yaw {}", pose[2]);
        assert!(pose[1].abs() > 1.0, "final pose {pose:?}");
        // Without recoveries the monitor holds it in front of the wall for good.
        let off = ControllerConfig {
            recovery: RecoveryConfig { enabled: false, ..Default::default() },
            ..Default::default()
        };
        let mut c = Controller::new(off).expect("config");
        c.set_grid(wall_ahead());
        let (pose, phases) = drive_into(&mut c, 30.0);
        assert!(phases.is_empty() && pose[0] < 0.4 && pose[1].abs() < 0.05, "{pose:?}");
    }

    #[test]
    fn recoveries_stop_after_max_tries_without_progress_and_back_up_when_still_blocked() {
        // Walls all round (a box 0.2 m across, less than `progress_m` corner to corner): every
        // spin still faces a wall and no move counts as progress.
        let cells: Vec<f32> = (0..60)
            .flat_map(|j| {
                (0..60).map(move |i| {
                    let (x, y) = (-3.0 + (i as f64 + 0.5) * 0.1, -3.0 + (j as f64 + 0.5) * 0.1);
                    if x.abs().max(y.abs()) >= 0.1 {
                        1.0
                    } else {
                        0.0
                    }
                })
            })
            .collect();
        let boxed = CostGrid::new(0.1, [-3.0, -3.0], 60, 60, cells, 1.0).expect("grid");
        let config = |rearm_s| ControllerConfig {
            recovery: RecoveryConfig { max_tries: 3, rearm_s, ..Default::default() },
            ..Default::default()
        };
        let mut c = Controller::new(config(0.0)).expect("config");
        c.set_grid(boxed.clone());
        let (pose, phases) = drive_into(&mut c, 90.0);
        let stats = c.recovery_stats();
        assert_eq!((stats.started, stats.exhausted), (3, true), "{stats:?}");
        assert!(phases.contains(&RecoveryPhase::Wait), "{phases:?}");
        assert!(pose[0].abs() < 0.1 && pose[1].abs() < 0.1, "{pose:?}");

        // Re-armed: once the tries are out, one more every 10 s held, each the last again.
        let mut c = Controller::new(config(10.0)).expect("config");
        c.set_grid(boxed);
        drive_into(&mut c, 90.0);
        let stats = c.recovery_stats();
        assert!((5..=9).contains(&stats.started), "{stats:?}");
        assert_eq!(stats.tries_without_progress, 3, "{stats:?}");
    }

    /// A wall the cost grid does not show at x = 1 (the robot's centre stops 0.2 m short): the
    /// robot pushes without moving, stalls, backs away from it first, then turns.
    #[test]
    fn a_robot_pushing_against_something_unseen_backs_up_then_turns() {
        let free = CostGrid::new(0.1, [-5.0, -5.0], 100, 100, vec![0.0; 10_000], 0.0).expect("grid");
        let mut c = Controller::new(ControllerConfig::default()).expect("config");
        c.set_grid(free);
        let ([_, _, yaw], phases, track) = drive_until_wall(&mut c, 12.0, 0.8);
        let stats = c.recovery_stats();
        assert_eq!(stats.last_trigger, Some(RecoveryTrigger::Stalled), "{stats:?}");
        assert_eq!(phases.get(..2), Some(&[RecoveryPhase::BackUp, RecoveryPhase::Spin][..]), "{phases:?}");
        let first = track.iter().position(|(_, p)| p.is_some()).expect("a recovery");
        let farthest_back = track[first..].iter().map(|(pose, _)| pose[0]).fold(0.8, f64::min);
        assert!(farthest_back < 0.6, "backed away from the wall: {farthest_back}");
        assert!(yaw.abs() > 0.3, "turned: {yaw}");
    }

    /// Turning in place for 12 s (longer than `no_progress_s`): as the planner asks it (a plan
    /// straight beside the robot) no recovery starts; a policy path that points nearly
    /// sideways turns the robot the same way, makes no progress either, and does start one.
    #[test]
    fn a_turn_the_planner_asks_for_is_not_lack_of_progress() {
        let free = CostGrid::new(0.1, [-5.0, -5.0], 100, 100, vec![0.0; 10_000], 0.0).expect("grid");
        let turn = crate::map_turn::turn_in_place_path(1.0, 8, 0.1);
        assert!(is_turn_request(&turn));
        let sideways: Vec<[f64; 2]> = turn.iter().map(|p| [-0.01, p[1]]).collect();
        assert!(!is_turn_request(&sideways) && !is_turn_request(&[]) && !is_turn_request(&[[0.0, 0.0]]));
        for (plan, recovers) in [(turn, false), (sideways, true)] {
            let mut c = Controller::new(ControllerConfig::default()).expect("config");
            c.set_grid(free.clone());
            let mut yaw = 0.0f64;
            let mut turned = 0.0;
            for k in 0..240 {
                let now = k as f64 * 0.05;
                c.set_pose(Isometry2::new(Vector2::new(0.0, 0.0), yaw));
                c.set_plan(now, plan.clone());
                let cmd = c.tick(now);
                yaw += cmd.twist.angular * 0.05;
                turned += cmd.twist.angular.abs() * 0.05;
            }
            assert!(turned > 4.0, "turned in place: {turned}");
            assert_eq!(c.recovery_stats().started > 0, recovers, "{:?}", c.recovery_stats());
        }
    }

    #[test]
    fn stop_reason_names_are_the_serialised_names() {
        use StopReason::*;
        for why in [NoPlan, StalePlan, EmptyPlan, GoalReached, CollisionAhead] {
            assert_eq!(serde_json::to_string(&why).expect("json"), format!("\"{}\"", why.name()));
        }
    }

    #[test]
    fn recovery_parameters_are_validated_with_their_keys() {
        let bad = ControllerConfig {
            recovery: RecoveryConfig { backup_mps: 0.9, ..Default::default() },
            ..Default::default()
        };
        assert!(matches!(bad.validate(), Err(ControlError::AboveHardLimit { key: "recovery.backup_mps", .. })));
        let bad = ControllerConfig {
            recovery: RecoveryConfig { wait_s: f64::NAN, ..Default::default() },
            ..Default::default()
        };
        let Err(ControlError::Field(e)) = bad.validate() else { panic!("NaN wait_s accepted") };
        assert_eq!(e.to_string(), "recovery.wait_s = NaN: must be from 0 to 3600 s");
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
