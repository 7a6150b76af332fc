//! `navid costmap replay`: a log's depth images (ground-truth `/sim/depth`, or a depth node's
//! `/depth/image`) and odometry through navid_core's TSDF and cost grid, offline, with a picture
//! and a score against the world's true geometry. The camera mounting comes from the log's
//! `/tf_static` (base_link → … → the depth image's frame), the robot pose from `/odom`.

use std::path::Path;

use anyhow::{bail, Context, Result};
use nalgebra::Isometry3;
use navid_bag::Bag;
use navid_core::camera::planar;
use navid_core::costmap::Occupancy;
use navid_core::local_map::{Fusion, LocalMap};
use navid_core::pose_track::PoseTrack;
use navid_core::{CostGrid, CostmapConfig, PinholeCamera, TsdfConfig};
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::TransformStamped;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::tf::TfTree;
use navid_sim::SceneGeometry;
use serde::Serialize;

pub struct ReplayOptions {
    pub depth_topic: String,
    pub camera_info_topic: String,
    pub tsdf: TsdfConfig,
    pub costmap: CostmapConfig,
    /// Stop after the depth frame at or after this log time (seconds from the first).
    pub until_s: Option<f64>,
    /// A fresh TSDF for every frame (the reference implementation's per-frame map).
    pub single_frame: bool,
}

pub struct ReplayResult {
    pub grid: CostGrid,
    pub occupancy: Occupancy,
    /// Pose of the odom frame in the map (from `/tf_static`), for comparing with the world.
    pub map_from_odom: Isometry3<f64>,
    /// Robot (x, y, yaw) in odom at the last frame.
    pub robot: [f64; 3],
    pub frames: usize,
    pub invalid_pixels: usize,
    pub integrate_ms: Vec<f64>,
    pub grid_ms: Vec<f64>,
}

/// The `tsdf:` and `costmap:` sections of a costmap_node parameters file (plain, or under
/// `costmap_node: ros__parameters:`); missing keys keep their defaults.
pub fn configs_from_params_file(path: &Path) -> Result<(TsdfConfig, CostmapConfig)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut doc: serde_yaml::Value =
        serde_yaml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if let Some(inner) = doc.get("costmap_node").and_then(|n| n.get("ros__parameters")) {
        doc = inner.clone();
    }
    fn section<T: Default + serde::de::DeserializeOwned>(doc: &serde_yaml::Value, key: &str, path: &Path) -> Result<T> {
        match doc.get(key) {
            None | Some(serde_yaml::Value::Null) => Ok(T::default()),
            Some(v) => serde_yaml::from_value(v.clone()).with_context(|| format!("{}: {key}", path.display())),
        }
    }
    let tsdf: TsdfConfig = section(&doc, "tsdf", path)?;
    let costmap: CostmapConfig = section(&doc, "costmap", path)?;
    tsdf.validate().map_err(|e| anyhow::anyhow!("{}: tsdf: {e}", path.display()))?;
    Ok((tsdf, costmap))
}

pub fn replay(bag_path: &Path, opts: &ReplayOptions) -> Result<ReplayResult> {
    opts.costmap.validate().map_err(anyhow::Error::msg)?;
    let bag = Bag::open(bag_path)?;
    let mut depth: Vec<(f64, Image)> = Vec::new();
    let mut info: Option<CameraInfo> = None;
    let mut odom = Vec::new();
    let mut statics: Vec<TransformStamped> = Vec::new();
    let mut undecodable = 0usize;
    bag.scan(|channel, msg| {
        let topic = channel.topic.as_str();
        if topic == opts.depth_topic {
            match from_cdr::<Image>(msg.data) {
                Ok(img) => depth.push((img.header.stamp.to_secs_f64(), img)),
                Err(_) => undecodable += 1,
            }
        } else if topic == opts.camera_info_topic {
            if info.is_none() {
                info = from_cdr::<CameraInfo>(msg.data).ok();
            }
        } else if topic == "/odom" {
            match from_cdr::<Odometry>(msg.data) {
                Ok(o) => {
                    let p = &o.pose.pose;
                    odom.push((o.header.stamp.to_secs_f64(), [p.position.x, p.position.y, p.orientation.yaw()]));
                }
                Err(_) => undecodable += 1,
            }
        } else if topic == "/tf_static" {
            match from_cdr::<TFMessage>(msg.data) {
                Ok(m) => statics.extend(m.transforms),
                Err(_) => undecodable += 1,
            }
        }
    });
    if depth.is_empty() {
        bail!("{}: no depth images on {}", bag_path.display(), opts.depth_topic);
    }
    let info = info.with_context(|| format!("{}: no CameraInfo on {}", bag_path.display(), opts.camera_info_topic))?;
    if odom.len() < 2 {
        bail!("{}: needs /odom", bag_path.display());
    }
    let odom = PoseTrack::new(odom);
    let mut tf = TfTree::default();
    tf.add(&statics);
    let depth_frame = depth[0].1.header.frame_id.clone();
    let base_from_optical = tf
        .lookup("base_link", &depth_frame)
        .with_context(|| format!("{}: /tf_static does not connect base_link to {depth_frame}", bag_path.display()))?;
    let map_from_odom = tf.lookup("map", "odom").unwrap_or_else(Isometry3::identity);
    let cam = PinholeCamera::from_k(&info.k, info.width, info.height)?;
    depth.sort_by(|a, b| a.0.total_cmp(&b.0));
    let t0 = depth[0].0;
    let fusion = if opts.single_frame { Fusion::SingleFrame } else { Fusion::Fused };
    let mut map = LocalMap::new(opts.tsdf.clone(), opts.costmap.clone(), fusion).map_err(anyhow::Error::msg)?;
    let (mut frames, mut invalid, mut robot) = (0usize, 0usize, [0.0; 3]);
    let (mut integrate_ms, mut grid_ms) = (Vec::new(), Vec::new());
    let mut last_grid = None;
    for (t, img) in &depth {
        if opts.until_s.is_some_and(|u| t - t0 > u + 1e-9) {
            break;
        }
        let Some(pose) = odom.at(*t) else { continue };
        if img.encoding != "32FC1" {
            bail!("{}: depth encoding {} (expected 32FC1)", bag_path.display(), img.encoding);
        }
        let values = img
            .to_pixel_buffer()
            .and_then(|b| b.to_f32())
            .with_context(|| format!("{}: the depth image at {t:.2} s", bag_path.display()))?;
        let cam_here =
            if img.width != cam.width || img.height != cam.height { cam.scaled_to(img.width, img.height) } else { cam };
        let started = std::time::Instant::now();
        let odom_from_optical = planar(pose[0], pose[1], pose[2]) * base_from_optical;
        let stats =
            map.integrate(&values, &cam_here, &odom_from_optical, [pose[0], pose[1]]).map_err(anyhow::Error::msg)?;
        integrate_ms.push(started.elapsed().as_secs_f64() * 1e3);
        let started = std::time::Instant::now();
        let (grid, occ) = map.grid([pose[0], pose[1]]);
        grid_ms.push(started.elapsed().as_secs_f64() * 1e3);
        last_grid = Some((grid, occ));
        invalid += stats.invalid;
        frames += 1;
        robot = pose;
    }
    let (grid, occupancy) = last_grid.context("no depth frame had odometry around its stamp")?;
    Ok(ReplayResult { grid, occupancy, map_from_odom, robot, frames, invalid_pixels: invalid, integrate_ms, grid_ms })
}

/// How the obstacle cells of a replay compare with the world's geometry.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct GeometryScore {
    /// Truly occupied cells with an observed cell within 2 cells.
    pub true_obstacle_cells: usize,
    /// Those with an obstacle cell within 2 cells, and their share.
    pub detected_cells: usize,
    pub detected_share: f64,
    /// Obstacle cells of the map.
    pub obstacle_cells: usize,
    /// Those whose centre is truly free by more than 2 cells, and their share.
    pub false_cells: usize,
    pub false_share: f64,
}

impl GeometryScore {
    /// Scores pooled over several maps: the shares of the summed counts.
    pub fn pooled<'a>(scores: impl IntoIterator<Item = &'a GeometryScore>) -> GeometryScore {
        let (mut t, mut d, mut o, mut f) = (0, 0, 0, 0);
        for s in scores {
            (t, d, o, f) = (t + s.true_obstacle_cells, d + s.detected_cells, o + s.obstacle_cells, f + s.false_cells);
        }
        GeometryScore::from_counts(t, d, o, f)
    }

    fn from_counts(true_cells: usize, detected: usize, obstacle_cells: usize, false_cells: usize) -> GeometryScore {
        GeometryScore {
            true_obstacle_cells: true_cells,
            detected_cells: detected,
            detected_share: detected as f64 / true_cells.max(1) as f64,
            obstacle_cells,
            false_cells,
            false_share: false_cells as f64 / obstacle_cells.max(1) as f64,
        }
    }
}

/// `other`'s observed mask on `grid`'s cells (false where `other` has no cell): what a map from
/// ground-truth depth of the same log saw, for [`score_masks`]' `visible`.
pub fn observed_on(grid: &CostGrid, other: &ReplayResult) -> Vec<bool> {
    let mut mask = vec![false; grid.width * grid.height];
    for j in 0..grid.height {
        for i in 0..grid.width {
            mask[j * grid.width + i] = other
                .grid
                .cell_of(grid.cell_center(i, j))
                .is_some_and(|(a, b)| other.occupancy.observed[b * other.grid.width + a]);
        }
    }
    mask
}

fn near(mask: &[bool], n: usize, i: usize, j: usize, r: i64) -> bool {
    (-r..=r).any(|dj| {
        (-r..=r).any(|di| {
            let (a, b) = (i as i64 + di, j as i64 + dj);
            a >= 0 && b >= 0 && (a as usize) < n && (b as usize) < n && mask[b as usize * n + a as usize]
        })
    })
}

pub fn score(result: &ReplayResult, geometry: &SceneGeometry) -> GeometryScore {
    let occ = &result.occupancy;
    score_masks(&result.grid, &occ.obstacle, &occ.observed, &result.map_from_odom, geometry, None)
}

/// The score of any obstacle mask (`high`: obstacle or high-cost cells) with its observed mask,
/// on `grid`'s cells (odom frame; `map_from_odom` places them in the world). With `visible` (a
/// mask on `grid`'s cells of where the true camera saw space: [`observed_on`] a map from
/// ground-truth depth of the same log, or `costmap_score`'s ray cast through the world), a high
/// cell counts at all only where it is set: surfaces that noisy depth puts behind walls are then
/// neither right nor wrong.
pub fn score_masks(
    grid: &CostGrid,
    high: &[bool],
    observed: &[bool],
    map_from_odom: &Isometry3<f64>,
    geometry: &SceneGeometry,
    visible: Option<&[bool]>,
) -> GeometryScore {
    let (w, h) = (grid.width, grid.height);
    let n = w.max(h);
    debug_assert_eq!(w, h, "navid's grids are square");
    let mut truth = vec![false; w * h];
    let mut clearance = vec![0.0f32; w * h];
    for j in 0..h {
        for i in 0..w {
            let c = grid.cell_center(i, j);
            let p = map_from_odom * nalgebra::Point3::new(c[0], c[1], 0.0);
            let d = geometry.clearance(p.x as f32, p.y as f32);
            clearance[j * w + i] = d;
            truth[j * w + i] = d <= 0.0;
        }
    }
    let two = 2.0 * grid.resolution_m as f32;
    let (mut true_cells, mut detected, mut obstacle_cells, mut false_cells) = (0, 0, 0, 0);
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            if truth[k] && near(observed, n, i, j, 2) {
                true_cells += 1;
                detected += usize::from(near(high, n, i, j, 2));
            }
            if high[k] && visible.is_none_or(|v| v[k]) {
                obstacle_cells += 1;
                false_cells += usize::from(clearance[k] > two);
            }
        }
    }
    GeometryScore::from_counts(true_cells, detected, obstacle_cells, false_cells)
}

/// The cost grid as a picture: cost from white (0) to dark red (max), unobserved in grey,
/// true obstacles (when given) outlined in blue and obstacle cells in truly free space in orange,
/// the robot as a green dot; north up.
pub fn picture(result: &ReplayResult, geometry: Option<&SceneGeometry>, max_cost: f32) -> image::RgbImage {
    let g = &result.grid;
    let n = g.width;
    let mut img = image::RgbImage::new(n as u32, n as u32);
    for j in 0..n {
        for i in 0..n {
            let k = j * n + i;
            let c = (g.cells[k] / max_cost.max(1e-6)).clamp(0.0, 1.0);
            let mut px = if result.occupancy.observed[k] {
                [255, (255.0 * (1.0 - c)) as u8, (255.0 * (1.0 - c)) as u8]
            } else {
                let v = (200.0 - 80.0 * c) as u8;
                [v, v, v]
            };
            if let Some(geo) = geometry {
                let ctr = g.cell_center(i, j);
                let p = result.map_from_odom * nalgebra::Point3::new(ctr[0], ctr[1], 0.0);
                let d = geo.clearance(p.x as f32, p.y as f32);
                if d <= 0.0 && d > -(g.resolution_m as f32) * 1.5 {
                    px = [40, 80, 230];
                } else if result.occupancy.obstacle[k] && d > 2.0 * g.resolution_m as f32 {
                    // An obstacle cell in truly free space (what the score counts as false).
                    px = [250, 160, 0];
                }
            }
            img.put_pixel(i as u32, (n - 1 - j) as u32, image::Rgb(px));
        }
    }
    if let Some((ri, rj)) = g.cell_of([result.robot[0], result.robot[1]]) {
        for dj in -3i64..=3 {
            for di in -3i64..=3 {
                let (a, b) = (ri as i64 + di, rj as i64 + dj);
                if di * di + dj * dj <= 9 && a >= 0 && b >= 0 && (a as usize) < n && (b as usize) < n {
                    img.put_pixel(a as u32, (n - 1 - b as usize) as u32, image::Rgb([20, 160, 60]));
                }
            }
        }
    }
    img
}
