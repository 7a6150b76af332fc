//! `navid costmap score`: the cost maps that costmap_node published during recorded runs, scored
//! against the worlds the runs drove in — the held-out perception score over a set of logs (an
//! evaluation's `trials/*/*.mcap`, each with the `world.yaml` `navid eval` writes beside it).
//!
//! Per log: the last `/costmap` (what the run's fused map holds at its end) against the world's
//! true geometry (`costmap_tools::score_masks`), counted only where the true camera could see —
//! a 2-D ray cast through the world from every depth frame's true pose (`/sim/pose`) across the
//! camera's field of view, up to the TSDF's range, two cells past the first solid — and the
//! share of `/depth/image` pixels the depth node kept (finite and positive).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use nalgebra::{Isometry3, Point3};
use navid_bag::Bag;
use navid_core::camera::planar;
use navid_core::pose_track::PoseTrack;
use navid_core::CostGrid;
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::{PoseStamped, TransformStamped};
use navid_msgs::nav_msgs::OccupancyGrid;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::tf::TfTree;
use navid_sim::SceneGeometry;
use serde::Serialize;

use crate::costmap_tools::{score_masks, GeometryScore};

/// A cell counts as an obstacle of the map at this viewer value (0–100) and above, as in the
/// perception test (`tests/perception_replay.rs`).
pub const HIGH_COST: i8 = 75;
/// How far the true camera sees (the TSDF's default `max_range_m`).
pub const VISIBLE_RANGE_M: f32 = 8.0;

#[derive(Serialize, Debug, Clone)]
pub struct LogScore {
    pub log: PathBuf,
    pub world: PathBuf,
    pub depth_frames: usize,
    pub depth_pixels: usize,
    pub kept_pixels: usize,
    pub score: GeometryScore,
}

impl LogScore {
    pub fn kept_share(&self) -> f64 {
        self.kept_pixels as f64 / self.depth_pixels.max(1) as f64
    }
}

/// The world of `log`: `world` if given; else `world.yaml` beside it (`navid eval` writes one
/// when it adds obstacles); else the sim node's `world` in the launch config beside it
/// (`<log stem>.launch.yaml`, as `navid eval` and `navid demo` write them).
pub fn world_for(log: &Path, world: Option<&Path>) -> Result<PathBuf> {
    if let Some(w) = world {
        return Ok(w.to_path_buf());
    }
    let dir = log.parent().unwrap_or(Path::new("."));
    let beside = dir.join("world.yaml");
    if beside.is_file() {
        return Ok(beside);
    }
    let stem = log.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let launch = dir.join(format!("{stem}.launch.yaml"));
    let from_launch = std::fs::read_to_string(&launch).ok().and_then(|text| {
        let doc: serde_yaml::Value = serde_yaml::from_str(&text).ok()?;
        let sim =
            doc.get("nodes")?.as_sequence()?.iter().find(|n| n.get("kind").and_then(|k| k.as_str()) == Some("sim"))?;
        Some(navid_ros::paths::resolve_data_path(sim.get("params")?.get("world")?.as_str()?))
    });
    match from_launch {
        Some(path) if path.is_file() => Ok(path),
        _ => bail!(
            "{}: no world to score against (neither {} nor a sim world in {}; pass --world)",
            log.display(),
            beside.display(),
            launch.display()
        ),
    }
}

/// What a log holds for scoring.
struct Recorded {
    last_map: OccupancyGrid,
    statics: Vec<TransformStamped>,
    info: CameraInfo,
    true_poses: Vec<(f64, [f64; 3])>,
    depth_stamps: Vec<f64>,
    depth_frame: String,
    depth_pixels: usize,
    kept_pixels: usize,
}

fn read(log: &Path) -> Result<Recorded> {
    let bag = Bag::open(log)?;
    let (mut last_map, mut info, mut statics, mut poses) = (None::<OccupancyGrid>, None, Vec::new(), Vec::new());
    let (mut depth_stamps, mut depth_frame, mut pixels, mut kept, mut undecodable) =
        (Vec::new(), String::new(), 0usize, 0usize, 0usize);
    bag.scan(|channel, msg| match channel.topic.as_str() {
        "/costmap" => match from_cdr::<OccupancyGrid>(msg.data) {
            Ok(m) if last_map.as_ref().is_none_or(|l| m.header.stamp >= l.header.stamp) => last_map = Some(m),
            Ok(_) => {}
            Err(_) => undecodable += 1,
        },
        "/camera/camera_info" if info.is_none() => info = from_cdr::<CameraInfo>(msg.data).ok(),
        "/tf_static" => match from_cdr::<TFMessage>(msg.data) {
            Ok(m) => statics.extend(m.transforms),
            Err(_) => undecodable += 1,
        },
        "/sim/pose" => match from_cdr::<PoseStamped>(msg.data) {
            Ok(p) => poses
                .push((p.header.stamp.to_secs_f64(), [p.pose.position.x, p.pose.position.y, p.pose.orientation.yaw()])),
            Err(_) => undecodable += 1,
        },
        "/depth/image" => match from_cdr::<Image>(msg.data).map_err(|e| e.to_string()).and_then(|img| {
            let values = img.to_pixel_buffer().and_then(|b| b.to_f32()).map_err(|e| e.to_string())?;
            Ok((img, values))
        }) {
            Ok((img, values)) => {
                depth_stamps.push(img.header.stamp.to_secs_f64());
                depth_frame = img.header.frame_id;
                pixels += values.len();
                kept += values.iter().filter(|v| v.is_finite() && **v > 0.0).count();
            }
            Err(_) => undecodable += 1,
        },
        _ => {}
    });
    let missing = |what: &str| anyhow::anyhow!("{}: no {what} (recorded by navid eval and navid demo)", log.display());
    if undecodable > 0 {
        bail!("{}: {undecodable} messages could not be decoded", log.display());
    }
    Ok(Recorded {
        last_map: last_map.ok_or_else(|| missing("/costmap"))?,
        statics,
        info: info.ok_or_else(|| missing("/camera/camera_info"))?,
        true_poses: if poses.len() >= 2 { poses } else { return Err(missing("/sim/pose")) },
        depth_stamps: if depth_stamps.is_empty() { return Err(missing("/depth/image")) } else { depth_stamps },
        depth_frame,
        depth_pixels: pixels,
        kept_pixels: kept,
    })
}

/// The cells of `grid` (odom) the true camera could see from `cameras` ([x, y, yaw] in map):
/// rays across `hfov_rad`, one per `rays`, to the first solid of `geometry` plus two cells, at
/// most `range_m`.
pub fn visible_cells(
    grid: &CostGrid,
    map_from_odom: &Isometry3<f64>,
    geometry: &SceneGeometry,
    cameras: &[[f64; 3]],
    hfov_rad: f64,
    rays: usize,
    range_m: f32,
) -> Vec<bool> {
    let odom_from_map = map_from_odom.inverse();
    let mut mask = vec![false; grid.width * grid.height];
    let step = grid.resolution_m * 0.5;
    for cam in cameras {
        for k in 0..rays {
            let (sin, cos) = (cam[2] + hfov_rad * (0.5 - (k as f64 + 0.5) / rays as f64)).sin_cos();
            let hit =
                geometry.cast_ray([cam[0] as f32, cam[1] as f32], [cos as f32, sin as f32], range_m).unwrap_or(range_m);
            let reach = (f64::from(hit) + 2.0 * grid.resolution_m).min(f64::from(range_m));
            let mut d = 0.0;
            while d <= reach {
                let p = odom_from_map * Point3::new(cam[0] + d * cos, cam[1] + d * sin, 0.0);
                if let Some((i, j)) = grid.cell_of([p.x, p.y]) {
                    mask[j * grid.width + i] = true;
                }
                d += step;
            }
        }
    }
    mask
}

pub fn score_log(log: &Path, world: Option<&Path>) -> Result<LogScore> {
    let world_path = world_for(log, world)?;
    let geometry = SceneGeometry::new(
        &navid_sim::World::load(&world_path).with_context(|| format!("loading {}", world_path.display()))?,
    );
    let rec = read(log)?;
    let mut tf = TfTree::default();
    tf.add(&rec.statics);
    let map_from_odom = tf.lookup("map", "odom").unwrap_or_else(Isometry3::identity);
    let base_from_camera = tf
        .lookup("base_link", &rec.depth_frame)
        .with_context(|| format!("{}: /tf_static does not connect base_link to {}", log.display(), rec.depth_frame))?;
    let info = &rec.info;
    let fx = info.k[0];
    if !(fx > 0.0 && info.width > 0) {
        bail!("{}: camera_info has no focal length", log.display());
    }
    let hfov = 2.0 * (f64::from(info.width) / (2.0 * fx)).atan();
    let true_poses = PoseTrack::new(rec.true_poses);
    let camera_in_base = Point3::from(base_from_camera.translation.vector);
    let cameras: Vec<[f64; 3]> = rec
        .depth_stamps
        .iter()
        .filter_map(|t| true_poses.at(*t))
        .map(|[x, y, yaw]| {
            let c = planar(x, y, yaw) * camera_in_base;
            [c.x, c.y, yaw]
        })
        .collect();
    let m = &rec.last_map;
    let (w, h) = (m.info.width as usize, m.info.height as usize);
    if m.data.len() != w * h || w != h || w == 0 {
        bail!("{}: /costmap of {w}x{h} cells has {} values (navid's maps are square)", log.display(), m.data.len());
    }
    let origin = [m.info.origin.position.x, m.info.origin.position.y];
    let cells: Vec<f32> = m.data.iter().map(|v| f32::from((*v).max(0)) / 100.0).collect();
    let grid = CostGrid::new(f64::from(m.info.resolution), origin, w, h, cells, 0.0)
        .with_context(|| format!("{}: /costmap", log.display()))?;
    let high: Vec<bool> = m.data.iter().map(|v| *v >= HIGH_COST).collect();
    let observed: Vec<bool> = m.data.iter().map(|v| *v >= 0).collect();
    let rays = info.width as usize;
    let visible = visible_cells(&grid, &map_from_odom, &geometry, &cameras, hfov, rays, VISIBLE_RANGE_M);
    let score = score_masks(&grid, &high, &observed, &map_from_odom, &geometry, Some(&visible));
    Ok(LogScore {
        log: log.to_path_buf(),
        world: world_path,
        depth_frames: rec.depth_stamps.len(),
        depth_pixels: rec.depth_pixels,
        kept_pixels: rec.kept_pixels,
        score,
    })
}

/// The table `navid costmap score` prints: one row per log, then all logs pooled.
pub fn table(scores: &[LogScore]) -> String {
    let mut out = String::from(
        "| log | depth frames | pixels kept | true obstacle cells | detected | high-cost cells | in truly free space |\n|---|---|---|---|---|---|---|\n",
    );
    let row = |name: &str, frames: usize, kept: f64, s: &GeometryScore| {
        format!(
            "| {name} | {frames} | {:.1} % | {} | {:.1} % | {} | {:.1} % |\n",
            100.0 * kept,
            s.true_obstacle_cells,
            100.0 * s.detected_share,
            s.obstacle_cells,
            100.0 * s.false_share
        )
    };
    for s in scores {
        out += &row(&s.log.display().to_string(), s.depth_frames, s.kept_share(), &s.score);
    }
    let pixels: usize = scores.iter().map(|s| s.depth_pixels).sum();
    let kept: usize = scores.iter().map(|s| s.kept_pixels).sum();
    let frames: usize = scores.iter().map(|s| s.depth_frames).sum();
    let pooled = GeometryScore::pooled(scores.iter().map(|s| &s.score));
    out += &row(&format!("**all {} logs**", scores.len()), frames, kept as f64 / pixels.max(1) as f64, &pooled);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A room 10 m across with a wall across it at x = 5 (y from 0 to 10).
    const WORLD: &str = r#"
name: t
kind: indoor
bounds: {min: [0, 0], max: [10, 10]}
materials:
  plaster: {kind: plaster, color: [0.8, 0.8, 0.8]}
floor: {material: plaster}
ceiling: {height: 2.5, material: plaster}
walls:
  - {points: [[5, 0], [5, 10]], height: 2.5, material: plaster}
"#;

    #[test]
    fn the_camera_sees_up_to_the_first_solid_within_its_field_of_view() {
        let world = navid_sim::World::from_yaml(WORLD, "mem").expect("world");
        let geometry = SceneGeometry::new(&world);
        // A 10 m grid in odom, odom 1 m right of map.
        let grid = CostGrid::new(0.05, [-1.0, 0.0], 200, 200, vec![0.0; 40_000], 0.0).expect("grid");
        let map_from_odom = Isometry3::translation(1.0, 0.0, 0.0);
        let camera = [[2.0, 5.0, 0.0]];
        let seen = visible_cells(&grid, &map_from_odom, &geometry, &camera, std::f64::consts::FRAC_PI_2, 160, 8.0);
        // The map point (x, y) is odom (x − 1, y).
        let at = |x: f64, y: f64| grid.cell_of([x - 1.0, y]).map(|(i, j)| seen[j * grid.width + i]).expect("in grid");
        assert!(at(3.0, 5.0) && at(4.8, 5.0), "in front of the wall");
        assert!(at(4.95, 5.0), "the wall's face, within two cells past the hit");
        assert!(!at(5.5, 5.0) && !at(7.0, 5.0), "behind the wall");
        assert!(at(4.5, 7.0) && !at(2.5, 7.0), "45° left is the edge of the view");
        assert!(!at(1.0, 5.0), "behind the camera");
    }

    #[test]
    fn pooled_scores_are_the_shares_of_the_summed_counts() {
        let a = GeometryScore {
            true_obstacle_cells: 100,
            detected_cells: 90,
            detected_share: 0.9,
            obstacle_cells: 50,
            false_cells: 5,
            false_share: 0.1,
        };
        let b = GeometryScore {
            true_obstacle_cells: 300,
            detected_cells: 150,
            detected_share: 0.5,
            obstacle_cells: 150,
            false_cells: 45,
            false_share: 0.3,
        };
        let p = GeometryScore::pooled([&a, &b]);
        assert_eq!((p.true_obstacle_cells, p.detected_cells, p.obstacle_cells, p.false_cells), (400, 240, 200, 50));
        assert!((p.detected_share - 0.6).abs() < 1e-12 && (p.false_share - 0.25).abs() < 1e-12);
    }

    #[test]
    fn a_log_without_a_world_is_refused_by_name() {
        let dir = tempfile::tempdir().expect("dir");
        let log = dir.path().join("run.mcap");
        let e = score_log(&log, None).expect_err("no world.yaml beside it").to_string();
        assert!(e.contains("world.yaml") && e.contains("--world"), "{e}");
    }
}
