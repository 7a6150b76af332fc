//! The logic of `sim_node`: parameters and a state machine over [`navid_sim::Simulator`] that
//! produces, for each control period, the messages to publish; the binary only moves them
//! over DDS and decides when to advance (real time, as fast as possible, or lockstep).

use std::ops::RangeInclusive;
use std::sync::Arc;

use navid_msgs::geometry_msgs::{PointStamped, PoseStamped};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::rosgraph_msgs::Clock;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::std_msgs::{Header, UInt32};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::params::{require_period, require_within, MAX_PERIOD_S, MIN_PERIOD_S};
use navid_ros::{require, NodeParameters, ParamError};
use navid_sim::camera;
use navid_sim::episode::{EpisodeConfig, WorldContext};
use navid_sim::expert::{Tracker, TrackerConfig};
use navid_sim::{messages, CameraConfig, Pose2, Randomisation, RobotConfig, SimConfig, Simulator, World};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Advance at `rate_factor` times real time.
    Realtime,
    /// Advance as fast as the machine allows.
    Fast,
    /// Advance only when a /cmd_vel answers the last camera frame, or a /sim/step request says so.
    Lockstep,
}

/// The message type on /cmd_vel.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CmdVelType {
    /// geometry_msgs/Twist (what most controllers and teleop nodes publish).
    Twist,
    /// geometry_msgs/TwistStamped: in lockstep only a command stamped with the current frame's
    /// stamp answers it; others are ignored.
    TwistStamped,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// World file (YAML), e.g. worlds/eval/indoor_07.yaml.
    pub world: String,
    /// Start pose [x, y, yaw] in the world frame; empty: a free pose drawn from `seed`.
    pub start: Vec<f64>,
    pub seed: i64,
    pub mode: Mode,
    pub rate_factor: f64,
    pub control_period_s: f64,
    pub camera_rate_hz: f64,
    pub width: i64,
    pub height: i64,
    pub hfov_deg: f64,
    pub camera_height_m: f64,
    pub camera_pitch_deg: f64,
    pub noise_std: f64,
    pub blur: f64,
    pub exposure_jitter: f64,
    /// Randomise textures and lighting from `seed`.
    pub randomise: bool,
    pub robot_radius_m: f64,
    /// Odometry drift: relative error of distance and of heading change (std per run).
    pub odom_drift: f64,
    pub publish_depth: bool,
    /// Drive with the built-in expert to random goals (demos, recording logs through DDS);
    /// /cmd_vel is ignored while it is on.
    pub autopilot: bool,
    pub cmd_vel_type: CmdVelType,
    /// Realtime/fast: a /cmd_vel older than this (sim time) is replaced by a stop.
    pub cmd_timeout_s: f64,
    /// Lockstep: wait for an answer only after periods with a camera frame (`true`), so a
    /// planner that answers frames drives the loop.
    pub lockstep_on_frames: bool,
    /// Lockstep: give up waiting after this many wall seconds and advance with a stop (0: never).
    pub lockstep_timeout_s: f64,
    /// Lockstep: wait at most this long (wall) before the first frame for a /cmd_vel publisher
    /// and `wait_for_image_subscribers` camera subscribers.
    pub wait_for_controller_s: f64,
    /// Lockstep: how many matched subscribers camera/image_raw needs before the first frame (the
    /// depth node and the planner: 2; a recorder or topomap_node of the topic counts too), so
    /// that no node misses it while still loading its model.
    pub wait_for_image_subscribers: i64,
    /// Stop after this much sim time (0: run until shut down).
    pub duration_s: f64,
    /// [x, y] in the world (map) frame, or []: end the run once the robot's true pose has been
    /// within `end_goal_radius_m` of it for `end_settle_s` (an evaluation's goal).
    pub end_goal: Vec<f64>,
    pub end_goal_radius_m: f64,
    /// Also end `end_settle_s` after the stack declares the goal reached (`goal_reached` true).
    pub end_on_goal_reached: bool,
    pub end_settle_s: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            world: String::new(),
            start: Vec::new(),
            seed: 0,
            mode: Mode::Realtime,
            rate_factor: 1.0,
            control_period_s: 0.1,
            camera_rate_hz: 10.0,
            width: 160,
            height: 120,
            hfov_deg: 90.0,
            camera_height_m: 0.5,
            camera_pitch_deg: 0.0,
            noise_std: 0.0,
            blur: 0.0,
            exposure_jitter: 0.0,
            randomise: false,
            robot_radius_m: 0.2,
            odom_drift: 0.0,
            publish_depth: true,
            autopilot: false,
            cmd_vel_type: CmdVelType::Twist,
            cmd_timeout_s: 0.5,
            lockstep_on_frames: true,
            lockstep_timeout_s: 0.0,
            wait_for_controller_s: 30.0,
            wait_for_image_subscribers: 1,
            duration_s: 0.0,
            end_goal: Vec::new(),
            end_goal_radius_m: 0.5,
            end_on_goal_reached: false,
            end_settle_s: 1.0,
        }
    }
}

impl NodeParameters for SimParams {
    fn validate(&self) -> Result<(), ParamError> {
        require(!self.world.is_empty(), "world", &self.world, "is required (a world YAML file)")?;
        require(
            self.start.is_empty() || self.start.len() == 3,
            "start",
            format!("{:?}", self.start),
            "must be [x, y, yaw] or empty",
        )?;
        require(
            self.rate_factor > 0.0 && self.rate_factor <= 100.0,
            "rate_factor",
            self.rate_factor,
            "must be in (0, 100]",
        )?;
        require(
            (0.01..=1.0).contains(&self.control_period_s),
            "control_period_s",
            self.control_period_s,
            "must be in 0.01..1 s",
        )?;
        let per_frame = 1.0 / (self.camera_rate_hz * self.control_period_s);
        require(
            self.camera_rate_hz > 0.0 && (per_frame - per_frame.round()).abs() < 1e-6 && per_frame.round() >= 1.0,
            "camera_rate_hz",
            self.camera_rate_hz,
            "must make the camera period a whole number of control periods",
        )?;
        require_period("cmd_timeout_s", self.cmd_timeout_s)?;
        require(
            self.lockstep_timeout_s == 0.0 || (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&self.lockstep_timeout_s),
            "lockstep_timeout_s",
            self.lockstep_timeout_s,
            &format!("must be 0 (no lockstep) or from {MIN_PERIOD_S} s to {MAX_PERIOD_S} s"),
        )?;
        require_within("wait_for_controller_s", self.wait_for_controller_s, 0.0, MAX_PERIOD_S)?;
        require_within("duration_s", self.duration_s, 0.0, 1e7)?;
        require(
            self.end_goal.is_empty() || (self.end_goal.len() == 2 && self.end_goal.iter().all(|v| v.is_finite())),
            "end_goal",
            format!("{:?}", self.end_goal),
            "must be [] or [x, y]",
        )?;
        require(
            self.end_goal_radius_m > 0.0 && self.end_goal_radius_m.is_finite(),
            "end_goal_radius_m",
            self.end_goal_radius_m,
            "must be positive",
        )?;
        require_within("end_settle_s", self.end_settle_s, 0.0, MAX_PERIOD_S)?;
        require(
            self.wait_for_image_subscribers >= 0,
            "wait_for_image_subscribers",
            self.wait_for_image_subscribers,
            "must be >= 0",
        )?;
        require((0.0..=0.2).contains(&self.odom_drift), "odom_drift", self.odom_drift, "must be in 0..0.2")?;
        // The camera and robot keys one by one, against the simulator's own ranges, so a refusal
        // names the key; the combined rule (a pitch that, with the field of view, looks straight
        // down) is checked after.
        let size = |v: i64| u32::try_from(v).is_ok_and(|v| camera::SIZE_PX.contains(&v));
        let size_rule = format!("must be from {} to {} pixels", camera::SIZE_PX.start(), camera::SIZE_PX.end());
        require(size(self.width), "width", self.width, &size_rule)?;
        require(size(self.height), "height", self.height, &size_rule)?;
        require_in_sim_range("hfov_deg", self.hfov_deg, camera::HFOV_DEG)?;
        require_in_sim_range("camera_height_m", self.camera_height_m, camera::HEIGHT_M)?;
        require_within("camera_pitch_deg", self.camera_pitch_deg, -85.0, 85.0)?;
        require_in_sim_range("noise_std", self.noise_std, camera::NOISE_STD)?;
        require_in_sim_range("blur", self.blur, camera::BLUR)?;
        require_in_sim_range("exposure_jitter", self.exposure_jitter, camera::EXPOSURE_JITTER)?;
        require_in_sim_range("robot_radius_m", self.robot_radius_m, navid_sim::robot::CIRCLE_RADIUS_M)?;
        if let Err(e) = self.sim_config().validate() {
            return require(false, "camera_pitch_deg", self.camera_pitch_deg, &e);
        }
        Ok(())
    }
}

/// `value` within one of the simulator's f32 ranges, compared as the simulator will see it.
fn require_in_sim_range(key: &str, value: f64, range: RangeInclusive<f32>) -> Result<(), ParamError> {
    require(range.contains(&(value as f32)), key, value, &format!("must be from {} to {}", range.start(), range.end()))
}

impl SimParams {
    pub fn sim_config(&self) -> SimConfig {
        SimConfig {
            camera: CameraConfig {
                width: self.width.clamp(0, 1 << 16) as u32,
                height: self.height.clamp(0, 1 << 16) as u32,
                hfov_deg: self.hfov_deg as f32,
                height_m: self.camera_height_m as f32,
                pitch_deg: self.camera_pitch_deg as f32,
                noise_std: self.noise_std as f32,
                blur: self.blur as f32,
                exposure_jitter: self.exposure_jitter as f32,
                ..CameraConfig::default()
            },
            robot: RobotConfig {
                footprint: navid_sim::FootprintConfig::Circle { radius_m: self.robot_radius_m as f32 },
                odom_linear_scale_std: self.odom_drift,
                odom_angular_scale_std: self.odom_drift,
                ..RobotConfig::default()
            },
            randomisation: self.randomise.then(Randomisation::default),
        }
    }
}

/// What one control period publishes.
pub struct Outputs {
    pub clock: Clock,
    pub odom: Odometry,
    pub tf: TFMessage,
    pub pose: PoseStamped,
    pub collisions: UInt32,
    /// While the robot touches a solid, where (a bumper's contact point, `base_link`).
    pub bumper: Option<PointStamped>,
    /// Camera frame, its CameraInfo and ground-truth depth, on periods with a frame.
    pub camera: Option<(Image, CameraInfo, Option<Image>)>,
}

pub struct SimCore {
    sim: Simulator,
    end: RunEnd,
    started_ns: i64,
    /// Since when the true pose has been within the end goal's radius.
    goal_entered_ns: Option<i64>,
    /// When the stack first declared the goal reached.
    goal_declared_ns: Option<i64>,
    steps_per_period: u64,
    periods_per_frame: u64,
    periods: u64,
    command: (f64, f64),
    command_time_ns: i64,
    cmd_timeout_ns: i64,
    publish_depth: bool,
    camera: CameraConfig,
    start: Pose2,
    autopilot: Option<Autopilot>,
}

/// When a run is over (`duration_s`, `end_goal`, `end_on_goal_reached`).
struct RunEnd {
    duration_ns: Option<i64>,
    goal: Option<[f64; 2]>,
    radius_m: f64,
    on_declared: bool,
    settle_ns: i64,
}

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finished {
    /// `duration_s` of sim time passed.
    Duration,
    /// The true pose stayed within `end_goal_radius_m` of `end_goal` for `end_settle_s`.
    GoalReached,
    /// `end_settle_s` after the stack declared the goal reached.
    GoalDeclared,
}

impl Finished {
    pub fn describe(&self) -> &'static str {
        match self {
            Finished::Duration => "reached duration_s",
            Finished::GoalReached => "the robot reached end_goal",
            Finished::GoalDeclared => "the stack declared the goal reached",
        }
    }
}

/// The expert driving to one random goal after another.
struct Autopilot {
    world: WorldContext,
    config: EpisodeConfig,
    tracker: Option<Tracker>,
    rng: rand_chacha::ChaCha8Rng,
    goals: u32,
}

impl Autopilot {
    fn command(&mut self, pose: Pose2, in_contact: bool, t_s: f64, dt_s: f64) -> (f64, f64) {
        let done = self.tracker.as_ref().is_none_or(|t| t.reached(&pose));
        if done {
            self.tracker = (0..50)
                .find_map(|_| self.world.route_from([pose.x, pose.y], &self.config, &mut self.rng))
                .map(|(_, route)| {
                    self.goals += 1;
                    Tracker::new(route, TrackerConfig::default(), self.config.perturbations, self.goals as u64)
                });
        }
        match &mut self.tracker {
            Some(t) => t.command(&pose, in_contact, t_s, dt_s),
            None => (0.0, 0.0),
        }
    }
}

impl SimCore {
    pub fn new(params: &SimParams) -> Result<SimCore, String> {
        let world = World::load(&params.world).map_err(|e| format!("parameter 'world' = '{}': {e}", params.world))?;
        let config = params.sim_config();
        let episode = EpisodeConfig { sim: config, ..EpisodeConfig::default() };
        // The planning grid is built once, and only when a start must be drawn or the autopilot drives.
        let needs_grid = params.start.len() != 3 || params.autopilot;
        let ctx = needs_grid.then(|| WorldContext::new(&world, &episode));
        let start = match (params.start.as_slice(), &ctx) {
            ([x, y, yaw], _) => Pose2::new(*x, *y, *yaw),
            (_, ctx) => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed as u64);
                ctx.as_ref()
                    .and_then(|ctx| ctx.sample_task(&episode, &mut rng))
                    .map(|t| t.0)
                    .ok_or("no free start pose in this world")?
            }
        };
        let geometry = match &ctx {
            Some(ctx) => ctx.geometry.clone(),
            None => Arc::new(navid_sim::SceneGeometry::new(&world)),
        };
        let sim = Simulator::new(geometry, &config, start, params.seed as u64)?;
        let steps_per_period = (params.control_period_s / config.robot.step_s).round().max(1.0) as u64;
        let periods_per_frame = (1.0 / (params.camera_rate_hz * params.control_period_s)).round().max(1.0) as u64;
        let end = RunEnd {
            duration_ns: (params.duration_s > 0.0).then_some((params.duration_s * 1e9) as i64),
            goal: (params.end_goal.len() == 2).then(|| [params.end_goal[0], params.end_goal[1]]),
            radius_m: params.end_goal_radius_m,
            on_declared: params.end_on_goal_reached,
            settle_ns: (params.end_settle_s * 1e9) as i64,
        };
        let started_ns = sim.time_ns();
        Ok(SimCore {
            sim,
            end,
            started_ns,
            goal_entered_ns: None,
            goal_declared_ns: None,
            steps_per_period,
            periods_per_frame,
            periods: 0,
            command: (0.0, 0.0),
            command_time_ns: i64::MIN / 2,
            cmd_timeout_ns: (params.cmd_timeout_s * 1e9) as i64,
            publish_depth: params.publish_depth,
            camera: config.camera,
            start,
            autopilot: ctx.filter(|_| params.autopilot).map(|world| Autopilot {
                world,
                config: episode,
                tracker: None,
                rng: rand_chacha::ChaCha8Rng::seed_from_u64(params.seed as u64 ^ 0xA070),
                goals: 0,
            }),
        })
    }

    pub fn time_ns(&self) -> i64 {
        self.sim.time_ns()
    }

    /// The stack declared the goal reached (`goal_reached` true), now.
    pub fn goal_declared(&mut self) {
        self.goal_declared_ns.get_or_insert(self.sim.time_ns());
    }

    /// Whether the run is over, and why; checked before each control period.
    pub fn finished(&self) -> Option<Finished> {
        let now = self.sim.time_ns();
        let settled = |since: Option<i64>| since.is_some_and(|t| now - t >= self.end.settle_ns);
        if settled(self.goal_entered_ns) {
            Some(Finished::GoalReached)
        } else if self.end.on_declared && settled(self.goal_declared_ns) {
            Some(Finished::GoalDeclared)
        } else if self.end.duration_ns.is_some_and(|d| now - self.started_ns >= d) {
            Some(Finished::Duration)
        } else {
            None
        }
    }

    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    pub fn frame_due(&self) -> bool {
        self.periods.is_multiple_of(self.periods_per_frame)
    }

    /// The fixed transforms, for /tf_static: map -> odom (the start pose) and the camera's.
    pub fn static_transforms(&self) -> TFMessage {
        let stamp = self.sim.stamp();
        let mut transforms = vec![messages::map_to_odom(stamp, self.start)];
        transforms.extend(messages::camera_transforms(stamp, &self.camera));
        TFMessage { transforms }
    }

    /// The world's solids as markers in `map`, for /sim/world.
    pub fn world_markers(&self) -> navid_msgs::visualization_msgs::MarkerArray {
        messages::world_markers(self.sim.stamp(), &self.sim.geometry().world)
    }

    /// Messages describing the current state.
    pub fn outputs(&mut self) -> Outputs {
        let stamp = self.sim.stamp();
        let r = &self.sim.robot;
        let odom = messages::odometry(stamp, r.odom, r.v, r.w);
        let tf = TFMessage { transforms: vec![messages::odom_transform(stamp, r.odom)] };
        let pose = messages::ground_truth(stamp, r.pose);
        let collisions = UInt32 { data: r.collisions };
        let bumper = r.contact_point.map(|p| messages::bumper_contact(stamp, r.pose, p));
        let camera = self.frame_due().then(|| {
            let frame = self.sim.render();
            let info =
                navid_sim::camera_info(&self.sim.renderer().intrinsics(), Header::new(stamp, messages::OPTICAL_FRAME));
            let depth = self.publish_depth.then(|| messages::depth_image(stamp, &frame));
            (messages::rgb_image(stamp, &frame), info, depth)
        });
        Outputs { clock: Clock { clock: stamp }, odom, tf, pose, collisions, bumper, camera }
    }

    /// A velocity command (m/s, rad/s) received now.
    pub fn command(&mut self, v: f64, w: f64) {
        self.command = (v, w);
        self.command_time_ns = self.sim.time_ns();
    }

    /// Advance one control period under the latest command; a command older than the timeout
    /// is a stop (except in lockstep, where the caller decides what the command is).
    pub fn advance(&mut self, enforce_timeout: bool) {
        let stale = enforce_timeout && self.sim.time_ns() - self.command_time_ns > self.cmd_timeout_ns;
        let (v, w) = if let Some(a) = &mut self.autopilot {
            let r = &self.sim.robot;
            let dt = self.steps_per_period as f64 * self.sim.step_s();
            a.command(r.pose, r.in_contact, self.sim.steps() as f64 * self.sim.step_s(), dt)
        } else if stale {
            (0.0, 0.0)
        } else {
            self.command
        };
        self.sim.advance(self.steps_per_period, v, w);
        self.periods += 1;
        if let Some(g) = self.end.goal {
            // Inside the radius since when; leaving it resets, so a robot that drives through
            // the goal runs on.
            let p = self.sim.robot.pose;
            if (p.x - g[0]).hypot(p.y - g[1]) > self.end.radius_m {
                self.goal_entered_ns = None;
            } else if self.goal_entered_ns.is_none() {
                self.goal_entered_ns = Some(self.sim.time_ns());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SimParams {
        let world = concat!(env!("CARGO_MANIFEST_DIR"), "/../../worlds/eval/indoor_07.yaml");
        SimParams { world: world.into(), seed: 3, ..SimParams::default() }
    }

    #[test]
    fn frames_come_at_the_camera_rate_and_commands_move_the_robot() {
        let p = SimParams { camera_rate_hz: 5.0, ..params() };
        let mut core = SimCore::new(&p).unwrap();
        let start = core.simulator().robot.pose;
        let mut frames = 0;
        for _ in 0..10 {
            frames += core.outputs().camera.is_some() as u32;
            core.command(0.2, 0.0);
            core.advance(true);
        }
        assert_eq!(frames, 5);
        assert!(core.simulator().robot.pose.distance(&start) > 0.1);
        assert_eq!(core.time_ns(), 1_000_000_000 + 1_000_000_000);
    }

    #[test]
    fn the_autopilot_drives_to_goals_without_collisions() {
        let mut core = SimCore::new(&SimParams { autopilot: true, ..params() }).unwrap();
        let start = core.simulator().robot.pose;
        for _ in 0..300 {
            core.advance(true);
        }
        let r = &core.simulator().robot;
        assert!(r.pose.distance(&start) > 1.0, "30 s of driving moved the robot: {:?}", r.pose);
        assert_eq!(r.collisions, 0);
    }

    #[test]
    fn a_stale_command_stops_the_robot() {
        let mut core = SimCore::new(&params()).unwrap();
        core.command(0.3, 0.0);
        for _ in 0..20 {
            core.advance(true);
        }
        assert_eq!(core.simulator().robot.v, 0.0, "0.5 s timeout passed: stopped");
    }

    #[test]
    fn a_run_ends_once_the_robot_rests_at_its_goal_or_the_stack_declares_it() {
        let start = SimCore::new(&params()).unwrap().simulator().robot.pose;
        // A goal 0.4 m ahead with a 0.2 m radius; the run drives straight ahead at `v` for
        // `periods` control periods, then stands still.
        let ahead = vec![start.x + 0.4 * start.yaw.cos(), start.y + 0.4 * start.yaw.sin()];
        let run = |v: f64, periods: usize| {
            let p = SimParams { end_goal: ahead.clone(), end_goal_radius_m: 0.2, duration_s: 4.0, ..params() };
            let mut core = SimCore::new(&p).unwrap();
            for k in 0..100 {
                core.command(if k < periods { v } else { 0.0 }, 0.0);
                core.advance(false);
                if let Some(why) = core.finished() {
                    return (k, why);
                }
            }
            panic!("the run never ended");
        };
        // Slowly into the radius: it ends 1 s after entering, with the robot inside.
        let (k, why) = run(0.1, 100);
        assert_eq!(why, Finished::GoalReached);
        assert!((20..40).contains(&k), "ended at period {k}");
        // Through it at 0.5 m/s (0.8 s inside) and on: the run goes on to its duration.
        assert_eq!(run(0.5, 18).1, Finished::Duration);
        // A declared arrival ends it 1 s later (with end_on_goal_reached), else it runs on.
        let far = SimParams { duration_s: 2.0, end_on_goal_reached: true, ..params() };
        let mut core = SimCore::new(&far).unwrap();
        core.goal_declared();
        for _ in 0..9 {
            core.advance(false);
        }
        assert_eq!(core.finished(), None);
        core.advance(false);
        assert_eq!(core.finished(), Some(Finished::GoalDeclared));
        let mut core = SimCore::new(&SimParams { end_on_goal_reached: false, ..far }).unwrap();
        core.goal_declared();
        for _ in 0..20 {
            core.advance(false);
        }
        assert_eq!(core.finished(), Some(Finished::Duration));
    }

    #[test]
    fn bad_parameters_name_the_key() {
        let e = SimParams { camera_rate_hz: 3.0, ..params() }.validate().unwrap_err().to_string();
        assert!(e.contains("camera_rate_hz"), "{e}");
        let e = SimParams { world: String::new(), ..params() }.validate().unwrap_err().to_string();
        assert!(e.contains("world"), "{e}");
        let e = SimParams { wait_for_image_subscribers: -1, ..params() }.validate().unwrap_err().to_string();
        assert!(e.contains("wait_for_image_subscribers"), "{e}");
    }
}
