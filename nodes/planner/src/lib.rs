//! The logic of `planner_node`: parameters, the observation context at the model's training
//! rate, the robot pose from odometry, the cost grid, the goal (a point in any frame TF knows, or
//! a goal image), and one planning cycle per camera frame (navid_model::planner) turned into
//! `/plan` (nav_msgs/Path in base_link), `/plan/candidates` (visualization_msgs/MarkerArray) and
//! a per-cycle diagnostic. Every decision depends only on message contents and stamps, and a
//! frame waits until odometry (and, with `grid_sync: exact`, the cost grid) covers its stamp, so
//! a lockstep replay reproduces the plans byte for byte.

pub mod messages;

pub use messages::{candidate_markers, cycle_status, path_msg};
pub use navid_core::context_queue::{ContextError, ContextQueue};

use candle_core::Device;
use nalgebra::{Isometry2, Vector2};
use navid_core::compass::{compass_point, relative_yaw, CompassConfig};
use navid_core::grid_path::{plan_subgoal, GridPathConfig, GridSubgoal};
use navid_core::guidance::{CostWeights, GridInBase, GuidanceConfig};
use navid_core::map_turn::{turn_in_place_path, TurnAlignConfig, TurnAligner};
use navid_core::pose_track::PoseTrack;
use navid_core::route::{RouteConfig, RouteError, RouteFollower, RouteStatus};
use navid_core::scan::{ScanConfig, StartScan};
use navid_core::selection::{transform_path, SelectionConfig};
use navid_core::CostGrid;
use navid_model::planner::{CycleInputs, CycleOutput, GoalMode, PlanError, Planner, PlannerConfig, PointGoalInput};
use navid_model::preprocess::resize_rgb;
use navid_model::{load_policy, ModelConfig};
use navid_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::navid::CostGrid as CostGridMsg;
use navid_msgs::tf2_msgs::TFMessage;
use navid_msgs::visualization_msgs::MarkerArray;
use navid_ros::diagnostics::RejectionCounts;
use navid_ros::params::{require_frame, require_period, require_within};
use navid_ros::qos::SubscriptionQos;
use navid_ros::tf::{same_frame, TfTree};
use navid_ros::{require, ImageTransport, NodeParameters, ParamError, ReceivedImage};
use serde::{Deserialize, Serialize};

/// How the cost grid is matched to camera frames.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum GridSync {
    /// The newest grid no older than `max_grid_age_s` (on a robot: no waiting).
    #[default]
    Latest,
    /// A frame waits for the grid stamped at or after it (replays: the same grid every time).
    Exact,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerParams {
    /// A model directory (model.yaml + model.safetensors). Relative paths are tried from the
    /// working directory, then from $NAVID_HOME.
    pub model: String,
    pub mode: GoalMode,
    /// Point goals: `auto` gives the goal's base_link position to a model that takes point goals
    /// (model.yaml `point_goal`), `masked` hides it (guidance alone pulls toward the goal).
    pub point_goal_input: PointGoalInput,
    pub samples: usize,
    pub seed: u64,
    pub guidance: GuidanceConfig,
    pub costs: CostWeights,
    pub selection: SelectionConfig,
    pub publish_unguided: bool,
    /// Classifier-free guidance scale on the goal image (1: the network as trained).
    pub image_goal_cfg_scale: f64,
    /// The same on a point goal given to the network.
    pub point_goal_cfg_scale: f64,
    pub image_transport: ImageTransport,
    pub image_qos: SubscriptionQos,
    pub odom_frame: String,
    pub base_frame: String,
    /// Spacing of the context frames; 0: the model's training rate (model.yaml `frame_rate_hz`).
    pub context_rate_hz: f64,
    pub grid_sync: GridSync,
    /// `exact` (image goals): a frame also waits for a subgoal image stamped at or after it, as
    /// `topomap_node` with `publish_every_frame` sends; `latest`: the newest subgoal image.
    pub goal_image_sync: GridSync,
    /// With `grid_sync: latest`, a grid older than this (relative to the frame) is stale.
    pub max_grid_age_s: f64,
    /// A frame with no odometry within this after its stamp is planned with the newest pose
    /// once a newer frame arrives; beyond it the frame is dropped.
    pub pose_tolerance_s: f64,
    /// The previous path is forgotten (no consistency) when older than this.
    pub history_timeout_s: f64,
    /// Point goals closer than this count as reached (published on `goal_reached`).
    pub goal_tolerance_m: f64,
    /// A point goal given as a parameter, [x, y] in `point_goal_frame` ([]: wait for goal_pose).
    pub point_goal: Vec<f64>,
    /// The frame of `point_goal` and `route_points`: odom, base_link, or one /tf_static relates
    /// to odom (map).
    pub point_goal_frame: String,
    /// A route given as a parameter, [x0, y0, x1, y1, ...] in `point_goal_frame` ([]: none; a
    /// `nav_msgs/Path` on goal_path sets one too): point goals followed one after another.
    pub route_points: Vec<f64>,
    /// How a route's points advance (`route.*`).
    pub route: RouteConfig,
    /// Point goals: the goal cost pulls toward a carrot on a shortest path over the cost grid
    /// (`grid_path.*`; `grid_path.enabled:=false` is the paper's straight-line goal).
    pub grid_path: GridPathConfig,
    /// Image goals: turn in place toward the bearing topomap_node sends on topomap/turn_goal
    /// where the map turns in place, instead of following the policy (`turn_goal.*`). With
    /// `goal_image_sync: exact` a frame also waits for the turn goal stamped at or after it.
    pub turn_goal: TurnAlignConfig,
    /// Point goals: turn in place once before driving to a new goal (or route), toward the
    /// goal's side first, so that the cost map holds the walls around the robot before the
    /// grid path is chosen (`scan.*`).
    pub scan: ScanConfig,
    /// Image goals: a visual compass reads the turn from the current view to the subgoal
    /// image's, and the policy is given a point goal along that bearing (with the goal cost)
    /// instead of the image, while the reading is sharp (`compass.*`).
    pub compass: CompassConfig,
    /// Image goals: the map's poses that topomap_node sends on topomap/subgoal_path (where it
    /// localises by odometry) are followed as point goals, with the grid path and its final
    /// approach, instead of the image (the first one farther than `point_subgoal_lead_m`, else
    /// the last). With `goal_image_sync: exact` a frame also waits for the path stamped at or
    /// after it.
    pub point_subgoals: bool,
    pub point_subgoal_lead_m: f64,
    /// Drop a waiting camera frame when a newer one arrives.
    pub drop_frames: bool,
    pub diagnostics_period_s: f64,
}

impl Default for PlannerParams {
    fn default() -> Self {
        let planner = PlannerConfig::default();
        PlannerParams {
            model: "models/navid_default".into(),
            mode: GoalMode::ImageGoal,
            point_goal_input: planner.point_goal_input,
            samples: planner.samples,
            seed: planner.seed,
            guidance: planner.guidance,
            costs: planner.costs,
            selection: planner.selection,
            publish_unguided: planner.publish_unguided,
            image_goal_cfg_scale: planner.image_goal_cfg_scale,
            point_goal_cfg_scale: planner.point_goal_cfg_scale,
            image_transport: ImageTransport::Raw,
            image_qos: SubscriptionQos::SensorData,
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            context_rate_hz: 0.0,
            grid_sync: GridSync::Latest,
            goal_image_sync: GridSync::Latest,
            max_grid_age_s: 1.0,
            pose_tolerance_s: 0.1,
            history_timeout_s: 2.0,
            goal_tolerance_m: 0.3,
            point_goal: Vec::new(),
            point_goal_frame: "odom".into(),
            route_points: Vec::new(),
            route: RouteConfig::default(),
            grid_path: GridPathConfig::default(),
            turn_goal: TurnAlignConfig::default(),
            scan: ScanConfig::default(),
            compass: CompassConfig::default(),
            point_subgoals: true,
            point_subgoal_lead_m: 1.5,
            drop_frames: true,
            diagnostics_period_s: 1.0,
        }
    }
}

impl NodeParameters for PlannerParams {
    fn validate(&self) -> Result<(), ParamError> {
        require(!self.model.is_empty(), "model", &self.model, "is required (a policy model directory)")?;
        self.planner_config().validate()?;
        require(
            self.context_rate_hz == 0.0 || (0.01..=1000.0).contains(&self.context_rate_hz),
            "context_rate_hz",
            self.context_rate_hz,
            "must be from 0.01 Hz to 1000 Hz (or 0: the model's rate)",
        )?;
        require_within("max_grid_age_s", self.max_grid_age_s, 0.001, 3600.0)?;
        require_within("pose_tolerance_s", self.pose_tolerance_s, 0.0, 10.0)?;
        require_within("history_timeout_s", self.history_timeout_s, 0.001, 3600.0)?;
        require_within("goal_tolerance_m", self.goal_tolerance_m, 0.001, 100.0)?;
        require_within("point_subgoal_lead_m", self.point_subgoal_lead_m, 0.0, 100.0)?;
        require_period("diagnostics_period_s", self.diagnostics_period_s)?;
        require(
            self.point_goal.is_empty()
                || (self.point_goal.len() == 2 && self.point_goal.iter().all(|v| v.abs() <= MAX_GOAL_DISTANCE_M)),
            "point_goal",
            format!("{:?}", self.point_goal),
            &format!("must be [] or [x, y] within ±{MAX_GOAL_DISTANCE_M} m"),
        )?;
        require(
            self.route_points.len().is_multiple_of(2)
                && self.route_points.iter().all(|v| v.abs() <= MAX_GOAL_DISTANCE_M),
            "route_points",
            format!("{:?}", self.route_points),
            &format!("must be [] or [x0, y0, x1, y1, ...] within ±{MAX_GOAL_DISTANCE_M} m"),
        )?;
        self.grid_path.validate().map_err(|e| e.within("grid_path"))?;
        self.route.validate().map_err(|e| e.within("route"))?;
        self.turn_goal.validate().map_err(|e| e.within("turn_goal"))?;
        self.scan.validate().map_err(|e| e.within("scan"))?;
        self.compass.validate().map_err(|e| e.within("compass"))?;
        require_frame("odom_frame", &self.odom_frame)?;
        require_frame("base_frame", &self.base_frame)?;
        require_frame("point_goal_frame", &self.point_goal_frame)?;
        Ok(())
    }
}

/// How far a point goal or route point may be (a typo's 1e300 would overflow the grid search).
pub const MAX_GOAL_DISTANCE_M: f64 = 1e6;

impl PlannerParams {
    pub fn planner_config(&self) -> PlannerConfig {
        PlannerConfig {
            samples: self.samples,
            point_goal_input: self.point_goal_input,
            seed: self.seed,
            guidance: self.guidance.clone(),
            costs: self.costs.clone(),
            selection: self.selection.clone(),
            publish_unguided: self.publish_unguided,
            image_goal_cfg_scale: self.image_goal_cfg_scale,
            point_goal_cfg_scale: self.point_goal_cfg_scale,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PlannerNodeError {
    #[error("loading the model (parameter 'model' = '{path}'): {reason}")]
    Model { path: String, reason: String },
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Why planner_node refused a goal, a route, a turn goal or a subgoal path (the node logs it and
/// keeps what it had).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InputError {
    #[error("goal ({x}, {y}) is not finite")]
    GoalNotFinite { x: f64, y: f64 },
    #[error("a goal in {base_frame} needs odometry first")]
    NoOdometry { base_frame: String },
    #[error("no transform {odom_frame} → {frame} on /tf_static for the goal")]
    NoTransform { odom_frame: String, frame: String },
    #[error("route: {0}")]
    Route(#[from] RouteError),
    #[error("{what} in '{got}', not '{expected}'")]
    WrongFrame { what: &'static str, got: String, expected: String },
    #[error("turn goal bearing {bearing} at {stamp} is not finite")]
    TurnNotFinite { bearing: f64, stamp: f64 },
    #[error("subgoal path at {stamp}: a stamp or point that is not finite or beyond ±{MAX_GOAL_DISTANCE_M} m")]
    SubgoalOutOfRange { stamp: f64 },
}

/// `what` must be in `expected` (topomap_node's inputs come in one fixed frame each).
fn expect_frame(what: &'static str, got: &str, expected: &str) -> Result<(), InputError> {
    if same_frame(got, expected) {
        return Ok(());
    }
    let got = got.trim_start_matches('/').to_string();
    Err(InputError::WrongFrame { what, got, expected: expected.to_string() })
}

/// Why a camera frame produced no plan (logged at most once a second by the node).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Skip {
    #[error("camera frame: {0}")]
    Image(String),
    #[error("no odometry near the frame at {stamp:.3} s")]
    NoPose { stamp: f64 },
    #[error("no cost grid for the frame at {stamp:.3} s (grid_sync:=exact)")]
    WaitingForGrid { stamp: f64 },
    #[error("{0}")]
    Context(#[from] ContextError),
    #[error("no cost grid yet (guidance needs one; `guidance.enabled:=false` plans without)")]
    NoGrid,
    #[error("cost grid is {age_s:.2} s older than the frame (max_grid_age_s)")]
    StaleGrid { age_s: f64 },
    #[error("cost grid is in '{got}', not '{odom}'")]
    GridFrame { got: String, odom: String },
    #[error("no point goal yet (publish geometry_msgs/PoseStamped on goal_pose)")]
    NoGoal,
    #[error("no goal image yet (topomap/subgoal_image)")]
    NoGoalImage,
    #[error("planning: {0}")]
    Plan(String),
}

impl Skip {
    /// The short name /diagnostics counts this skip under (`frames_skipped.<reason>`).
    pub fn reason(&self) -> &'static str {
        match self {
            Skip::Image(_) => "image",
            Skip::NoPose { .. } => "no_pose",
            Skip::WaitingForGrid { .. } => "waiting_for_grid",
            Skip::Context(_) => "context",
            Skip::NoGrid => "no_grid",
            Skip::StaleGrid { .. } => "stale_grid",
            Skip::GridFrame { .. } => "grid_frame",
            Skip::NoGoal => "no_goal",
            Skip::NoGoalImage => "no_goal_image",
            Skip::Plan(_) => "plan",
        }
    }
}

/// Everything one cycle publishes.
pub struct PlanOutput {
    pub path: Path,
    /// The grid path behind the point goal's subgoal (odom), when one was planned.
    pub grid_path: Option<Path>,
    pub candidates: MarkerArray,
    pub cycle: DiagnosticStatus,
    pub cycle_output: CycleOutput,
}

/// What a camera frame led to: a plan, the point goal reached (with an empty "stop" path for
/// the frame, so a controller that answers plans keeps answering), or a reason for nothing.
/// A skipped frame keeps its stamp (nanoseconds), so the node can answer it on
/// /plan/diagnostics: a lockstep replayer then knows the frame is done.
pub enum FrameResult {
    Plan(Box<PlanOutput>),
    GoalReached { first: bool, stop_plan: Path },
    Skipped { stamp_ns: i64, why: Skip },
}

struct Frame {
    stamp: f64,
    stamp_ns: i64,
    rgb: Vec<u8>,
}

struct Chosen {
    stamp: f64,
    odom_from_base: Isometry2<f64>,
    path: Vec<[f64; 2]>,
}

#[derive(Default)]
struct Counters {
    frames: u64,
    plans: u64,
    /// Image-goal cycles planned with the compass's point goal.
    compass_used: u64,
    /// Image-goal cycles planned toward a point subgoal of the map.
    point_subgoal_used: u64,
    skipped: RejectionCounts,
}

/// Waypoint spacing of a final approach's path (the policy's paths are about this fine).
const FINAL_APPROACH_SPACING_M: f64 = 0.1;

/// Waypoints of a turn-in-place plan.
const TURN_PATH_POINTS: usize = 8;

/// Frames kept while waiting for odometry or the grid; beyond this the oldest is dropped.
pub const MAX_WAITING_FRAMES: usize = 8;

pub struct PlannerCore {
    params: PlannerParams,
    planner: Planner,
    context: ContextQueue,
    poses: PoseTrack,
    grid: Option<(f64, CostGrid)>,
    goal_in_odom: Option<[f64; 2]>,
    goal_reached: bool,
    /// Point goals along a route; the current one is `goal_in_odom`.
    route: Option<RouteFollower>,
    route_status: Option<RouteStatus>,
    /// The previous cycle's grid path (odom), which the next one keeps to where it can.
    grid_path: Option<Vec<[f64; 2]>>,
    /// The subgoal image and its stamp (s).
    goal_image: Option<Vec<u8>>,
    goal_image_stamp: f64,
    /// Turns toward topomap/turn_goal: the aligner, the newest request's stamp, the last
    /// bearing received, and a changed one not yet applied (stamp, bearing).
    turn: TurnAligner,
    turn_goal_stamp: f64,
    last_turn_bearing: Option<f64>,
    pending_turn: Option<(f64, f64)>,
    /// Point goals: the look around before driving to a new goal.
    scan: StartScan,
    /// topomap/subgoal_path: the map's poses ahead in odom (empty: follow the image), its stamp.
    point_subgoals: Vec<[f64; 2]>,
    point_subgoals_stamp: f64,
    tf: TfTree,
    previous: Option<Chosen>,
    waiting: Vec<Frame>,
    counters: Counters,
    last_skip: Option<String>,
    last_times: Option<navid_model::planner::StageTimes>,
}

impl PlannerCore {
    pub fn new(params: PlannerParams) -> Result<Self, PlannerNodeError> {
        let path = navid_ros::paths::resolve_data_path(&params.model);
        let (model, policy) = load_policy(&path, &Device::Cpu)
            .map_err(|e| PlannerNodeError::Model { path: path.display().to_string(), reason: e.to_string() })?;
        Self::with_model(params, model, policy)
    }

    pub fn with_model(
        params: PlannerParams,
        model: ModelConfig,
        policy: navid_model::Policy,
    ) -> Result<Self, PlannerNodeError> {
        let rate = if params.context_rate_hz > 0.0 { params.context_rate_hz } else { model.frame_rate_hz };
        let context = ContextQueue::new(model.context_size + 1, 1.0 / rate);
        let planner = Planner::new(model, policy, params.planner_config())?;
        let turn = TurnAligner::new(params.turn_goal.clone());
        let scan = StartScan::new(params.scan.clone());
        let mut core = PlannerCore {
            params,
            planner,
            context,
            poses: PoseTrack::new(Vec::new()),
            grid: None,
            goal_in_odom: None,
            goal_reached: false,
            route: None,
            route_status: None,
            grid_path: None,
            goal_image: None,
            goal_image_stamp: f64::NEG_INFINITY,
            turn,
            turn_goal_stamp: f64::NEG_INFINITY,
            last_turn_bearing: None,
            pending_turn: None,
            scan,
            point_subgoals: Vec::new(),
            point_subgoals_stamp: f64::NEG_INFINITY,
            tf: TfTree::default(),
            previous: None,
            waiting: Vec::new(),
            counters: Counters::default(),
            last_skip: None,
            last_times: None,
        };
        core.goal_from_params();
        core.route_from_params();
        Ok(core)
    }

    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    pub fn model(&self) -> &ModelConfig {
        &self.planner.model
    }

    fn resize(&self, image: &ReceivedImage) -> Result<Vec<u8>, Skip> {
        let rgb = image.pixels.to_rgb8().map_err(|e| Skip::Image(e.to_string()))?;
        let [w, h] = self.planner.model.image_size;
        resize_rgb(&rgb, image.pixels.width as usize, image.pixels.height as usize, w, h)
            .map_err(|e| Skip::Image(e.to_string()))
    }

    pub fn on_tf_static(&mut self, msg: &TFMessage) {
        self.tf.add(&msg.transforms);
        let _ = self.goal_from_params();
        let _ = self.route_from_params();
    }

    /// The `route_points` parameter as the route, once its frame can be resolved; `None` while
    /// it cannot (or when there is none, or one is set).
    pub fn route_from_params(&mut self) -> Option<usize> {
        if self.params.route_points.len() < 2 || self.route.is_some() || self.goal_reached {
            return None;
        }
        let frame = self.params.point_goal_frame.clone();
        let points: Vec<[f64; 2]> = self.params.route_points.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        self.set_route(&frame, navid_msgs::builtin_interfaces::Time::default(), &points).ok()
    }

    /// A route as a `nav_msgs/Path` (Nav2's waypoint follower's input) in any frame `on_goal` takes.
    pub fn on_goal_path(&mut self, path: &Path) -> Result<usize, InputError> {
        let points: Vec<[f64; 2]> = path.poses.iter().map(|p| [p.pose.position.x, p.pose.position.y]).collect();
        self.set_route(&path.header.frame_id, path.header.stamp, &points)
    }

    fn set_route(
        &mut self,
        frame: &str,
        stamp: navid_msgs::builtin_interfaces::Time,
        points: &[[f64; 2]],
    ) -> Result<usize, InputError> {
        let in_odom =
            points.iter().map(|p| self.to_odom(frame, stamp, p[0], p[1], 0.0)).collect::<Result<Vec<_>, _>>()?;
        let follower = RouteFollower::new(in_odom, self.params.route.clone())?;
        self.set_goal(follower.points()[0], Some(follower));
        Ok(points.len())
    }

    /// The `point_goal` parameter as the goal, once its frame can be resolved (at start for
    /// odom, after /tf_static for map); `None` while it cannot (or when there is none).
    pub fn goal_from_params(&mut self) -> Option<[f64; 2]> {
        if self.params.point_goal.len() != 2 || self.goal_in_odom.is_some() || self.goal_reached {
            return None;
        }
        let goal = PoseStamped {
            header: navid_msgs::std_msgs::Header::new(Default::default(), self.params.point_goal_frame.clone()),
            pose: navid_msgs::geometry_msgs::Pose::planar(self.params.point_goal[0], self.params.point_goal[1], 0.0),
        };
        self.on_goal(&goal).ok()
    }

    /// Odometry; returns the results of waiting frames it releases.
    pub fn on_odom(&mut self, odom: &Odometry) -> Vec<FrameResult> {
        let p = &odom.pose.pose;
        let (stamp, pose) = (odom.header.stamp.to_secs_f64(), [p.position.x, p.position.y, p.orientation.yaw()]);
        if [stamp, pose[0], pose[1], pose[2]].iter().all(|v| v.is_finite()) {
            self.poses.push(stamp, pose);
            self.poses.forget_before(stamp - 10.0);
        }
        self.release()
    }

    /// The cost grid (must be in the odom frame); returns the results of frames it releases.
    pub fn on_grid(&mut self, msg: &CostGridMsg) -> Result<Vec<FrameResult>, Skip> {
        if !same_frame(&msg.header.frame_id, &self.params.odom_frame) {
            return Err(Skip::GridFrame { got: msg.header.frame_id.clone(), odom: self.params.odom_frame.clone() });
        }
        let grid = navid_ros::cost_grid::cost_grid_from_msg(msg).map_err(|e| Skip::Plan(e.to_string()))?;
        self.grid = Some((msg.header.stamp.to_secs_f64(), grid));
        Ok(self.release())
    }

    /// A point goal in any frame: odom, base_link (at its stamp) or one /tf_static relates to odom.
    /// A point goal in any frame: odom, base_link (at its stamp) or one /tf_static relates to
    /// odom. It replaces a route.
    pub fn on_goal(&mut self, goal: &PoseStamped) -> Result<[f64; 2], InputError> {
        let p = &goal.pose.position;
        let in_odom = self.to_odom(&goal.header.frame_id, goal.header.stamp, p.x, p.y, p.z)?;
        self.set_goal(in_odom, None);
        Ok(in_odom)
    }

    /// A new goal (and the route it starts, if any): not reached, and no history to be
    /// consistent with.
    fn set_goal(&mut self, goal_in_odom: [f64; 2], route: Option<RouteFollower>) {
        self.goal_in_odom = Some(goal_in_odom);
        self.route = route;
        self.route_status = None;
        self.grid_path = None;
        self.goal_reached = false;
        self.previous = None;
        if self.params.mode == GoalMode::PointGoal {
            self.scan.arm();
        }
    }

    /// A point in `frame` (odom, base_link at `stamp`, or one /tf_static relates to odom) in odom.
    fn to_odom(
        &self,
        frame: &str,
        stamp: navid_msgs::builtin_interfaces::Time,
        x: f64,
        y: f64,
        z: f64,
    ) -> Result<[f64; 2], InputError> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(InputError::GoalNotFinite { x, y });
        }
        let frame = frame.trim_start_matches('/');
        if same_frame(frame, &self.params.odom_frame) {
            Ok([x, y])
        } else if same_frame(frame, &self.params.base_frame) {
            if self.poses.is_empty() {
                return Err(InputError::NoOdometry { base_frame: self.params.base_frame.clone() });
            }
            let p = self.odom_from_base(self.poses.at_clamped(stamp.to_secs_f64()));
            let q = p * nalgebra::Point2::new(x, y);
            Ok([q.x, q.y])
        } else {
            let t = self.tf.transform(&self.params.odom_frame, frame).ok_or_else(|| InputError::NoTransform {
                odom_frame: self.params.odom_frame.clone(),
                frame: frame.to_string(),
            })?;
            let q = t * nalgebra::Point3::new(x, y, z);
            Ok([q.x, q.y])
        }
    }

    /// A subgoal image; returns the results of frames it releases (`goal_image_sync: exact`).
    pub fn on_goal_image(&mut self, image: &ReceivedImage) -> Result<Vec<FrameResult>, Skip> {
        self.goal_image = Some(self.resize(image)?);
        self.goal_image_stamp = image.header.stamp.to_secs_f64();
        Ok(self.release())
    }

    /// topomap_node's turn goal: the bearing (rad, + left) of the route in base_link at its
    /// stamp, 0 where the map does not turn in place. A changed non-zero bearing is a new turn,
    /// applied to the first frame at or after its stamp; returns the results of frames it releases.
    pub fn on_turn_goal(&mut self, goal: &PoseStamped) -> Result<Vec<FrameResult>, InputError> {
        expect_frame("turn goal", &goal.header.frame_id, &self.params.base_frame)?;
        let (stamp, bearing) = (goal.header.stamp.to_secs_f64(), goal.pose.orientation.yaw());
        if !(stamp.is_finite() && bearing.is_finite()) {
            return Err(InputError::TurnNotFinite { bearing, stamp });
        }
        if self.last_turn_bearing != Some(bearing) {
            self.last_turn_bearing = Some(bearing);
            self.pending_turn = Some((stamp, bearing));
        }
        self.turn_goal_stamp = self.turn_goal_stamp.max(stamp);
        Ok(self.release())
    }

    /// topomap_node's point subgoals: the map's poses ahead in the odom frame, stamped like the
    /// frame they were localised on (empty: follow the image); returns the frames it releases.
    pub fn on_subgoal_path(&mut self, path: &Path) -> Result<Vec<FrameResult>, InputError> {
        expect_frame("subgoal path", &path.header.frame_id, &self.params.odom_frame)?;
        let stamp = path.header.stamp.to_secs_f64();
        let points: Vec<[f64; 2]> = path.poses.iter().map(|p| [p.pose.position.x, p.pose.position.y]).collect();
        if !stamp.is_finite() || points.iter().flatten().any(|v| !v.is_finite() || v.abs() > MAX_GOAL_DISTANCE_M) {
            return Err(InputError::SubgoalOutOfRange { stamp });
        }
        self.point_subgoals = points;
        self.point_subgoals_stamp = self.point_subgoals_stamp.max(stamp);
        Ok(self.release())
    }

    /// The point subgoal for a robot at `here` (odom), and whether it is the map's last.
    fn point_subgoal(&self, here: [f64; 2]) -> Option<([f64; 2], bool)> {
        if !self.params.point_subgoals || self.params.mode != GoalMode::ImageGoal {
            return None;
        }
        let lead = self.params.point_subgoal_lead_m;
        let last = self.point_subgoals.len().checked_sub(1)?;
        let i = self.point_subgoals.iter().position(|p| (p[0] - here[0]).hypot(p[1] - here[1]) > lead).unwrap_or(last);
        Some((self.point_subgoals[i], i == last))
    }

    /// Applies a pending turn goal stamped at or before `stamp`, with the robot's yaw then.
    fn apply_turn_goal(&mut self, stamp: f64) {
        match self.pending_turn {
            Some((at, bearing)) if at <= stamp + 1e-6 => {
                self.pending_turn = None;
                // 0 (the drive moved on) starts nothing and ends nothing: a localisation that
                // steps past the turning nodes before the robot has turned must not cut it short.
                if bearing != 0.0 {
                    let yaw_then = self.poses.at_clamped(at)[2];
                    self.turn.request(bearing, yaw_then, at);
                }
            }
            _ => {}
        }
    }

    /// Image goals with `compass.enabled`: the compass reading of the newest frame against the
    /// subgoal image (both at the model's size).
    fn compass_reading(&self, observations: &[&[u8]]) -> Option<navid_core::compass::CompassEstimate> {
        if self.params.mode != GoalMode::ImageGoal || !self.params.compass.enabled {
            return None;
        }
        let [w, h] = self.planner.model.image_size;
        relative_yaw(observations.last()?, self.goal_image.as_deref()?, w, h, &self.params.compass)
    }

    fn odom_from_base(&self, pose: [f64; 3]) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(pose[0], pose[1]), pose[2])
    }

    /// A camera frame: joins the context and is planned once its inputs cover its stamp.
    pub fn on_image(&mut self, image: &ReceivedImage) -> Vec<FrameResult> {
        self.counters.frames += 1;
        let stamp_ns = image.header.stamp.to_nanos();
        let rgb = match self.resize(image) {
            Ok(rgb) => rgb,
            Err(e) => return vec![self.skipped(stamp_ns, e)],
        };
        self.waiting.push(Frame { stamp: stamp_ns as f64 * 1e-9, stamp_ns, rgb });
        let mut out = Vec::new();
        if self.waiting.len() > MAX_WAITING_FRAMES {
            let old = self.waiting.remove(0);
            let why = if self.grid_covers(old.stamp) {
                Skip::NoPose { stamp: old.stamp }
            } else {
                Skip::WaitingForGrid { stamp: old.stamp }
            };
            out.push(self.skipped(old.stamp_ns, why));
        }
        out.extend(self.release());
        out
    }

    /// Plan every waiting frame whose inputs are complete, in stamp order. A frame still waiting
    /// for odometry when a newer one is ready is planned with the newest pose within
    /// `pose_tolerance_s`; with `grid_sync:=exact` a frame waits for its grid and for odometry
    /// at or after its stamp whatever comes after it (at most `MAX_WAITING_FRAMES` frames wait).
    fn release(&mut self) -> Vec<FrameResult> {
        let mut out = Vec::new();
        while let Some(frame) = self.waiting.first() {
            let covered_by_pose = self.poses.last_stamp().is_some_and(|t| t >= frame.stamp);
            if !self.grid_covers(frame.stamp)
                || !self.goal_image_covers(frame.stamp)
                || !self.turn_goal_covers(frame.stamp)
                || !self.point_subgoals_cover(frame.stamp)
            {
                break;
            }
            // `exact` waits for odometry too: which of two topics arrives first must not decide
            // the pose a frame is planned with.
            let exact = self.params.grid_sync == GridSync::Exact;
            if !covered_by_pose && (exact || self.waiting.len() == 1) {
                break;
            }
            let frame = self.waiting.remove(0);
            match self.pose_for(frame.stamp, covered_by_pose) {
                Ok(pose) => out.push(self.plan(frame, pose)),
                Err(e) => out.push(self.skipped(frame.stamp_ns, e)),
            }
        }
        out
    }

    /// Whether an input from topomap_node, last stamped `input_stamp`, is here for a frame at
    /// `stamp`: always, unless image goals with `goal_image_sync:=exact` and the input in use.
    fn topomap_input_covers(&self, in_use: bool, input_stamp: f64, stamp: f64) -> bool {
        !in_use
            || self.params.mode != GoalMode::ImageGoal
            || self.params.goal_image_sync == GridSync::Latest
            || input_stamp >= stamp
    }

    /// The subgoal image a frame needs.
    fn goal_image_covers(&self, stamp: f64) -> bool {
        self.topomap_input_covers(true, self.goal_image_stamp, stamp)
    }

    /// The turn goal a frame needs (with `turn_goal.enabled`).
    fn turn_goal_covers(&self, stamp: f64) -> bool {
        self.topomap_input_covers(self.params.turn_goal.enabled, self.turn_goal_stamp, stamp)
    }

    /// The point subgoals a frame needs (with `point_subgoals`).
    fn point_subgoals_cover(&self, stamp: f64) -> bool {
        self.topomap_input_covers(self.params.point_subgoals, self.point_subgoals_stamp, stamp)
    }

    /// Whether the grid a frame needs is here (always, unless `grid_sync:=exact` with guidance).
    fn grid_covers(&self, stamp: f64) -> bool {
        self.params.grid_sync == GridSync::Latest
            || !self.needs_grid()
            || self.grid.as_ref().is_some_and(|(t, _)| *t >= stamp)
    }

    fn pose_for(&self, stamp: f64, covered: bool) -> Result<[f64; 3], Skip> {
        if covered {
            return self.poses.at(stamp).ok_or(Skip::NoPose { stamp });
        }
        match self.poses.last_stamp() {
            Some(last) if stamp - last <= self.params.pose_tolerance_s => Ok(self.poses.at_clamped(stamp)),
            _ => Err(Skip::NoPose { stamp }),
        }
    }

    fn needs_grid(&self) -> bool {
        self.params.guidance.enabled
    }

    fn skipped(&mut self, stamp_ns: i64, why: Skip) -> FrameResult {
        self.counters.skipped.add(why.reason());
        self.last_skip = Some(why.to_string());
        FrameResult::Skipped { stamp_ns, why }
    }

    fn plan(&mut self, frame: Frame, pose: [f64; 3]) -> FrameResult {
        let (stamp, stamp_ns) = (frame.stamp, frame.stamp_ns);
        self.context.push(stamp, frame.rgb);
        let observations: Vec<Vec<u8>> = match self.context.frames() {
            Ok(f) => f.into_iter().map(<[u8]>::to_vec).collect(),
            Err(e) => return self.skipped(stamp_ns, e.into()),
        };
        let observations: Vec<&[u8]> = observations.iter().map(Vec::as_slice).collect();
        let odom_from_base = self.odom_from_base(pose);
        let grid_usable = match &self.grid {
            Some((t, _)) => self.params.grid_sync == GridSync::Exact || stamp - t <= self.params.max_grid_age_s,
            None => false,
        };
        if !grid_usable && self.needs_grid() {
            let why = match &self.grid {
                Some((t, _)) => Skip::StaleGrid { age_s: stamp - t },
                None => Skip::NoGrid,
            };
            return self.skipped(stamp_ns, why);
        }
        if let Some(route) = &mut self.route {
            let here = odom_from_base.translation;
            let status = route.update([here.x, here.y], stamp);
            self.goal_in_odom = Some(status.subgoal);
            self.route_status = Some(status);
        }
        let here = [odom_from_base.translation.x, odom_from_base.translation.y];
        let map_point = self.point_subgoal(here);
        let on_last_point = match map_point {
            Some((_, last)) => last,
            None => self.route.as_ref().is_none_or(RouteFollower::on_last),
        };
        let base_from_odom = odom_from_base.inverse();
        let to_base = |p: [f64; 2]| {
            let q = base_from_odom * nalgebra::Point2::new(p[0], p[1]);
            [q.x, q.y]
        };
        let goal_in_base = self.goal_in_odom.map(to_base);
        match self.params.mode {
            GoalMode::PointGoal => match goal_in_base {
                None => return self.skipped(stamp_ns, Skip::NoGoal),
                Some(g) if self.goal_reached || (on_last_point && g[0].hypot(g[1]) < self.params.goal_tolerance_m) => {
                    let first = !self.goal_reached;
                    self.goal_reached = true;
                    self.scan.cancel();
                    let header = navid_msgs::std_msgs::Header::new(
                        navid_msgs::builtin_interfaces::Time::from_nanos(frame.stamp_ns),
                        self.params.base_frame.clone(),
                    );
                    return FrameResult::GoalReached { first, stop_plan: Path { header, poses: Vec::new() } };
                }
                Some(_) => {}
            },
            GoalMode::ImageGoal if self.goal_image.is_none() => return self.skipped(stamp_ns, Skip::NoGoalImage),
            _ => {}
        }
        let turning = match self.params.mode {
            GoalMode::ImageGoal => {
                self.apply_turn_goal(stamp);
                self.turn.remaining(pose[2], stamp)
            }
            GoalMode::PointGoal => {
                let bearing = goal_in_base.map_or(f64::NAN, |g| g[1].atan2(g[0]));
                self.scan.remaining(pose[2], stamp, bearing)
            }
            GoalMode::Explore => None,
        };
        let grid = match (&self.grid, grid_usable) {
            (Some((_, g)), true) => Some(GridInBase { grid: g, grid_from_base: odom_from_base }),
            _ => None,
        };
        let point_target = match self.params.mode {
            GoalMode::PointGoal => self.goal_in_odom,
            GoalMode::ImageGoal => map_point.map(|(p, _)| p),
            GoalMode::Explore => None,
        };
        let grid_subgoal = match (&grid, point_target) {
            (Some(g), Some(goal)) if self.params.grid_path.enabled => {
                let here = odom_from_base.translation;
                plan_subgoal(g.grid, [here.x, here.y], goal, self.grid_path.as_deref(), &self.params.grid_path)
            }
            _ => None,
        };
        self.grid_path = grid_subgoal.as_ref().map(|s| s.path.clone());
        let goal_in_base =
            grid_subgoal.as_ref().map(|s| to_base(s.subgoal)).or(point_target.map(to_base)).or(goal_in_base);
        let previous = self
            .previous
            .as_ref()
            .filter(|p| stamp - p.stamp <= self.params.history_timeout_s && stamp >= p.stamp)
            .map(|p| transform_path(&p.path, &(base_from_odom * p.odom_from_base)));
        // A point subgoal of the map replaces the compass and the image.
        let compass = if map_point.is_some() { None } else { self.compass_reading(&observations) };
        let compass_goal =
            compass.filter(|c| c.usable(&self.params.compass)).map(|c| compass_point(&c, &self.params.compass));
        let (mode, goal_in_base) = match (compass_goal, map_point) {
            (Some(point), _) => (GoalMode::PointGoal, Some(point)),
            (None, Some(_)) => (GoalMode::PointGoal, goal_in_base),
            (None, None) => (self.params.mode, goal_in_base),
        };
        let inputs = CycleInputs {
            observations: &observations,
            mode,
            goal_image: self.goal_image.as_deref(),
            goal_in_base,
            grid,
            previous: previous.as_deref(),
            stamp_ns: frame.stamp_ns,
        };
        let cycle = match self.planner.plan(&inputs) {
            Ok(c) => c,
            Err(e) => {
                let why = Skip::Plan(e.to_string());
                return self.skipped(stamp_ns, why);
            }
        };
        let header = navid_msgs::std_msgs::Header::new(
            navid_msgs::builtin_interfaces::Time::from_nanos(frame.stamp_ns),
            self.params.base_frame.clone(),
        );
        // Near the final goal, along a free grid path: that path, not the policy's (which
        // overshoots a goal nearer than its own length).
        let approach = match (&grid_subgoal, on_last_point) {
            (Some(s), true) => s
                .final_approach(&self.params.grid_path, FINAL_APPROACH_SPACING_M)
                .map(|p| transform_path(&p, &base_from_odom)),
            _ => None,
        };
        let turn_path = turning.map(|left| turn_in_place_path(left, TURN_PATH_POINTS, FINAL_APPROACH_SPACING_M));
        let chosen = turn_path.clone().or_else(|| approach.clone()).unwrap_or_else(|| cycle.selection.path.clone());
        // A turn's sideways path is no history for the policy's paths to be consistent with.
        self.previous = turn_path.is_none().then(|| Chosen { stamp, odom_from_base, path: chosen.clone() });
        self.counters.plans += 1;
        self.last_skip = None;
        self.last_times = Some(cycle.times);
        let mut status = cycle_status(&cycle, self.params.mode, &header);
        if let Some(r) = &self.route_status {
            messages::add_route_status(&mut status, r);
        }
        if let Some(s) = &grid_subgoal {
            messages::add_grid_path_status(&mut status, s, approach.is_some());
        }
        if let Some(left) = turning {
            let key =
                if self.params.mode == GoalMode::PointGoal { "scan_remaining_rad" } else { "turn_goal_remaining_rad" };
            status.values.push(KeyValue::new(key, format!("{left:.3}")));
        }
        if let Some((p, last)) = map_point {
            self.counters.point_subgoal_used += 1;
            status.values.push(KeyValue::new("point_subgoal", format!("[{:.3}, {:.3}]", p[0], p[1])));
            status.values.push(KeyValue::new("point_subgoal_last", last));
        }
        if let Some(c) = compass {
            self.counters.compass_used += u64::from(compass_goal.is_some());
            status.values.push(KeyValue::new("compass_yaw_rad", format!("{:.3}", c.yaw_rad)));
            status.values.push(KeyValue::new("compass_match_ratio", format!("{:.3}", c.match_ratio)));
            status.values.push(KeyValue::new("compass_used", compass_goal.is_some()));
        }
        let odom_header = navid_msgs::std_msgs::Header::new(header.stamp, self.params.odom_frame.clone());
        FrameResult::Plan(Box::new(PlanOutput {
            path: path_msg(&chosen, header.clone()),
            grid_path: grid_subgoal.as_ref().map(|s: &GridSubgoal| path_msg(&s.path, odom_header)),
            candidates: candidate_markers(&cycle, header.clone()),
            cycle: status,
            cycle_output: cycle,
        }))
    }

    pub fn status(&self, node_name: &str, dropped: u64) -> DiagnosticStatus {
        let c = &self.counters;
        let mut values = vec![
            KeyValue::new("mode", format!("{:?}", self.params.mode)),
            KeyValue::new("frames", c.frames),
            KeyValue::new("plans", c.plans),
            KeyValue::new("frames_skipped", c.skipped.total()),
            KeyValue::new("frames_dropped", dropped),
            KeyValue::new("goal_reached", self.goal_reached),
            KeyValue::new("turn_goals", self.turn.counts().0),
            KeyValue::new("turn_goals_given_up", self.turn.counts().1),
            KeyValue::new("scans", self.scan.counts().0),
            KeyValue::new("scans_given_up", self.scan.counts().1),
            KeyValue::new("compass_cycles", c.compass_used),
            KeyValue::new("point_subgoal_cycles", c.point_subgoal_used),
        ];
        values.extend(c.skipped.key_values("frames_skipped"));
        if let Some(t) = &self.last_times {
            values.push(KeyValue::new("last_encode_ms", format!("{:.1}", t.encode_ms)));
            values.push(KeyValue::new("last_sampling_ms", format!("{:.1}", t.sampling_ms)));
        }
        let (level, message) = match (&self.last_skip, c.plans) {
            (Some(why), _) => (DiagnosticStatus::WARN, why.clone()),
            (None, 0) => (DiagnosticStatus::WARN, "no plan yet".to_string()),
            (None, n) => (DiagnosticStatus::OK, format!("{n} plans")),
        };
        DiagnosticStatus { level, name: format!("{node_name}: planner"), message, hardware_id: String::new(), values }
    }
}
