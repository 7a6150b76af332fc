//! The logic of `controller_node`: parameters (the hard limits 0.5 m/s and 0.4 rad/s can be
//! lowered, never raised) and a state machine around navid_core's `Controller` that takes
//! /plan, /goal_reached, odometry and the cost grid and gives the velocity command for a time.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::{Isometry2, Vector2};
use navid_core::control::{Command, ControlLaw, Controller, ControllerConfig, RecoveryConfig, StopReason};
use navid_core::costgrid::CostGrid;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use navid_msgs::geometry_msgs::{Twist, TwistStamped, Vector3};
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::navid::CostGrid as CostGridMsg;
use navid_msgs::std_msgs::Header;
use navid_ros::diagnostics::RejectionCounts;
use navid_ros::params::{require_frame, require_period};
use navid_ros::tf::same_frame;
use navid_ros::{NodeParameters, ParamError};
use serde::{Deserialize, Serialize};

/// The message type of /cmd_vel.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum CmdVelType {
    #[default]
    Twist,
    TwistStamped,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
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
    pub plan_timeout_s: f64,
    pub collision_monitor: bool,
    pub monitor_horizon_s: f64,
    pub monitor_cost: f32,
    /// Spin / back up / wait when the robot cannot follow its plan (`recovery.*`).
    pub recovery: RecoveryConfig,
    pub cmd_vel_type: CmdVelType,
    pub base_frame: String,
    pub odom_frame: String,
    /// Also send one command per received plan, stamped with the plan's stamp (a lockstep
    /// simulator with `cmd_vel_type:=twist_stamped` waits for exactly that answer).
    pub answer_plans: bool,
    pub diagnostics_period_s: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        let c = ControllerConfig::default();
        ControllerParams {
            law: c.law,
            lookahead_m: c.lookahead_m,
            pd_waypoint: c.pd_waypoint,
            pd_period_s: c.pd_period_s,
            max_linear_mps: c.max_linear_mps,
            max_angular_rps: c.max_angular_rps,
            max_linear_accel_mps2: c.max_linear_accel_mps2,
            max_angular_accel_rps2: c.max_angular_accel_rps2,
            allow_reverse: c.allow_reverse,
            rate_hz: c.rate_hz,
            plan_timeout_s: c.plan_timeout_s,
            collision_monitor: c.collision_monitor,
            monitor_horizon_s: c.monitor_horizon_s,
            monitor_cost: c.monitor_cost,
            recovery: c.recovery,
            cmd_vel_type: CmdVelType::Twist,
            base_frame: "base_link".into(),
            odom_frame: "odom".into(),
            answer_plans: false,
            diagnostics_period_s: 1.0,
        }
    }
}

impl ControllerParams {
    pub fn config(&self) -> ControllerConfig {
        ControllerConfig {
            law: self.law,
            lookahead_m: self.lookahead_m,
            pd_waypoint: self.pd_waypoint,
            pd_period_s: self.pd_period_s,
            max_linear_mps: self.max_linear_mps,
            max_angular_rps: self.max_angular_rps,
            max_linear_accel_mps2: self.max_linear_accel_mps2,
            max_angular_accel_rps2: self.max_angular_accel_rps2,
            allow_reverse: self.allow_reverse,
            rate_hz: self.rate_hz,
            plan_timeout_s: self.plan_timeout_s,
            collision_monitor: self.collision_monitor,
            monitor_horizon_s: self.monitor_horizon_s,
            monitor_cost: self.monitor_cost,
            recovery: self.recovery.clone(),
        }
    }
}

impl NodeParameters for ControllerParams {
    fn validate(&self) -> Result<(), ParamError> {
        use navid_core::control::ControlError;
        self.config().validate().map_err(|e| match e {
            ControlError::Field(field) => ParamError::from(field),
            ControlError::AboveHardLimit { key, value, .. } => {
                ParamError::Invalid { key: key.into(), value: value.to_string(), reason: e.to_string() }
            }
        })?;
        require_period("diagnostics_period_s", self.diagnostics_period_s)?;
        require_frame("base_frame", &self.base_frame)?;
        require_frame("odom_frame", &self.odom_frame)?;
        Ok(())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InputError {
    #[error("plan in frame '{got}', expected '{want}'")]
    PlanFrame { got: String, want: String },
    #[error("cost grid in frame '{got}', expected '{want}'")]
    GridFrame { got: String, want: String },
    #[error("cost grid: {0}")]
    Grid(String),
}

impl InputError {
    /// The short name /diagnostics counts this rejection under (`inputs_rejected.<reason>`).
    pub fn reason(&self) -> &'static str {
        match self {
            InputError::PlanFrame { .. } => "plan_frame",
            InputError::GridFrame { .. } => "grid_frame",
            InputError::Grid(_) => "grid",
        }
    }
}

#[derive(Default)]
struct Counters {
    plans: u64,
    commands: u64,
    stops: u64,
    /// Plans, grids and odometry that could not be used.
    rejected: RejectionCounts,
}

/// Odometry and grids kept for answering plans by their stamps (a plan is at most a few
/// frames old, odometry comes at up to 100 Hz).
const POSE_HISTORY: usize = 256;
const GRID_HISTORY: usize = 4;

pub struct ControllerCore {
    params: ControllerParams,
    controller: Controller,
    counters: Counters,
    last: Option<Command>,
    /// With `answer_plans`: recent poses and grids by stamp (ns), so a plan is answered with
    /// the pose and grid of its own time, whatever arrived since: a replay gives the same
    /// commands however fast the messages came.
    poses: VecDeque<(i64, Isometry2<f64>)>,
    grids: VecDeque<(i64, Arc<CostGrid>)>,
}

impl ControllerCore {
    pub fn new(params: ControllerParams) -> Result<Self, navid_core::control::ControlError> {
        let controller = Controller::new(params.config())?;
        Ok(ControllerCore {
            params,
            controller,
            counters: Counters::default(),
            last: None,
            poses: VecDeque::new(),
            grids: VecDeque::new(),
        })
    }

    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// A plan in base_link; an empty path is a valid "stop" plan.
    pub fn on_plan(&mut self, path: &Path) -> Result<(), InputError> {
        if !same_frame(&path.header.frame_id, &self.params.base_frame) {
            return Err(self.rejected(InputError::PlanFrame {
                got: path.header.frame_id.clone(),
                want: self.params.base_frame.clone(),
            }));
        }
        let waypoints = path.poses.iter().map(|p| [p.pose.position.x, p.pose.position.y]).collect();
        self.controller.set_plan(path.header.stamp.to_secs_f64(), waypoints);
        self.counters.plans += 1;
        Ok(())
    }

    pub fn on_goal_reached(&mut self, reached: bool) {
        self.controller.set_goal_reached(reached);
    }

    pub fn on_odom(&mut self, odom: &Odometry) {
        let p = &odom.pose.pose;
        let (x, y, yaw) = (p.position.x, p.position.y, p.orientation.yaw());
        if [x, y, yaw].iter().all(|v| v.is_finite()) {
            let pose = Isometry2::new(Vector2::new(x, y), yaw);
            if self.params.answer_plans {
                keep(&mut self.poses, odom.header.stamp.to_nanos(), pose, POSE_HISTORY);
            } else {
                self.controller.set_pose(pose);
            }
        } else {
            self.counters.rejected.add("odom_not_finite");
        }
    }

    /// Count a rejected input by its reason, and hand the error on.
    fn rejected(&mut self, e: InputError) -> InputError {
        self.counters.rejected.add(e.reason());
        e
    }

    pub fn on_grid(&mut self, msg: &CostGridMsg) -> Result<(), InputError> {
        if !same_frame(&msg.header.frame_id, &self.params.odom_frame) {
            return Err(self.rejected(InputError::GridFrame {
                got: msg.header.frame_id.clone(),
                want: self.params.odom_frame.clone(),
            }));
        }
        let grid = match navid_ros::cost_grid::cost_grid_from_msg(msg) {
            Ok(grid) => grid,
            Err(e) => return Err(self.rejected(InputError::Grid(e.to_string()))),
        };
        if self.params.answer_plans {
            keep(&mut self.grids, msg.header.stamp.to_nanos(), Arc::new(grid), GRID_HISTORY);
        } else {
            self.controller.set_grid(grid);
        }
        Ok(())
    }

    /// The answer to a plan stamped `stamp` (`answer_plans`): the command for that time, with
    /// the newest pose and grid not after it (the oldest kept when all are later).
    pub fn answer(&mut self, stamp: Time) -> Command {
        let t = stamp.to_nanos();
        if let Some(pose) = at_or_before(&self.poses, t) {
            self.controller.set_pose(*pose);
        }
        if let Some(grid) = at_or_before(&self.grids, t) {
            self.controller.set_grid(Arc::clone(grid));
        }
        self.tick(stamp.to_secs_f64())
    }

    /// The command at `now_s` (the node's clock: wall or sim time).
    pub fn tick(&mut self, now_s: f64) -> Command {
        let cmd = self.controller.tick(now_s);
        self.counters.commands += 1;
        self.counters.stops += u64::from(cmd.stop.is_some());
        self.last = Some(cmd);
        cmd
    }

    pub fn status(&self, node_name: &str) -> DiagnosticStatus {
        let c = &self.counters;
        let mut values = vec![
            KeyValue::new("plans", c.plans),
            KeyValue::new("commands", c.commands),
            KeyValue::new("stops", c.stops),
            KeyValue::new("inputs_rejected", c.rejected.total()),
        ];
        values.extend(c.rejected.key_values("inputs_rejected"));
        if let Some(cmd) = &self.last {
            values.push(KeyValue::new("linear_mps", format!("{:.3}", cmd.twist.linear)));
            values.push(KeyValue::new("angular_rps", format!("{:.3}", cmd.twist.angular)));
        }
        let r = self.controller.recovery_stats();
        values.push(KeyValue::new("recoveries", r.started));
        values.push(KeyValue::new("recoveries_without_progress", r.tries_without_progress));
        values.push(KeyValue::new("recoveries_exhausted", r.exhausted));
        let (level, message) = match &self.last {
            Some(cmd) => command_summary(cmd),
            None => (DiagnosticStatus::WARN, "not started".to_string()),
        };
        let message = if r.exhausted { format!("{message} (recoveries exhausted)") } else { message };
        DiagnosticStatus {
            level,
            name: format!("{node_name}: controller"),
            message,
            hardware_id: String::new(),
            values,
        }
    }
}

/// Level and message of one command: following the plan, stopped (why) or in a recovery.
fn command_summary(cmd: &Command) -> (u8, String) {
    match (cmd.stop, cmd.recovery) {
        (Some(StopReason::GoalReached), _) => (DiagnosticStatus::OK, "stopped: goal reached".to_string()),
        (Some(why), _) => (DiagnosticStatus::WARN, format!("stopped: {}", why.describe())),
        (None, Some((phase, n))) => (DiagnosticStatus::WARN, format!("recovery {n}: {}", phase.name())),
        (None, None) => (DiagnosticStatus::OK, "following the plan".to_string()),
    }
}

/// What one command was, for `controller/diagnostics` (one status per command, stamped like
/// it): `state` is `following`, `stopped` or `recovery`, with the stop reason or the
/// recovery's phase and try. Logs then say why the robot stood still, frame by frame.
pub fn command_diagnostics(cmd: &Command, stamp: Time, node_name: &str) -> DiagnosticArray {
    let (level, message) = command_summary(cmd);
    let mut values = vec![
        KeyValue::new("linear_mps", format!("{:.3}", cmd.twist.linear)),
        KeyValue::new("angular_rps", format!("{:.3}", cmd.twist.angular)),
    ];
    match (cmd.stop, cmd.recovery) {
        (Some(why), _) => {
            values.push(KeyValue::new("state", "stopped"));
            values.push(KeyValue::new("stop_reason", why.name()));
        }
        (None, Some((phase, n))) => {
            values.push(KeyValue::new("state", "recovery"));
            values.push(KeyValue::new("recovery_phase", phase.name()));
            values.push(KeyValue::new("recovery_try", n));
        }
        (None, None) => values.push(KeyValue::new("state", "following")),
    }
    let status =
        DiagnosticStatus { level, name: format!("{node_name}: command"), message, hardware_id: String::new(), values };
    DiagnosticArray { header: Header::new(stamp, ""), status: vec![status] }
}

/// Insert by stamp (messages may arrive out of order), keeping the newest `cap`.
fn keep<T>(history: &mut VecDeque<(i64, T)>, stamp: i64, value: T, cap: usize) {
    let at = history.partition_point(|(t, _)| *t <= stamp);
    history.insert(at, (stamp, value));
    while history.len() > cap {
        history.pop_front();
    }
}

fn at_or_before<T>(history: &VecDeque<(i64, T)>, stamp: i64) -> Option<&T> {
    let n = history.partition_point(|(t, _)| *t <= stamp);
    history.get(n.saturating_sub(1)).map(|(_, v)| v)
}

/// A command as geometry_msgs/Twist.
pub fn twist_msg(cmd: &Command) -> Twist {
    Twist {
        linear: Vector3 { x: cmd.twist.linear, y: 0.0, z: 0.0 },
        angular: Vector3 { x: 0.0, y: 0.0, z: cmd.twist.angular },
    }
}

/// A command as geometry_msgs/TwistStamped in base_link.
pub fn twist_stamped_msg(cmd: &Command, stamp: Time, base_frame: &str) -> TwistStamped {
    TwistStamped { header: Header::new(stamp, base_frame), twist: twist_msg(cmd) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::geometry_msgs::{Pose, PoseStamped};

    fn plan(stamp_s: f64, frame: &str) -> Path {
        let header = Header::new(Time::from_secs_f64(stamp_s), frame);
        let poses = (1..=8)
            .map(|i| PoseStamped { header: header.clone(), pose: Pose::planar(0.125 * i as f64, 0.0, 0.0) })
            .collect();
        Path { header, poses }
    }

    #[test]
    fn plans_drive_until_stale_and_wrong_frames_are_refused() {
        let mut core = ControllerCore::new(ControllerParams::default()).expect("params");
        assert_eq!(core.tick(0.0).stop, Some(StopReason::NoPlan));
        assert!(matches!(core.on_plan(&plan(1.0, "odom")), Err(InputError::PlanFrame { .. })));
        let mut bad_odom = odom_at(1.0, f64::NAN, 0.0);
        bad_odom.header.frame_id = "odom".into();
        core.on_odom(&bad_odom);
        let status = core.status("/controller_node");
        let value = |k: &str| status.values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(value("inputs_rejected").as_deref(), Some("2"));
        assert_eq!(value("inputs_rejected.plan_frame").as_deref(), Some("1"));
        assert_eq!(value("inputs_rejected.odom_not_finite").as_deref(), Some("1"));
        core.on_plan(&plan(1.0, "base_link")).expect("plan");
        let cmd = core.tick(1.05);
        assert!(cmd.stop.is_none() && cmd.twist.linear > 0.0);
        assert_eq!(core.tick(1.6).stop, Some(StopReason::StalePlan));
        let t = twist_stamped_msg(&cmd, Time::from_secs_f64(1.05), "base_link");
        assert_eq!((t.twist.linear.x, t.header.frame_id.as_str()), (cmd.twist.linear, "base_link"));
        assert!(core.status("/controller_node").message.contains("stale"));
    }

    fn odom_at(stamp_s: f64, x: f64, yaw: f64) -> Odometry {
        let mut o = Odometry { header: Header::new(Time::from_secs_f64(stamp_s), "odom"), ..Default::default() };
        o.pose.pose = Pose::planar(x, 0.0, yaw);
        o
    }

    #[test]
    fn answered_plans_use_the_pose_and_grid_of_their_own_stamp() {
        let params = ControllerParams { answer_plans: true, max_linear_accel_mps2: 100.0, ..Default::default() };
        let mut core = ControllerCore::new(params).expect("params");
        // A wall at x ≥ 1.5 in odom; facing it from x = 0 the next second's arc is clear,
        // from x = 1.2 it is not.
        let cells: Vec<f32> = (0..40)
            .flat_map(|_| (0..40).map(|i| if -2.0 + (i as f64 + 0.5) * 0.1 >= 1.5 { 1.0 } else { 0.0 }))
            .collect();
        let grid = CostGrid::new(0.1, [-2.0, -2.0], 40, 40, cells, 0.3).expect("grid");
        let msg = navid_ros::cost_grid::cost_grid_msg(&grid, Header::new(Time::from_secs_f64(0.9), "odom"));
        core.on_grid(&msg).expect("grid");
        // Odometry arrives out of order and runs ahead of the plan.
        core.on_odom(&odom_at(1.5, 1.2, 0.0));
        core.on_odom(&odom_at(1.0, 0.0, 0.0));
        core.on_plan(&plan(1.0, "base_link")).expect("plan");
        let early = core.answer(Time::from_secs_f64(1.0));
        assert!(early.stop.is_none() && early.twist.linear > 0.0, "{early:?}");
        core.on_plan(&plan(1.5, "base_link")).expect("plan");
        assert_eq!(core.answer(Time::from_secs_f64(1.5)).stop, Some(StopReason::CollisionAhead));
    }

    #[test]
    fn raising_the_hard_limits_is_a_parameter_error() {
        let p = ControllerParams { max_angular_rps: 0.8, ..Default::default() };
        let err = p.validate().expect_err("0.8 rad/s is above the limit");
        assert!(err.to_string().contains("max_angular_rps"), "{err}");
    }
}
