//! `navid topomap build`: a topological map from a log — the first camera frame at or after
//! every `dt` seconds of log time, and the log's last frame (where the drive ended: the goal
//! image), with the robot's odometry pose (and the simulator's ground truth, when logged) at its
//! stamp.

use std::path::Path;

use anyhow::{bail, Context, Result};
use navid_bag::Bag;
use navid_core::pose_track::PoseTrack;
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::{CompressedImage, Image};
use navid_sim::episode::{run_route, EpisodeConfig, EpisodeSummary, ImageFormat, WorldContext};
use navid_sim::expert::Perturbations;
use navid_sim::{Pose2, World};
use navid_topomap_node::map::{image_name, NodeImage, TopoMap, TopoNode};

/// How close to its goal a mapped route drive ends (m). The map's goal image is taken there,
/// so it must lie well inside the evaluation's 0.5 m success radius: with the expert's 0.3 m
/// of the datasets, the last node of a 1 s map lay 0.27–0.70 m from the goal.
pub const ROUTE_GOAL_TOLERANCE_M: f64 = 0.1;

/// Drive `start` → `goal` in `world_path` with the expert, without perturbations or domain
/// randomisation (a clean route to map), to within `ROUTE_GOAL_TOLERANCE_M` of the goal, and
/// record it to `bag` (JPEG camera, odometry, ground truth). Fails when the expert finds no
/// route or does not arrive.
pub fn record_expert_route(
    world_path: &Path,
    start: [f64; 3],
    goal: [f64; 2],
    seed: u64,
    bag: &Path,
) -> Result<EpisodeSummary> {
    let world = World::load(world_path).with_context(|| format!("loading {}", world_path.display()))?;
    let config = EpisodeConfig {
        sim: navid_sim::sim::SimConfig { randomisation: None, ..Default::default() },
        image_format: ImageFormat::Jpeg,
        depth_every: 0,
        perturbations: Perturbations::NONE,
        goal_tolerance_m: ROUTE_GOAL_TOLERANCE_M,
        ..Default::default()
    };
    let context = WorldContext::new(&world, &config);
    let start_pose = Pose2::new(start[0], start[1], start[2]);
    let episode = run_route(&context, &config, seed, start_pose, goal, bag)?;
    if !episode.success {
        bail!("the expert did not reach ({}, {}) from ({}, {})", goal[0], goal[1], start[0], start[1]);
    }
    Ok(episode)
}

/// The ground-truth track (/sim/pose, map) of a recorded drive, in time order.
pub fn ground_truth_track(bag_path: &Path) -> Result<Vec<[f64; 2]>> {
    let bag = Bag::open(bag_path).with_context(|| format!("opening {}", bag_path.display()))?;
    let mut track = Vec::new();
    bag.scan(|channel, msg| {
        if channel.topic == "/sim/pose" {
            if let Ok(p) = from_cdr::<PoseStamped>(msg.data) {
                track.push((p.header.stamp.to_secs_f64(), [p.pose.position.x, p.pose.position.y]));
            }
        }
    });
    if track.is_empty() {
        bail!("{}: no /sim/pose", bag_path.display());
    }
    track.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(track.into_iter().map(|(_, p)| p).collect())
}

pub struct BuildOptions<'a> {
    pub camera_topic: &'a str,
    pub odom_topic: &'a str,
    pub dt_s: f64,
}

/// Camera frames of a log as (stamp, RGB8), from a raw or a compressed topic.
pub fn camera_frames(bag: &Bag, topic: &str) -> Result<Vec<(f64, NodeImage)>> {
    let compressed = format!("{}/compressed", topic.trim_end_matches('/'));
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    bag.scan(|channel, msg| {
        let decoded = if channel.topic == topic {
            from_cdr::<Image>(msg.data)
                .map_err(|e| e.to_string())
                .and_then(|i| Ok((i.header.stamp, i.to_pixel_buffer().map_err(|e| e.to_string())?)))
        } else if channel.topic == compressed {
            from_cdr::<CompressedImage>(msg.data)
                .map_err(|e| e.to_string())
                .and_then(|c| Ok((c.header.stamp, c.decode().map_err(|e| e.to_string())?)))
        } else {
            return;
        };
        match decoded.and_then(|(stamp, px)| Ok((stamp, px.to_rgb8().map_err(|e| e.to_string())?, px))) {
            Ok((stamp, rgb, px)) => {
                frames.push((stamp.to_secs_f64(), NodeImage { width: px.width, height: px.height, rgb }))
            }
            Err(e) => errors.push(e),
        }
    });
    if let Some(e) = errors.first() {
        bail!("{} undecodable camera frames, first: {e}", errors.len());
    }
    frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(frames)
}

/// The frames that become nodes, by index into `stamps` (in time order): the first frame at or
/// after every `dt_s` of log time from the first one, and the last frame (the end of the drive,
/// which is the goal of a route; before, the goal image could lie up to `dt_s` of driving short
/// of it).
pub fn node_frames(stamps: impl Iterator<Item = f64>, dt_s: f64) -> Vec<usize> {
    let mut picked = Vec::new();
    let mut next_tick = f64::NEG_INFINITY;
    let mut last = None;
    for (k, stamp) in stamps.enumerate() {
        last = Some(k);
        if next_tick == f64::NEG_INFINITY {
            next_tick = stamp;
        }
        if stamp + 1e-9 < next_tick {
            continue;
        }
        next_tick += dt_s * ((stamp - next_tick) / dt_s).floor().max(0.0) + dt_s;
        picked.push(k);
    }
    if let Some(k) = last.filter(|k| picked.last() != Some(k)) {
        picked.push(k);
    }
    picked
}

pub fn build_from_bag(bag_path: &Path, out: &Path, opts: &BuildOptions) -> Result<TopoMap> {
    if !(opts.dt_s > 0.0 && opts.dt_s.is_finite()) {
        bail!("--dt must be positive, got {}", opts.dt_s);
    }
    let bag = Bag::open(bag_path).with_context(|| format!("opening {}", bag_path.display()))?;
    let frames = camera_frames(&bag, opts.camera_topic).with_context(|| format!("reading {}", bag_path.display()))?;
    if frames.is_empty() {
        bail!("{}: no camera frames on {} (or its /compressed)", bag_path.display(), opts.camera_topic);
    }
    let (mut odom, mut truth) = (Vec::new(), Vec::new());
    bag.scan(|channel, msg| {
        if channel.topic == opts.odom_topic {
            if let Ok(o) = from_cdr::<Odometry>(msg.data) {
                let p = o.pose.pose;
                odom.push((o.header.stamp.to_secs_f64(), [p.position.x, p.position.y, p.orientation.yaw()]));
            }
        } else if channel.topic == "/sim/pose" {
            if let Ok(p) = from_cdr::<PoseStamped>(msg.data) {
                let q = p.pose;
                truth.push((p.header.stamp.to_secs_f64(), [q.position.x, q.position.y, q.orientation.yaw()]));
            }
        }
    });
    let (odom, truth) = (PoseTrack::new(odom), PoseTrack::new(truth));
    let pose = |track: &PoseTrack, t: f64| (!track.is_empty()).then(|| track.at_clamped(t));
    let mut nodes = Vec::new();
    let mut images = Vec::new();
    let mut picked = node_frames(frames.iter().map(|f| f.0), opts.dt_s).into_iter().peekable();
    for (k, (stamp, image)) in frames.into_iter().enumerate() {
        if picked.next_if_eq(&k).is_none() {
            continue;
        }
        nodes.push(TopoNode {
            image: image_name(nodes.len()),
            stamp_s: stamp,
            odom: pose(&odom, stamp),
            map: pose(&truth, stamp),
        });
        images.push(image);
    }
    let map = TopoMap { version: 1, source: bag_path.display().to_string(), dt_s: opts.dt_s, nodes };
    map.save(out, &images)?;
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_are_the_first_frames_at_or_after_each_tick_and_the_last_frame() {
        let every_quarter: Vec<f64> = (0..13).map(|k| 1.0 + 0.25 * k as f64).collect();
        assert_eq!(node_frames(every_quarter.iter().copied(), 1.0), [0, 4, 8, 12]);
        // The frame at 2.0 s is missing: the next one (2.25 s) stands in, and the grid stays on
        // whole seconds from the first frame (3.0 s is still a node).
        let gap = [1.0, 1.25, 1.5, 1.75, 2.25, 2.5, 2.75, 3.0];
        assert_eq!(node_frames(gap.iter().copied(), 1.0), [0, 4, 7]);
        // A drive that ends between ticks: its last frame is the goal's node too.
        let ends_early = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5];
        assert_eq!(node_frames(ends_early.iter().copied(), 1.0), [0, 4, 6]);
        assert_eq!(node_frames([5.0].into_iter(), 1.0), [0]);
        assert!(node_frames(std::iter::empty(), 1.0).is_empty());
    }
}
