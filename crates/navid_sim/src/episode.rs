//! Expert demonstration episodes written as rosbag2-convention MCAP files: the camera at a fixed
//! rate, odometry, ground-truth depth and pose, the expert's commands, and the episode's
//! description as an MCAP metadata record (`navid_episode`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use navid_bag::{BagWriter, OfferedQos, WriterOptions};
use navid_msgs::geometry_msgs::{PoseStamped, Twist};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use navid_msgs::std_msgs::Header;
use navid_msgs::tf2_msgs::TFMessage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::expert::{perturbed_start, plan_route, Perturbations, Tracker, TrackerConfig};
use crate::messages;
use crate::planner::{path_length, PlanningGrid};
use crate::pose::Pose2;
use crate::scene::SceneGeometry;
use crate::sim::{SimConfig, Simulator};
use crate::views::CloseViews;
use crate::world::World;

#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("world '{world}': {what}")]
    Setup { world: String, what: String },
    #[error(transparent)]
    Bag(#[from] navid_bag::BagError),
    #[error("image encoding: {0}")]
    Image(#[from] navid_msgs::image::ImageError),
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ImageFormat {
    /// sensor_msgs/CompressedImage on `/camera/image_raw/compressed`.
    Jpeg,
    /// sensor_msgs/Image rgb8 on `/camera/image_raw`.
    Raw,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    pub sim: SimConfig,
    pub image_rate_hz: f64,
    pub image_format: ImageFormat,
    pub jpeg_quality: u8,
    /// Record ground-truth depth with every n-th image (0: none).
    pub depth_every: u32,
    pub control_rate_hz: f64,
    pub min_goal_distance_m: f64,
    pub max_goal_distance_m: f64,
    /// Time limit: this many seconds per metre of route, plus 20 s.
    pub time_per_metre_s: f64,
    pub perturbations: Perturbations,
    /// The drive ends (reached) this close to its goal (m). Absent from a config and its log's
    /// metadata when it is the default.
    #[serde(skip_serializing_if = "is_default_goal_tolerance")]
    pub goal_tolerance_m: f64,
    /// Views of the world's solids from close up instead of a drive (depth training data, see
    /// [`crate::views`]); off (`views: 0`) by default, and then absent from a config.
    #[serde(skip_serializing_if = "CloseViews::is_off")]
    pub close_views: CloseViews,
}

fn is_default_goal_tolerance(v: &f64) -> bool {
    *v == TrackerConfig::default().goal_tolerance_m
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            sim: SimConfig { randomisation: Some(crate::appearance::Randomisation::default()), ..SimConfig::default() },
            image_rate_hz: 4.0,
            image_format: ImageFormat::Jpeg,
            jpeg_quality: 90,
            depth_every: 1,
            control_rate_hz: 10.0,
            min_goal_distance_m: 4.0,
            max_goal_distance_m: 18.0,
            time_per_metre_s: 4.0,
            perturbations: Perturbations::default(),
            goal_tolerance_m: TrackerConfig::default().goal_tolerance_m,
            close_views: CloseViews::default(),
        }
    }
}

impl EpisodeConfig {
    /// Physics steps per control period and per image; also checks the other settings.
    pub fn schedule(&self) -> Result<(u64, u64), String> {
        let (lo, hi) = (self.min_goal_distance_m, self.max_goal_distance_m);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.5 && hi >= lo) {
            return Err(format!("goal distances {lo}..{hi} m must satisfy 0.5 < min <= max"));
        }
        if self.time_per_metre_s.is_nan() || self.time_per_metre_s <= 0.0 || !(1..=100).contains(&self.jpeg_quality) {
            return Err("time_per_metre_s must be positive and jpeg_quality within 1..100".into());
        }
        if !(0.02..=2.0).contains(&self.goal_tolerance_m) {
            return Err(format!("goal_tolerance_m {} must be from 0.02 to 2 m", self.goal_tolerance_m));
        }
        self.sim.validate()?;
        let step = self.sim.robot.step_s;
        let every = |rate: f64, what: &str| -> Result<u64, String> {
            let n = 1.0 / (rate * step);
            if rate.is_nan() || rate <= 0.0 || (n - n.round()).abs() > 1e-6 || n.round() < 1.0 {
                return Err(format!("{what} {rate} Hz must divide the physics rate {} Hz", 1.0 / step));
            }
            Ok(n.round() as u64)
        };
        Ok((every(self.control_rate_hz, "control_rate_hz")?, every(self.image_rate_hz, "image_rate_hz")?))
    }
}

/// A world prepared for episodes: geometry and planning grid, built once and shared.
pub struct WorldContext {
    pub name: String,
    world: World,
    pub geometry: Arc<SceneGeometry>,
    pub grid: PlanningGrid,
    /// Cells a robot centre can start or end on.
    free: Vec<(usize, usize)>,
    clearance_m: f32,
}

impl WorldContext {
    pub fn new(world: &World, config: &EpisodeConfig) -> WorldContext {
        let geometry = Arc::new(SceneGeometry::new(world));
        let grid = PlanningGrid::new(&geometry, 0.1);
        let clearance_m = config.sim.robot.footprint.outer_radius_m() + 0.15;
        let free = grid.free_cells(clearance_m + 0.2);
        WorldContext { name: world.name.clone(), world: world.clone(), geometry, grid, free, clearance_m }
    }

    /// The world it was built from.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// A free goal `min..max` metres from `start` (one draw) and the expert's route to it.
    pub fn route_from(
        &self,
        start: [f64; 2],
        config: &EpisodeConfig,
        rng: &mut ChaCha8Rng,
    ) -> Option<([f64; 2], Vec<[f64; 2]>)> {
        // Goal at a drawn distance and bearing from the start, kept if it is free.
        let d = rng.random_range(config.min_goal_distance_m..=config.max_goal_distance_m);
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        let goal = [start[0] + d * a.cos(), start[1] + d * a.sin()];
        if self.grid.clearance_at(goal) <= self.clearance_m + 0.2 {
            return None;
        }
        let route = plan_route(&self.grid, start, goal, self.clearance_m, &config.perturbations, rng)?;
        (path_length(&route) <= config.max_goal_distance_m * 2.0).then_some((goal, route))
    }

    /// A start pose and a reachable goal `min..max` metres away, and the expert's route.
    pub fn sample_task(
        &self,
        config: &EpisodeConfig,
        rng: &mut ChaCha8Rng,
    ) -> Option<(Pose2, [f64; 2], Vec<[f64; 2]>)> {
        if self.free.is_empty() {
            return None;
        }
        for _ in 0..200 {
            let s = self.free[rng.random_range(0..self.free.len())];
            let start = self.grid.centre(s.0, s.1);
            if let Some((goal, route)) = self.route_from(start, config, rng) {
                if config.perturbations.start_offset_m > 0.0 {
                    match perturbed_start(&self.grid, &route, self.clearance_m, &config.perturbations, rng) {
                        Some((pose, rest)) => return Some((pose, goal, rest)),
                        None => continue,
                    }
                }
                let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                return Some((Pose2::new(start[0], start[1], yaw), goal, route));
            }
        }
        None
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct EpisodeSummary {
    pub index: u64,
    pub world: String,
    pub kind: String,
    pub seed: u64,
    pub start: [f64; 3],
    pub goal: [f64; 2],
    pub success: bool,
    pub collisions: u32,
    pub duration_s: f64,
    pub route_length_m: f64,
    pub driven_length_m: f64,
    pub images: u64,
    pub bytes: u64,
}

/// The camera's channels of an episode log: the image (JPEG or rgb8, by the config) and its
/// CameraInfo.
pub(crate) struct CameraChannels {
    image: u16,
    info: u16,
    intrinsics: navid_core::PinholeCamera,
}

impl CameraChannels {
    pub(crate) fn add(bag: &mut BagWriter, config: &EpisodeConfig, sim: &Simulator) -> Result<Self, EpisodeError> {
        let sensor = [OfferedQos::sensor_data()];
        let image = match config.image_format {
            ImageFormat::Jpeg => bag.add_channel_for::<CompressedImage>("/camera/image_raw/compressed", &sensor)?,
            ImageFormat::Raw => bag.add_channel_for::<Image>("/camera/image_raw", &sensor)?,
        };
        let info = bag.add_channel_for::<CameraInfo>("/camera/camera_info", &sensor)?;
        Ok(CameraChannels { image, info, intrinsics: sim.renderer().intrinsics() })
    }

    /// One rendered frame and its CameraInfo at the simulator's time now.
    pub(crate) fn write(
        &self,
        bag: &mut BagWriter,
        config: &EpisodeConfig,
        sim: &Simulator,
        frame: &crate::render::Frame,
    ) -> Result<(), EpisodeError> {
        let (now, stamp) = (sim.time_ns() as u64, sim.stamp());
        match config.image_format {
            ImageFormat::Jpeg => {
                bag.write(self.image, now, now, &messages::jpeg_image(stamp, frame, config.jpeg_quality)?)?
            }
            ImageFormat::Raw => bag.write(self.image, now, now, &messages::rgb_image(stamp, frame))?,
        }
        let info = crate::camera::camera_info(&self.intrinsics, Header::new(stamp, messages::OPTICAL_FRAME));
        bag.write(self.info, now, now, &info)?;
        Ok(())
    }
}

/// Ends an episode log: the `navid_episode` metadata record (the summary's index, world, kind
/// and seed, then `meta`, then the config as JSON), the file renamed from its `.partial` name,
/// and the summary given the file's size.
pub(crate) fn finish_log(
    mut bag: BagWriter,
    mut meta: Vec<(&str, String)>,
    config: &EpisodeConfig,
    out: &Path,
    summary: EpisodeSummary,
) -> Result<EpisodeSummary, EpisodeError> {
    meta.extend([
        ("index", summary.index.to_string()),
        ("world", summary.world.clone()),
        ("kind", summary.kind.clone()),
        ("seed", summary.seed.to_string()),
        ("config", serde_json::to_string(config).unwrap_or_default()),
    ]);
    bag.write_metadata("navid_episode", meta.into_iter().map(|(k, v)| (k.to_string(), v)).collect::<BTreeMap<_, _>>())?;
    bag.finish()?;
    std::fs::rename(out.with_extension("mcap.partial"), out)
        .map_err(|e| EpisodeError::Setup { world: summary.world.clone(), what: format!("{}: {e}", out.display()) })?;
    let bytes = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    Ok(EpisodeSummary { bytes, ..summary })
}

struct Channels {
    camera: CameraChannels,
    odom: u16,
    tf: u16,
    tf_static: u16,
    depth: u16,
    pose: u16,
    cmd: u16,
}

/// Run one expert episode in `world` and write it to `out` (via a `.partial` file renamed at
/// the end, so an interrupted run never leaves a complete-looking bag).
pub fn run_episode(
    world: &WorldContext,
    config: &EpisodeConfig,
    index: u64,
    seed: u64,
    out: &Path,
) -> Result<EpisodeSummary, EpisodeError> {
    let setup = |what: String| EpisodeError::Setup { world: world.name.clone(), what };
    if !config.close_views.is_off() {
        return crate::views::record_close_views(world, config, index, seed, out);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (start, goal, route) =
        world.sample_task(config, &mut rng).ok_or_else(|| setup("no reachable start/goal pair found".into()))?;
    record_route(world, config, index, seed, (start, goal, route), out)
}

/// The expert driving from a given `start` to `goal` (a route planned in the world, with the
/// config's perturbations), written to `out` like [`run_episode`]: how a topological map of a
/// chosen route is recorded.
pub fn run_route(
    world: &WorldContext,
    config: &EpisodeConfig,
    seed: u64,
    start: Pose2,
    goal: [f64; 2],
    out: &Path,
) -> Result<EpisodeSummary, EpisodeError> {
    let setup = |what: String| EpisodeError::Setup { world: world.name.clone(), what };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let route = plan_route(&world.grid, [start.x, start.y], goal, world.clearance_m, &config.perturbations, &mut rng)
        .ok_or_else(|| {
        setup(format!("no route from ({:.2}, {:.2}) to ({:.2}, {:.2})", start.x, start.y, goal[0], goal[1]))
    })?;
    record_route(world, config, 0, seed, (start, goal, route), out)
}

fn record_route(
    world: &WorldContext,
    config: &EpisodeConfig,
    index: u64,
    seed: u64,
    (start, goal, route): (Pose2, [f64; 2], Vec<[f64; 2]>),
    out: &Path,
) -> Result<EpisodeSummary, EpisodeError> {
    let setup = |what: String| EpisodeError::Setup { world: world.name.clone(), what };
    let (control_every, image_every) = config.schedule().map_err(setup)?;
    let route_length_m = path_length(&route);
    let mut sim = Simulator::new(world.geometry.clone(), &config.sim, start, seed).map_err(setup)?;
    let tracker_config = TrackerConfig {
        max_linear_mps: config.sim.robot.max_linear_mps.min(0.5),
        max_angular_rps: config.sim.robot.max_angular_rps.min(0.4),
        goal_tolerance_m: config.goal_tolerance_m,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(route, tracker_config, config.perturbations, seed);

    let partial = out.with_extension("mcap.partial");
    let mut bag = BagWriter::create(&partial, &WriterOptions::default())?;
    let sensor = [OfferedQos::sensor_data()];
    let reliable = [OfferedQos::default()];
    let latched = [OfferedQos::latched()];
    let ch = Channels {
        camera: CameraChannels::add(&mut bag, config, &sim)?,
        odom: bag.add_channel_for::<Odometry>("/odom", &reliable)?,
        tf: bag.add_channel_for::<TFMessage>("/tf", &reliable)?,
        tf_static: bag.add_channel_for::<TFMessage>("/tf_static", &latched)?,
        depth: bag.add_channel_for::<Image>("/sim/depth", &sensor)?,
        pose: bag.add_channel_for::<PoseStamped>("/sim/pose", &reliable)?,
        cmd: bag.add_channel_for::<Twist>("/cmd_vel", &reliable)?,
    };
    let t0 = sim.time_ns() as u64;
    let mut fixed = vec![messages::map_to_odom(sim.stamp(), start)];
    fixed.extend(messages::camera_transforms(sim.stamp(), &config.sim.camera));
    bag.write(ch.tf_static, t0, t0, &TFMessage { transforms: fixed })?;

    let limit_s = route_length_m * config.time_per_metre_s + 20.0;
    let dt_control = control_every as f64 * sim.step_s();
    let (mut cmd, mut images, mut driven) = ((0.0, 0.0), 0u64, 0.0);
    let mut last_pose = sim.robot.pose;
    let mut progress_check = (0.0f64, sim.robot.pose);
    let mut success = false;
    loop {
        let steps = sim.steps();
        let t_s = steps as f64 * sim.step_s();
        let now = sim.time_ns() as u64;
        let stamp = sim.stamp();
        if steps % image_every == 0 {
            let frame = sim.render();
            ch.camera.write(&mut bag, config, &sim, &frame)?;
            if config.depth_every > 0 && images % config.depth_every as u64 == 0 {
                bag.write(ch.depth, now, now, &messages::depth_image(stamp, &frame))?;
            }
            images += 1;
        }
        if steps % control_every == 0 {
            let r = &sim.robot;
            bag.write(ch.odom, now, now, &messages::odometry(stamp, r.odom, r.v, r.w))?;
            bag.write(ch.tf, now, now, &TFMessage { transforms: vec![messages::odom_transform(stamp, r.odom)] })?;
            bag.write(ch.pose, now, now, &messages::ground_truth(stamp, r.pose))?;
            if tracker.reached(&r.pose) {
                success = true;
                break;
            }
            if t_s > limit_s {
                break;
            }
            // Stuck: less than 0.3 m of progress in 15 s.
            if t_s - progress_check.0 > 15.0 {
                if r.pose.distance(&progress_check.1) < 0.3 {
                    break;
                }
                progress_check = (t_s, r.pose);
            }
            cmd = tracker.command(&r.pose, r.in_contact, t_s, dt_control);
            bag.write(ch.cmd, now, now, &Twist::planar(cmd.0, cmd.1))?;
        }
        sim.step(cmd.0, cmd.1);
        driven += sim.robot.pose.distance(&last_pose);
        last_pose = sim.robot.pose;
    }
    let summary = EpisodeSummary {
        index,
        world: world.name.clone(),
        kind: world.geometry.kind().as_str().to_string(),
        seed,
        start: [start.x, start.y, start.yaw],
        goal,
        success,
        collisions: sim.robot.collisions,
        duration_s: sim.steps() as f64 * sim.step_s(),
        route_length_m,
        driven_length_m: driven,
        images,
        bytes: 0,
    };
    let meta = vec![
        ("start", format!("{:?}", summary.start)),
        ("goal", format!("{:?}", summary.goal)),
        ("success", success.to_string()),
        ("collisions", summary.collisions.to_string()),
        ("duration_s", format!("{:.2}", summary.duration_s)),
        ("route_length_m", format!("{route_length_m:.3}")),
        ("image_rate_hz", config.image_rate_hz.to_string()),
    ];
    finish_log(bag, meta, config, out, summary)
}
