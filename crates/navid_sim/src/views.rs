//! Close-up views for depth training. The expert keeps its distance from everything, so its
//! drives hardly ever show the camera a box or a wall from a few decimetres away; a depth model
//! trained on them alone reads such a view as open floor (a box filling the lower image became
//! floor 0.8–1.6 m away, and the robot drove into it). An episode of views instead puts the
//! robot at poses near the world's solids — after injecting obstacles on a sampled route, as the
//! obstacle task does — mostly facing the nearest one, and records each camera frame with its
//! ground-truth depth (`/camera/image_raw[/compressed]`, `/camera/camera_info`, `/sim/depth`,
//! `/sim/pose`; no drive, no odometry).

use std::path::Path;

use navid_bag::{BagWriter, OfferedQos, WriterOptions};
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::sensor_msgs::Image;
use navid_msgs::tf2_msgs::TFMessage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::episode::{finish_log, CameraChannels, EpisodeConfig, EpisodeError, EpisodeSummary, WorldContext};
use crate::inject::{inject_obstacles, InjectionConfig};
use crate::messages;
use crate::pose::Pose2;
use crate::robot::Robot;
use crate::sim::Simulator;

/// `EpisodeConfig::close_views`: with `views` above 0 an episode records views, not a drive.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CloseViews {
    /// Views per episode (0: an expert drive).
    pub views: usize,
    /// Obstacles injected on a sampled route first (the obstacle task's boxes and cylinders).
    pub injected: usize,
    /// The gap between the robot's footprint (its outer radius) and the nearest solid, drawn
    /// uniformly from this range (m).
    pub min_gap_m: f64,
    pub max_gap_m: f64,
    /// Share of views facing the nearest solid (the others face a random way).
    pub facing_share: f64,
    /// Heading noise around the direction of the nearest solid (uniform, ± rad).
    pub yaw_noise_rad: f64,
}

impl Default for CloseViews {
    fn default() -> Self {
        CloseViews { views: 0, injected: 3, min_gap_m: 0.0, max_gap_m: 1.2, facing_share: 0.8, yaw_noise_rad: 0.6 }
    }
}

impl CloseViews {
    pub fn is_off(&self) -> bool {
        self.views == 0
    }

    pub fn validate(&self) -> Result<(), String> {
        let ok = self.min_gap_m.is_finite()
            && self.max_gap_m.is_finite()
            && self.min_gap_m >= 0.0
            && self.max_gap_m > self.min_gap_m
            && (0.0..=1.0).contains(&self.facing_share)
            && (0.0..=std::f64::consts::PI).contains(&self.yaw_noise_rad)
            && self.views <= 10_000;
        ok.then_some(()).ok_or_else(|| {
            format!(
                "close_views: need 0 <= min_gap_m < max_gap_m, facing_share within 0..1, yaw_noise_rad within 0..pi, views at most 10000 (got {self:?})"
            )
        })
    }
}

/// The heading from `p` toward the nearest solid: down the grid's clearance gradient (over a
/// wider step where the cells on either side have the same clearance).
fn toward_nearest_solid(ctx: &WorldContext, p: [f64; 2]) -> Option<f64> {
    let c = |x: f64, y: f64| ctx.grid.clearance_at([x, y]) as f64;
    (1..=3).find_map(|k| {
        let h = k as f64 * ctx.grid.resolution_m as f64;
        let gx = c(p[0] + h, p[1]) - c(p[0] - h, p[1]);
        let gy = c(p[0], p[1] + h) - c(p[0], p[1] - h);
        (gx.hypot(gy) > 1e-6).then(|| (-gy).atan2(-gx))
    })
}

/// A pose `views.min_gap_m..max_gap_m` beyond the footprint's outer radius from the nearest
/// solid (by the planning grid's clearance), where `robot`'s footprint touches nothing.
fn sample_view(ctx: &WorldContext, views: &CloseViews, robot: &Robot, rng: &mut ChaCha8Rng) -> Option<Pose2> {
    let radius = robot.config.footprint.outer_radius_m() as f64;
    let g = &ctx.grid;
    let extent = [g.cols as f64 * g.resolution_m as f64, g.rows as f64 * g.resolution_m as f64];
    for _ in 0..1000 {
        let p = [
            g.origin[0] as f64 + rng.random_range(0.0..extent[0]),
            g.origin[1] as f64 + rng.random_range(0.0..extent[1]),
        ];
        let gap = g.clearance_at(p) as f64 - radius;
        if gap < views.min_gap_m || gap > views.max_gap_m {
            continue;
        }
        let facing = rng.random_bool(views.facing_share);
        let yaw = match toward_nearest_solid(ctx, p) {
            Some(a) if facing => a + rng.random_range(-views.yaw_noise_rad..=views.yaw_noise_rad),
            _ => rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        };
        let pose = Pose2::new(p[0], p[1], yaw);
        if !robot.collides_at(&ctx.geometry, pose) {
            return Some(pose);
        }
    }
    None
}

/// One episode of close views in `ctx`'s world (with `config.close_views.injected` obstacles
/// added on a route drawn from `seed`), written to `out` via a `.partial` file.
pub fn record_close_views(
    ctx: &WorldContext,
    config: &EpisodeConfig,
    index: u64,
    seed: u64,
    out: &Path,
) -> Result<EpisodeSummary, EpisodeError> {
    let setup = |what: String| EpisodeError::Setup { world: ctx.name.clone(), what };
    let views = config.close_views;
    views.validate().map_err(setup)?;
    let (_, image_every) = config.schedule().map_err(setup)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let with_obstacles;
    let ctx = if views.injected > 0 {
        let (_, _, route) =
            ctx.sample_task(config, &mut rng).ok_or_else(|| setup("no route to put obstacles on".into()))?;
        let injection = InjectionConfig { count: views.injected, ..InjectionConfig::default() };
        let world = inject_obstacles(ctx.world(), &route, &injection, rng.random());
        with_obstacles = WorldContext::new(&world, config);
        &with_obstacles
    } else {
        ctx
    };
    let probe = Robot::new(config.sim.robot, Pose2::new(0.0, 0.0, 0.0), seed);
    let poses: Vec<Pose2> = (0..views.views).filter_map(|_| sample_view(ctx, &views, &probe, &mut rng)).collect();
    let first = *poses.first().ok_or_else(|| setup("no pose near a solid found".into()))?;
    let mut sim = Simulator::new(ctx.geometry.clone(), &config.sim, first, seed).map_err(setup)?;

    let partial = out.with_extension("mcap.partial");
    let mut bag = BagWriter::create(&partial, &WriterOptions::default())?;
    let camera = CameraChannels::add(&mut bag, config, &sim)?;
    let depth_ch = bag.add_channel_for::<Image>("/sim/depth", &[OfferedQos::sensor_data()])?;
    let pose_ch = bag.add_channel_for::<PoseStamped>("/sim/pose", &[OfferedQos::default()])?;
    let tf_static_ch = bag.add_channel_for::<TFMessage>("/tf_static", &[OfferedQos::latched()])?;
    let t0 = sim.time_ns() as u64;
    let fixed = messages::camera_transforms(sim.stamp(), &config.sim.camera);
    bag.write(tf_static_ch, t0, t0, &TFMessage { transforms: fixed })?;
    for pose in &poses {
        // The frame's noise follows the step count: a step period between views.
        sim.robot.pose = *pose;
        sim.robot.odom = *pose;
        let frame = sim.render();
        camera.write(&mut bag, config, &sim, &frame)?;
        let (now, stamp) = (sim.time_ns() as u64, sim.stamp());
        bag.write(depth_ch, now, now, &messages::depth_image(stamp, &frame))?;
        bag.write(pose_ch, now, now, &messages::ground_truth(stamp, *pose))?;
        for _ in 0..image_every {
            sim.step(0.0, 0.0);
        }
    }
    let summary = EpisodeSummary {
        index,
        world: ctx.name.clone(),
        kind: ctx.geometry.kind().as_str().to_string(),
        seed,
        start: [first.x, first.y, first.yaw],
        goal: [first.x, first.y],
        success: true,
        collisions: 0,
        duration_s: sim.steps() as f64 * sim.step_s(),
        route_length_m: 0.0,
        driven_length_m: 0.0,
        images: poses.len() as u64,
        bytes: 0,
    };
    let meta = vec![("close_views", poses.len().to_string())];
    finish_log(bag, meta, config, out, summary)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::world::WorldKind;

    #[test]
    fn views_stand_near_solids_and_mostly_face_them() {
        let world = crate::generate::generate(WorldKind::Indoor, 3, "views_test");
        let config = EpisodeConfig::default();
        let ctx = WorldContext::new(&world, &config);
        let views = CloseViews { views: 200, ..CloseViews::default() };
        let robot = Robot::new(config.sim.robot, Pose2::new(0.0, 0.0, 0.0), 1);
        let radius = config.sim.robot.footprint.outer_radius_m() as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut facing = 0;
        for _ in 0..views.views {
            let pose = sample_view(&ctx, &views, &robot, &mut rng).expect("a pose near a solid");
            assert!(!robot.collides_at(&ctx.geometry, pose));
            let gap = ctx.grid.clearance_at([pose.x, pose.y]) as f64 - radius;
            assert!((views.min_gap_m..=views.max_gap_m).contains(&gap), "gap {gap}");
            let Some(toward) = toward_nearest_solid(&ctx, [pose.x, pose.y]) else { continue };
            let off =
                (pose.yaw - toward + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            facing += usize::from(off.abs() <= views.yaw_noise_rad + 1e-9);
        }
        // 80 % face the solid by construction; a random heading lands within ±0.6 rad 19 % of the time.
        assert!((150..=185).contains(&facing), "{facing} of 200 face the nearest solid");
    }

    #[test]
    fn an_episode_of_views_records_each_frame_with_its_depth() {
        let world = crate::generate::generate(WorldKind::Outdoor, 5, "views_test");
        let config =
            EpisodeConfig { close_views: CloseViews { views: 6, ..CloseViews::default() }, ..EpisodeConfig::default() };
        let ctx = WorldContext::new(&world, &config);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("views.mcap");
        let summary = record_close_views(&ctx, &config, 0, 7, &out).unwrap();
        assert_eq!(summary.images, 6);
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        navid_bag::Bag::open(&out).unwrap().scan(|channel, _| *counts.entry(channel.topic.clone()).or_default() += 1);
        let count = |topic: &str| counts.get(topic).copied().unwrap_or(0);
        assert_eq!((count("/camera/image_raw/compressed"), count("/sim/depth"), count("/sim/pose")), (6, 6, 6));
        // (The rosbag2 metadata names the file: the same name in another folder.)
        let other = tempfile::tempdir().unwrap();
        let again = other.path().join("views.mcap");
        record_close_views(&ctx, &config, 0, 7, &again).unwrap();
        assert!(std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap(), "the same seed writes the same bytes");
        let bad =
            EpisodeConfig { close_views: CloseViews { views: 6, max_gap_m: -1.0, ..CloseViews::default() }, ..config };
        assert!(record_close_views(&ctx, &bad, 0, 7, &out).is_err());
    }
}
