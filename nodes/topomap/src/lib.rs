//! The logic of `topomap_node`: a topological map (a route of goal images, see [`map`]), the
//! observation context at the model's training rate, and per camera frame the policy's distance
//! head on the nodes near the last closest one (navid_core's `Localiser`), giving the subgoal
//! image for the planner, the closest node and whether the goal node is reached. Where the map
//! records a turn in place at the closest node (navid_core's `map_turn`), also the bearing of
//! the route ahead for the planner (`topomap/turn_goal`).

pub mod map;
pub mod pose_sync;

use std::collections::VecDeque;
use std::path::PathBuf;

use candle_core::Device;
use navid_core::context_queue::{ContextError, ContextQueue};
pub use navid_core::map_turn::{map_turn_at, MapTurnConfig};
use navid_core::odometry_localiser::OdometryLocaliser;
pub use navid_core::odometry_localiser::{OdometryLocaliserConfig, PointSubgoals};
use navid_core::topomap::{Localisation, Localiser, LocaliserConfig, OracleLocaliser};
use navid_model::load_policy;
use navid_model::planner::{Planner, PlannerConfig};
use navid_model::preprocess::resize_rgb;
use navid_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::Header;
use navid_ros::diagnostics::RejectionCounts;
use navid_ros::params::{require_frame, require_period};
use navid_ros::qos::SubscriptionQos;
use navid_ros::{require, ImageTransport, NodeParameters, ParamError, ReceivedImage};
use serde::{Deserialize, Serialize};

pub use map::{NodeImage, TopoMap, TopoNode};
use pose_sync::{StampedPoses, MAX_WAITING_FRAMES};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TopomapParams {
    /// The map folder (topomap.yaml + images), from `navid topomap build`.
    pub topomap: String,
    /// The policy whose distance head localises (models/navid_default).
    pub model: String,
    pub start_node: i64,
    /// -1: the last node.
    pub goal_node: i64,
    pub radius: usize,
    pub close_threshold: f64,
    pub smoothing: f64,
    pub backward_confirm: usize,
    pub arrival_frames: usize,
    pub arrival_threshold: f64,
    pub lost_distance: f64,
    pub lost_frames: usize,
    pub context_rate_hz: f64,
    pub image_transport: ImageTransport,
    pub image_qos: SubscriptionQos,
    /// Publish the subgoal image for every localised frame, stamped like the frame (for a
    /// planner with `goal_image_sync: exact`), not only when it changes.
    pub publish_every_frame: bool,
    /// Drop frames that arrive while one is being localised (off: localise every frame, as a
    /// lockstep run needs).
    pub drop_frames: bool,
    pub diagnostics_period_s: f64,
    /// What picks the closest node: the policy's distance head; the robot's odometry against the
    /// nodes' odometry poses, the distance head as a check (`odometry.*`); or (an evaluation
    /// oracle) the simulator's true pose on sim/pose against the map poses of topomap.yaml.
    pub subgoal_source: SubgoalSource,
    /// With `subgoal_source: odometry`: its window, arrival and relocalisation rules.
    pub odometry: OdometryLocaliserConfig,
    /// Publish `topomap/turn_goal` where the map turns in place at the closest node (needs the
    /// nodes' odometry poses, which `navid topomap build` stores from a log with odometry).
    pub turn_goals: bool,
    /// What counts as a turn in place (`turn_goal.*`).
    pub turn_goal: MapTurnConfig,
    /// The frame of `topomap/turn_goal` (the robot's, at the camera frame's stamp).
    pub base_frame: String,
    /// The frame of `topomap/subgoal_path` (the robot's odometry frame).
    pub odom_frame: String,
}

/// See [`TopomapParams::subgoal_source`].
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum SubgoalSource {
    /// NoMaD's: the policy's distance head on the window's nodes.
    DistanceHead,
    /// The node nearest the robot's odometry pose (on `odom`, anchored at `start_node` on the
    /// first frame), the subgoal the next one (with the goal's final approach, 35 of 48 quick
    /// image runs reached against 15 with the distance head: README, Evaluation).
    #[default]
    Odometry,
    /// The node nearest the true pose, the subgoal the next one (`navid eval --oracle-localisation`).
    TruePose,
}

impl Default for TopomapParams {
    fn default() -> Self {
        let l = LocaliserConfig::default();
        TopomapParams {
            topomap: String::new(),
            model: "models/navid_default".into(),
            start_node: 0,
            goal_node: -1,
            radius: l.radius,
            close_threshold: l.close_threshold,
            smoothing: l.smoothing,
            backward_confirm: l.backward_confirm,
            arrival_frames: l.arrival_frames,
            arrival_threshold: l.arrival_threshold,
            lost_distance: l.lost_distance,
            lost_frames: l.lost_frames,
            context_rate_hz: 0.0,
            image_transport: ImageTransport::Raw,
            image_qos: SubscriptionQos::SensorData,
            publish_every_frame: false,
            drop_frames: true,
            diagnostics_period_s: 1.0,
            subgoal_source: SubgoalSource::default(),
            odometry: OdometryLocaliserConfig::default(),
            turn_goals: true,
            turn_goal: MapTurnConfig::default(),
            base_frame: "base_link".into(),
            odom_frame: "odom".into(),
        }
    }
}

impl TopomapParams {
    pub fn localiser(&self) -> LocaliserConfig {
        LocaliserConfig {
            radius: self.radius,
            close_threshold: self.close_threshold,
            smoothing: self.smoothing,
            backward_confirm: self.backward_confirm,
            arrival_frames: self.arrival_frames,
            arrival_threshold: self.arrival_threshold,
            lost_distance: self.lost_distance,
            lost_frames: self.lost_frames,
        }
    }
}

impl NodeParameters for TopomapParams {
    /// NoMaD's arrival rule is `arrival_threshold: .inf` (any distance).
    const INFINITE_ALLOWED: &'static [&'static str] = &["arrival_threshold"];

    fn validate(&self) -> Result<(), ParamError> {
        require(
            !self.topomap.is_empty(),
            "topomap",
            &self.topomap,
            "is required (a folder from `navid topomap build`)",
        )?;
        require(self.start_node >= 0, "start_node", self.start_node, "must be a node index")?;
        require(self.goal_node >= -1, "goal_node", self.goal_node, "must be a node index or -1 (the last)")?;
        self.localiser().validate()?;
        require(
            self.context_rate_hz == 0.0 || (0.01..=1000.0).contains(&self.context_rate_hz),
            "context_rate_hz",
            self.context_rate_hz,
            "must be from 0.01 Hz to 1000 Hz (or 0: the model's rate)",
        )?;
        require_period("diagnostics_period_s", self.diagnostics_period_s)?;
        self.turn_goal.validate().map_err(|e| e.within("turn_goal"))?;
        self.odometry.validate().map_err(|e| e.within("odometry"))?;
        require_frame("base_frame", &self.base_frame)?;
        require_frame("odom_frame", &self.odom_frame)?;
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TopomapNodeError {
    #[error("loading the map (parameter 'topomap' = '{path}'): {source}")]
    Map { path: String, source: map::TopoMapError },
    #[error("loading the model (parameter 'model' = '{path}'): {reason}")]
    Model { path: String, reason: String },
    #[error("parameter '{key}' = '{value}': beyond the map's {nodes} nodes")]
    Node { key: &'static str, value: i64, nodes: usize },
    #[error("node image {index}: {reason}")]
    Image { index: usize, reason: String },
    #[error("subgoal_source true_pose needs every node's map pose; node {0} has none (a map built from a simulator log has them)")]
    NoMapPose(usize),
    #[error("subgoal_source odometry (the default) needs every node's odometry pose; some node has none (build the map from a log with /odom, or set subgoal_source: distance_head)")]
    NoOdometryPose,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Skip {
    #[error("camera frame: {0}")]
    Image(String),
    #[error("{0}")]
    Context(#[from] ContextError),
    #[error("distance head: {0}")]
    Model(String),
    #[error("no true pose on sim/pose yet (subgoal_source: true_pose)")]
    NoTruePose,
    #[error("no odometry on odom yet (subgoal_source: odometry)")]
    NoOdometry,
}

impl Skip {
    /// The short name /diagnostics counts this skip under (`frames_skipped.<reason>`).
    pub fn reason(&self) -> &'static str {
        match self {
            Skip::Image(_) => "image",
            Skip::Context(_) => "context",
            Skip::Model(_) => "distance_head",
            Skip::NoTruePose => "no_true_pose",
            Skip::NoOdometry => "no_odometry",
        }
    }
}

/// One frame's localisation, with what to publish.
pub struct TopomapOutput {
    /// The camera frame's stamp (nanoseconds); every message below carries it.
    pub stamp_ns: i64,
    pub localisation: Localisation,
    /// The subgoal image when the subgoal changed (and on the first frame).
    pub subgoal_image: Option<Image>,
    /// True on the frame the goal node is first reached.
    pub goal_just_reached: bool,
    /// The bearing of the route ahead where the map turns in place at the closest node (the
    /// orientation, in `base_frame` at the frame's stamp; 0 where it does not): when it changed,
    /// and with `publish_every_frame` on every frame, so a planner can wait for it by stamp.
    pub turn_goal: Option<PoseStamped>,
    /// The map's poses ahead as point goals for the planner (`subgoal_source: odometry` with
    /// `odometry.point_subgoals`), in `odom_frame` at the frame's stamp; empty: follow the
    /// image. Sent when it changes, and with `publish_every_frame` on every frame.
    pub subgoal_path: Option<Path>,
    pub distances: Vec<(usize, f64)>,
}

pub struct TopomapCore {
    params: TopomapParams,
    planner: Planner,
    context: ContextQueue,
    localiser: Localiser,
    /// With `subgoal_source: true_pose`, the oracle in place of `localiser`.
    oracle: Option<OracleLocaliser>,
    /// With `subgoal_source: odometry`, the odometry localiser in place of `localiser`.
    by_odometry: Option<OdometryLocaliser>,
    /// The poses the source reads (the true pose or odometry), and the frames waiting for a pose
    /// at their stamp; frames localised with a later pose because too many waited.
    poses: StampedPoses,
    waiting: VecDeque<ReceivedImage>,
    late_pose_frames: u64,
    /// Node images at the model's input size, and at full size (published).
    small: Vec<Vec<u8>>,
    full: Vec<NodeImage>,
    last_subgoal: Option<usize>,
    /// The nodes' poses that turn goals come from (odometry, else map); None: no turn goals.
    turn_poses: Option<Vec<[f64; 3]>>,
    last_bearing: Option<f64>,
    turn_goals_sent: u64,
    /// The last points sent on subgoal_path, and how many frames had some.
    last_points: Option<Vec<[f64; 2]>>,
    point_subgoal_frames: u64,
    /// Frames on which the robot was off the route and led back (`odometry.rejoin_off_route_m`).
    rejoin_frames: u64,
    goal: usize,
    reached: bool,
    frames: u64,
    skipped: RejectionCounts,
    last_skip: Option<String>,
    last: Option<Localisation>,
}

impl TopomapCore {
    pub fn new(params: TopomapParams) -> Result<Self, TopomapNodeError> {
        let dir = navid_ros::paths::resolve_data_path(&params.topomap);
        let (map, images) =
            TopoMap::load(&dir).map_err(|source| TopomapNodeError::Map { path: params.topomap.clone(), source })?;
        let path: PathBuf = navid_ros::paths::resolve_data_path(&params.model);
        let (model, policy) = load_policy(&path, &Device::Cpu)
            .map_err(|e| TopomapNodeError::Model { path: path.display().to_string(), reason: e.to_string() })?;
        let n = map.nodes.len();
        let goal = if params.goal_node < 0 { n - 1 } else { params.goal_node as usize };
        if goal >= n {
            return Err(TopomapNodeError::Node { key: "goal_node", value: params.goal_node, nodes: n });
        }
        if params.start_node as usize >= n {
            return Err(TopomapNodeError::Node { key: "start_node", value: params.start_node, nodes: n });
        }
        let [w, h] = model.image_size;
        let small = images
            .iter()
            .enumerate()
            .map(|(index, img)| {
                resize_rgb(&img.rgb, img.width as usize, img.height as usize, w, h)
                    .map_err(|e| TopomapNodeError::Image { index, reason: e.to_string() })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rate = if params.context_rate_hz > 0.0 { params.context_rate_hz } else { model.frame_rate_hz };
        let context = ContextQueue::new(model.context_size + 1, 1.0 / rate);
        let planner = Planner::new(model, policy, PlannerConfig::default())
            .map_err(|e| TopomapNodeError::Model { path: path.display().to_string(), reason: e.to_string() })?;
        let localiser = Localiser::new(params.localiser(), params.start_node as usize, goal);
        let turn_poses = params.turn_goals.then(|| map.turn_poses()).flatten();
        if params.turn_goals && turn_poses.is_none() {
            tracing::warn!("no turn goals: some node of the map has neither an odometry nor a map pose");
        }
        let oracle = match params.subgoal_source {
            SubgoalSource::TruePose => {
                let poses = map.map_poses().map_err(TopomapNodeError::NoMapPose)?;
                Some(OracleLocaliser::new(poses, goal))
            }
            _ => None,
        };
        let by_odometry = match params.subgoal_source {
            SubgoalSource::Odometry => {
                let poses = map.odom_poses().ok_or(TopomapNodeError::NoOdometryPose)?;
                Some(OdometryLocaliser::new(params.odometry.clone(), poses, params.start_node as usize, goal))
            }
            _ => None,
        };
        Ok(TopomapCore {
            params,
            planner,
            context,
            localiser,
            oracle,
            by_odometry,
            poses: StampedPoses::default(),
            waiting: VecDeque::new(),
            late_pose_frames: 0,
            small,
            full: images,
            last_subgoal: None,
            turn_poses,
            last_bearing: None,
            turn_goals_sent: 0,
            last_points: None,
            point_subgoal_frames: 0,
            rejoin_frames: 0,
            goal,
            reached: false,
            frames: 0,
            skipped: RejectionCounts::default(),
            last_skip: None,
            last: None,
        })
    }

    pub fn params(&self) -> &TopomapParams {
        &self.params
    }

    pub fn nodes(&self) -> usize {
        self.small.len()
    }

    /// The simulator's true pose (map frame); only `subgoal_source: true_pose` reads it. Returns
    /// the frames it lets through (see [`TopomapCore::on_image`]).
    pub fn on_true_pose(&mut self, pose: &PoseStamped) -> Vec<Result<TopomapOutput, Skip>> {
        if !self.needs_true_pose() {
            return Vec::new();
        }
        let (p, yaw) = (&pose.pose.position, pose.pose.orientation.yaw());
        self.poses.push(pose.header.stamp.to_secs_f64(), [p.x, p.y, yaw]);
        self.release()
    }

    pub fn needs_true_pose(&self) -> bool {
        self.oracle.is_some()
    }

    /// The robot's odometry (odom frame); only `subgoal_source: odometry` reads it. Returns the
    /// frames it lets through (see [`TopomapCore::on_image`]).
    pub fn on_odom(&mut self, odom: &Odometry) -> Vec<Result<TopomapOutput, Skip>> {
        if !self.needs_odometry() {
            return Vec::new();
        }
        let (p, yaw) = (&odom.pose.pose.position, odom.pose.pose.orientation.yaw());
        self.poses.push(odom.header.stamp.to_secs_f64(), [p.x, p.y, yaw]);
        self.release()
    }

    pub fn needs_odometry(&self) -> bool {
        self.by_odometry.is_some()
    }

    /// A camera frame; returns the frames localised now, in stamp order. With a pose source
    /// (odometry, the true pose) a frame is localised with the pose at its stamp, so it waits
    /// until a pose at or after its stamp has arrived: which of the two topics arrives first
    /// must not decide where the robot is. When more than `MAX_WAITING_FRAMES` wait, the oldest
    /// is localised with the newest pose (counted as `frames_with_late_pose`).
    pub fn on_image(&mut self, image: &ReceivedImage) -> Vec<Result<TopomapOutput, Skip>> {
        if !self.needs_true_pose() && !self.needs_odometry() {
            return vec![self.localise_frame(image, None)];
        }
        // Its pose is here and no older frame waits (as in lockstep): no copy into the queue.
        let stamp = image.header.stamp.to_secs_f64();
        if self.waiting.is_empty() && self.poses.covers(stamp) {
            let pose = self.poses.at(stamp);
            return vec![self.localise_frame(image, pose)];
        }
        self.waiting.push_back(image.clone());
        let mut out = Vec::new();
        if self.waiting.len() > MAX_WAITING_FRAMES {
            if let Some(oldest) = self.waiting.pop_front() {
                self.late_pose_frames += 1;
                let pose = self.poses.at(oldest.header.stamp.to_secs_f64());
                out.push(self.localise_frame(&oldest, pose));
            }
        }
        out.extend(self.release());
        out
    }

    /// The waiting frames whose pose has arrived, localised in stamp order.
    fn release(&mut self) -> Vec<Result<TopomapOutput, Skip>> {
        let mut out = Vec::new();
        while let Some(image) = self.waiting.pop_front() {
            let stamp = image.header.stamp.to_secs_f64();
            if !self.poses.covers(stamp) {
                self.waiting.push_front(image);
                break;
            }
            let pose = self.poses.at(stamp);
            out.push(self.localise_frame(&image, pose));
        }
        out
    }

    /// One frame with the pose at its stamp (None: no pose source, or no pose yet).
    fn localise_frame(&mut self, image: &ReceivedImage, pose: Option<[f64; 3]>) -> Result<TopomapOutput, Skip> {
        self.frames += 1;
        let result = self.localise(image, pose);
        if let Err(why) = &result {
            self.skipped.add(why.reason());
        }
        self.last_skip = result.as_ref().err().map(|e| e.to_string());
        result
    }

    fn localise(&mut self, image: &ReceivedImage, pose: Option<[f64; 3]>) -> Result<TopomapOutput, Skip> {
        let (localisation, distances) = match &mut self.oracle {
            Some(oracle) => (oracle.update(pose.ok_or(Skip::NoTruePose)?), Vec::new()),
            None if self.by_odometry.is_some() => self.localise_by_odometry(image, pose.ok_or(Skip::NoOdometry)?)?,
            None => self.localise_by_distance_head(image)?,
        };
        let changed = self.last_subgoal != Some(localisation.subgoal);
        self.last_subgoal = Some(localisation.subgoal);
        let subgoal_image = (changed || self.params.publish_every_frame).then(|| {
            let img = &self.full[localisation.subgoal];
            let pixels = navid_msgs::image::PixelBuffer::new(
                img.width,
                img.height,
                navid_msgs::image::PixelEncoding::Rgb8,
                img.rgb.clone(),
            );
            pixels.map(|p| p.to_image(Header::new(image.header.stamp, image.header.frame_id.clone())))
        });
        let goal_just_reached = localisation.reached && !self.reached;
        self.reached = localisation.reached;
        let turn_goal = self.turn_goal(&localisation, image);
        let subgoal_path = self.subgoal_path(&localisation, image, pose);
        self.last = Some(localisation);
        Ok(TopomapOutput {
            stamp_ns: image.header.stamp.to_nanos(),
            localisation,
            subgoal_image: subgoal_image.and_then(Result::ok),
            goal_just_reached,
            turn_goal,
            subgoal_path,
            distances,
        })
    }

    /// This frame's point subgoals (see [`TopomapOutput::subgoal_path`]).
    fn subgoal_path(
        &mut self,
        localisation: &Localisation,
        image: &ReceivedImage,
        odom: Option<[f64; 3]>,
    ) -> Option<Path> {
        let points = match (&self.by_odometry, odom) {
            (Some(l), Some(odom)) => l.point_subgoals(odom, localisation),
            _ => Vec::new(),
        };
        self.point_subgoal_frames += u64::from(!points.is_empty());
        self.rejoin_frames += u64::from(self.by_odometry.as_ref().is_some_and(OdometryLocaliser::rejoining));
        let changed = self.last_points.as_ref() != Some(&points);
        if !changed && !self.params.publish_every_frame {
            return None;
        }
        self.last_points = Some(points.clone());
        let header = Header::new(image.header.stamp, self.params.odom_frame.clone());
        let poses = points
            .iter()
            .map(|p| PoseStamped {
                header: header.clone(),
                pose: navid_msgs::geometry_msgs::Pose::planar(p[0], p[1], 0.0),
            })
            .collect();
        Some(Path { header, poses })
    }

    /// This frame's turn goal (see [`TopomapOutput::turn_goal`]). A planner takes a changed
    /// bearing as a new turn and a repeated one as the same, so it keeps its target while the
    /// robot turns on one node. (Sending each node's turn on its first visit only, so that a
    /// robot localised back at a turning node does not turn again, reached 7 of 24 quick image
    /// runs against 8: README, Evaluation.)
    fn turn_goal(&mut self, localisation: &Localisation, image: &ReceivedImage) -> Option<PoseStamped> {
        let bearing = match &self.turn_poses {
            Some(poses) if !localisation.reached => {
                map_turn_at(poses, localisation.closest, self.goal, &self.params.turn_goal).unwrap_or(0.0)
            }
            _ => 0.0,
        };
        let changed = self.last_bearing != Some(bearing);
        self.last_bearing = Some(bearing);
        if !changed && !self.params.publish_every_frame {
            return None;
        }
        if changed && bearing != 0.0 {
            self.turn_goals_sent += 1;
        }
        Some(PoseStamped {
            header: Header::new(image.header.stamp, self.params.base_frame.clone()),
            pose: navid_msgs::geometry_msgs::Pose::planar(0.0, 0.0, bearing),
        })
    }

    /// NoMaD's localisation: the distance head on the window's nodes.
    fn localise_by_distance_head(&mut self, image: &ReceivedImage) -> Result<(Localisation, Vec<(usize, f64)>), Skip> {
        let distances = self.window_distances(image, self.localiser.window())?;
        Ok((self.localiser.update(&distances), distances))
    }

    /// Odometry against the nodes' odometry poses, the distance head on the window as a check.
    fn localise_by_odometry(
        &mut self,
        image: &ReceivedImage,
        odom: [f64; 3],
    ) -> Result<(Localisation, Vec<(usize, f64)>), Skip> {
        let window = self.by_odometry.as_ref().map_or(0..=0, OdometryLocaliser::window);
        // The distance head only serves re-anchoring: skipped when that is off, and odometry
        // alone while the context fills.
        let distances = if self.params.odometry.lost_distance <= 0.0 {
            Vec::new()
        } else {
            match self.window_distances(image, window) {
                Err(Skip::Context(_)) => Vec::new(),
                other => other?,
            }
        };
        let localisation = match &mut self.by_odometry {
            Some(l) => l.update(odom, &distances),
            None => return Err(Skip::NoOdometry),
        };
        Ok((localisation, distances))
    }

    /// The distance head's predicted distance from this frame's context to each node of `window`.
    fn window_distances(
        &mut self,
        image: &ReceivedImage,
        window: std::ops::RangeInclusive<usize>,
    ) -> Result<Vec<(usize, f64)>, Skip> {
        let rgb = image.pixels.to_rgb8().map_err(|e| Skip::Image(e.to_string()))?;
        let [w, h] = self.planner.model.image_size;
        let small = resize_rgb(&rgb, image.pixels.width as usize, image.pixels.height as usize, w, h)
            .map_err(|e| Skip::Image(e.to_string()))?;
        self.context.push(image.header.stamp.to_secs_f64(), small);
        let observations = self.context.frames()?;
        let window: Vec<usize> = window.collect();
        let goals: Vec<&[u8]> = window.iter().map(|&i| self.small[i].as_slice()).collect();
        let d = self.planner.goal_distances(&observations, &goals).map_err(|e| Skip::Model(e.to_string()))?;
        Ok(window.iter().zip(d).map(|(&i, d)| (i, d as f64)).collect())
    }

    pub fn status(&self, node_name: &str) -> DiagnosticStatus {
        let source = match self.params.subgoal_source {
            SubgoalSource::DistanceHead => "distance_head",
            SubgoalSource::Odometry => "odometry",
            SubgoalSource::TruePose => "true_pose",
        };
        let mut values = vec![
            KeyValue::new("nodes", self.small.len()),
            KeyValue::new("frames", self.frames),
            KeyValue::new("frames_skipped", self.skipped.total()),
            KeyValue::new("subgoal_source", source),
            KeyValue::new("turn_goals", if self.turn_poses.is_some() { "on" } else { "off" }),
            KeyValue::new("turn_goals_sent", self.turn_goals_sent),
            KeyValue::new("point_subgoal_frames", self.point_subgoal_frames),
            KeyValue::new("rejoin_frames", self.rejoin_frames),
            KeyValue::new("frames_waiting_for_pose", self.waiting.len()),
            KeyValue::new("frames_with_late_pose", self.late_pose_frames),
        ];
        values.extend(self.skipped.key_values("frames_skipped"));
        if let Some(l) = &self.last {
            values.push(KeyValue::new("closest_node", l.closest));
            values.push(KeyValue::new("subgoal_node", l.subgoal));
            values.push(KeyValue::new("goal_reached", l.reached));
            let relocalisations =
                self.by_odometry.as_ref().map_or(self.localiser.relocalisations(), OdometryLocaliser::relocalisations);
            values.push(KeyValue::new("relocalisations", relocalisations));
        }
        let (level, message) = match (&self.last_skip, &self.last) {
            (Some(why), _) => (DiagnosticStatus::WARN, why.clone()),
            (None, Some(l)) => {
                (DiagnosticStatus::OK, format!("at node {} of {}, subgoal {}", l.closest, self.small.len(), l.subgoal))
            }
            (None, None) => (DiagnosticStatus::WARN, "no camera frame yet".into()),
        };
        DiagnosticStatus { level, name: format!("{node_name}: topomap"), message, hardware_id: String::new(), values }
    }
}
