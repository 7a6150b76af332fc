//! How well an image-goal run's localisation held, from its log and its topological map: each
//! /topomap/closest_node against the node whose map pose (topomap.yaml) is nearest the robot's
//! true pose at that moment (position and heading, as the oracle localiser matches them), how far the robot strayed from the route, and how far along the
//! route it truly got. The map poses come from the simulator's ground truth, so this scores
//! simulator runs only.

use std::path::Path;

use anyhow::{bail, Context, Result};
use navid_bag::Bag;
use navid_core::topomap::nearest_node;
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::std_msgs::UInt32;
use navid_topomap_node::map::{TopoMap, INDEX_FILE};
use serde::{Deserialize, Serialize};

/// A declared node this many nodes from the true one still counts as localised.
pub const NODE_TOLERANCE: usize = 1;
/// A node counts as reached once the true pose came this close to its map pose.
pub const NODE_REACH_M: f64 = 1.0;
/// Seconds between the samples of [`LocalisationScore::timeline`].
const TIMELINE_PERIOD_S: f64 = 1.0;

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct LocalisationScore {
    /// Frames localised (/topomap/closest_node messages).
    pub frames: usize,
    /// Of those, the declared node within [`NODE_TOLERANCE`] of the true one.
    pub within_one_node: usize,
    /// Mean |declared − true| in nodes.
    pub mean_node_error: f64,
    /// The farthest the true pose got from the route (the polyline through the map poses).
    pub max_route_distance_m: f64,
    /// The map's last node, which the run is sent to.
    pub goal_node: usize,
    /// The farthest node along the route the robot truly came within `NODE_REACH_M` of.
    pub furthest_true_node: usize,
    /// Every `TIMELINE_PERIOD_S`: the declared node, the true node and the distance from the route.
    pub timeline: Vec<NodeSample>,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct NodeSample {
    pub t_s: f64,
    pub declared: usize,
    pub truth: usize,
    pub route_distance_m: f64,
}

impl LocalisationScore {
    /// The share of frames localised within one node (1 without frames: nothing went wrong).
    pub fn within_one_node_share(&self) -> f64 {
        if self.frames == 0 {
            1.0
        } else {
            self.within_one_node as f64 / self.frames as f64
        }
    }
}

/// The map poses [x, y, yaw] of a map folder's topomap.yaml, in node order.
pub fn map_poses(topomap_dir: &Path) -> Result<Vec<[f64; 3]>> {
    let map = TopoMap::load_index(topomap_dir)?;
    map.map_poses().map_err(|i| {
        anyhow::anyhow!(
            "{}: node {i} has no map pose (a map built from a simulator log has them)",
            topomap_dir.join(INDEX_FILE).display()
        )
    })
}

/// Distance from `p` to the polyline through `points`.
fn polyline_distance(points: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let segment = |a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
        (a[0] + t * dx - p[0]).hypot(a[1] + t * dy - p[1])
    };
    match points {
        [] => f64::INFINITY,
        [only] => (only[0] - p[0]).hypot(only[1] - p[1]),
        _ => points.windows(2).map(|w| segment(w[0], w[1])).fold(f64::INFINITY, f64::min),
    }
}

/// Score the localisation of the run in `bag` against the map in `topomap_dir`.
pub fn score(bag: &Path, topomap_dir: &Path) -> Result<LocalisationScore> {
    let poses_of_nodes = map_poses(topomap_dir)?;
    let nodes: Vec<[f64; 2]> = poses_of_nodes.iter().map(|p| [p[0], p[1]]).collect();
    let bag_file = Bag::open(bag).with_context(|| format!("opening {}", bag.display()))?;
    // Both on log time: the closest node has no stamp, and log time is one clock for both.
    let mut poses: Vec<(u64, [f64; 3])> = Vec::new();
    let mut declared: Vec<(u64, usize)> = Vec::new();
    bag_file.scan(|channel, msg| match channel.topic.as_str() {
        "/sim/pose" => {
            if let Ok(p) = from_cdr::<PoseStamped>(msg.data) {
                poses.push((msg.log_time, [p.pose.position.x, p.pose.position.y, p.pose.orientation.yaw()]));
            }
        }
        "/topomap/closest_node" => {
            if let Ok(n) = from_cdr::<UInt32>(msg.data) {
                declared.push((msg.log_time, n.data as usize));
            }
        }
        _ => {}
    });
    if poses.is_empty() {
        bail!("{}: no /sim/pose (a run recorded from the simulator is needed)", bag.display());
    }
    poses.sort_by_key(|p| p.0);
    declared.sort_by_key(|d| d.0);
    let true_node = |p: [f64; 3]| nearest_node(&poses_of_nodes, nodes.len(), p).unwrap_or(0);
    let xy = |p: &[f64; 3]| [p[0], p[1]];
    let max_route_distance_m = poses.iter().map(|(_, p)| polyline_distance(&nodes, xy(p))).fold(0.0, f64::max);
    let reached = |n: &[f64; 2]| poses.iter().any(|(_, p)| (p[0] - n[0]).hypot(p[1] - n[1]) <= NODE_REACH_M);
    let furthest_true_node = nodes.iter().rposition(reached).unwrap_or(0);
    let (t0, mut next_sample) = (poses[0].0, 0.0);
    let (mut within, mut error_sum, mut timeline) = (0usize, 0usize, Vec::new());
    for &(t, node) in &declared {
        // The last true pose at or before the frame (the first one before any).
        let i = poses.partition_point(|p| p.0 <= t).saturating_sub(1);
        let position = poses[i].1;
        let truth = true_node(position);
        let error = node.abs_diff(truth);
        within += usize::from(error <= NODE_TOLERANCE);
        error_sum += error;
        let t_s = t.saturating_sub(t0) as f64 * 1e-9;
        if t_s >= next_sample {
            let route_distance_m = polyline_distance(&nodes, xy(&position));
            timeline.push(NodeSample { t_s, declared: node, truth, route_distance_m });
            next_sample = t_s + TIMELINE_PERIOD_S;
        }
    }
    Ok(LocalisationScore {
        frames: declared.len(),
        within_one_node: within,
        mean_node_error: if declared.is_empty() { 0.0 } else { error_sum as f64 / declared.len() as f64 },
        max_route_distance_m,
        goal_node: nodes.len().saturating_sub(1),
        furthest_true_node,
        timeline,
    })
}

pub fn text(s: &LocalisationScore) -> String {
    format!(
        "localisation: {} of {} frames within {NODE_TOLERANCE} node of the truth ({:.0} %), mean error {:.1} nodes; at most {:.2} m from the route; came within {NODE_REACH_M} m of node {} of {}\n",
        s.within_one_node,
        s.frames,
        100.0 * s.within_one_node_share(),
        s.mean_node_error,
        s.max_route_distance_m,
        s.furthest_true_node,
        s.goal_node
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_bag::{BagWriter, WriterOptions};
    use navid_msgs::builtin_interfaces::Time;
    use navid_msgs::geometry_msgs::{Point, Pose};
    use navid_msgs::std_msgs::Header;

    /// A map of 5 nodes 1 m apart along x.
    fn map(dir: &Path) {
        let nodes: Vec<_> = (0..5)
            .map(|i| navid_topomap_node::TopoNode {
                image: format!("{i}.png"),
                stamp_s: i as f64,
                odom: None,
                map: Some([i as f64, 0.0, 0.0]),
            })
            .collect();
        let m = TopoMap { version: 1, source: "test".into(), dt_s: 1.0, nodes };
        std::fs::write(dir.join(INDEX_FILE), serde_yaml::to_string(&m).expect("yaml")).expect("write");
    }

    #[test]
    fn declared_nodes_are_scored_against_the_node_nearest_the_true_pose() {
        let dir = tempfile::tempdir().expect("tempdir");
        map(dir.path());
        let bag = dir.path().join("run.mcap");
        let mut w = BagWriter::create(&bag, &WriterOptions::default()).expect("bag");
        let pose = w.add_channel_for::<PoseStamped>("/sim/pose", &[]).expect("channel");
        let closest = w.add_channel_for::<UInt32>("/topomap/closest_node", &[]).expect("channel");
        // The robot drives 0.05 → 3.05 m along x, 0.5 m off the route at the end; the localiser says
        // node 0 throughout.
        for i in 0..=30 {
            let t = Time::from_secs_f64(i as f64 * 0.1);
            let y = if i > 25 { 0.5 } else { 0.0 };
            let msg = PoseStamped {
                header: Header::new(t, "map"),
                pose: Pose { position: Point { x: 0.05 + i as f64 * 0.1, y, z: 0.0 }, ..Default::default() },
            };
            let ns = t.to_nanos() as u64;
            w.write(pose, ns, ns, &msg).expect("write");
            w.write(closest, ns, ns, &UInt32 { data: 0 }).expect("write");
        }
        w.finish().expect("finish");
        let s = score(&bag, dir.path()).expect("score");
        assert_eq!(s.frames, 31);
        // Truly nearest node 0 or 1 up to x = 1.5 m (x ≤ 1.45): 15 frames.
        assert_eq!(s.within_one_node, 15, "{s:?}");
        assert!((s.max_route_distance_m - 0.5).abs() < 1e-9);
        assert_eq!((s.goal_node, s.furthest_true_node), (4, 3));
        assert_eq!(s.timeline.len(), 4, "one sample a second over 3 s");
        assert_eq!(s.timeline[3].truth, 3);
        assert!(text(&s).contains("15 of 31 frames"));
    }

    #[test]
    fn a_map_without_map_poses_is_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let m = TopoMap {
            version: 1,
            source: "log".into(),
            dt_s: 1.0,
            nodes: vec![navid_topomap_node::TopoNode { image: "0.png".into(), stamp_s: 0.0, odom: None, map: None }],
        };
        std::fs::write(dir.path().join(INDEX_FILE), serde_yaml::to_string(&m).expect("yaml")).expect("write");
        let e = map_poses(dir.path()).expect_err("no map poses");
        assert!(format!("{e:#}").contains("no map pose"), "{e:#}");
    }
}
