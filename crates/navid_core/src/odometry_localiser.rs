//! Localisation in a topological map by the robot's odometry, the distance head kept as a check.
//!
//! A map built from a log stores each node's odometry pose from the mapping drive. The robot is
//! taken to stand at the start node on its first frame, which anchors its odometry frame to the
//! map's; from then on the closest node is the one nearest the anchored odometry pose, searched
//! within `radius` nodes of the last closest one (so a route that passes one place twice is not
//! confused). The subgoal is the node after the closest, as with the evaluation oracle. With
//! `lost_distance` above 0 the distance head checks the window: when every node of it looks
//! farther than `lost_distance` for `lost_frames` cycles (odometry drifted, or the robot was
//! carried), the next cycle ranks the whole route by the distance head and re-anchors odometry on
//! its best node.
//! Arrival is declared after `arrival_frames` cycles within `arrival_radius_m` of the goal node's
//! pose. With `point_subgoals` the map's poses ahead, in the robot's odometry frame, are given to
//! the planner as point goals: near the goal only (`final`, within `final_approach_m`), or all
//! the way (`all`: the drive repeated from the map, teach and repeat). With `rejoin_off_route_m`
//! the poses ahead are also sent while the robot is that far from the mapped route (an obstacle
//! detour that the image alone does not come back from), until it is back within half of it.

use nalgebra::{Isometry2, Vector2};
use serde::{Deserialize, Serialize};

use crate::checks::{count_within, within, FieldError};
use crate::topomap::{nearest_node, Localisation, RouteWindow};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryLocaliserConfig {
    /// Nodes considered on each side of the last closest node.
    pub radius: usize,
    /// Metres from the goal node's odometry pose within which arrival counts.
    pub arrival_radius_m: f64,
    /// Consecutive cycles within `arrival_radius_m` before arrival is declared.
    pub arrival_frames: usize,
    /// Steps; when the distance head's best node of the window stays above it for `lost_frames`
    /// cycles, the next cycle relocalises over the whole route (0: never).
    pub lost_distance: f64,
    pub lost_frames: usize,
    /// Which of the map's poses ahead go to the planner as point goals.
    pub point_subgoals: PointSubgoals,
    /// With `point_subgoals: final`: metres from the goal node within which it is sent.
    pub final_approach_m: f64,
    /// With `point_subgoals: final`: metres from the mapped route beyond which the poses ahead
    /// are sent until the robot is back within half of it (0: never).
    pub rejoin_off_route_m: f64,
}

/// See [`OdometryLocaliserConfig::point_subgoals`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PointSubgoals {
    /// None: the policy follows the subgoal image all the way.
    Off,
    /// The goal node's pose once the robot is within `final_approach_m` of it.
    #[default]
    Final,
    /// The poses from the subgoal node to the goal, every cycle.
    All,
}

impl Default for OdometryLocaliserConfig {
    fn default() -> Self {
        OdometryLocaliserConfig {
            radius: 4,
            arrival_radius_m: 0.3,
            arrival_frames: 2,
            // Off: with odometry that does not drift, the distance head's re-anchoring put the
            // robot on a wrong node in 20 of 48 quick image runs (README, Evaluation).
            lost_distance: 0.0,
            lost_frames: 8,
            point_subgoals: PointSubgoals::default(),
            final_approach_m: 1.0,
            // 46 of 48 quick image runs reached against 35 without it (README, Evaluation).
            rejoin_off_route_m: 0.75,
        }
    }
}

impl OdometryLocaliserConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        count_within("radius", self.radius, 0, 1000)?;
        within("arrival_radius_m", self.arrival_radius_m, 0.0, 100.0, "m")?;
        count_within("arrival_frames", self.arrival_frames, 1, 1_000_000)?;
        within("lost_distance", self.lost_distance, 0.0, 1e6, "steps (0: never relocalise)")?;
        count_within("lost_frames", self.lost_frames, 1, 1_000_000)?;
        within("final_approach_m", self.final_approach_m, 0.0, 100.0, "m")?;
        within("rejoin_off_route_m", self.rejoin_off_route_m, 0.0, 100.0, "m (0: never)")
    }
}

fn isometry(p: [f64; 3]) -> Isometry2<f64> {
    Isometry2::new(Vector2::new(p[0], p[1]), p[2])
}

fn pose_of(iso: &Isometry2<f64>) -> [f64; 3] {
    [iso.translation.x, iso.translation.y, iso.rotation.angle()]
}

/// Metres from `p` to the segment from `a` to `b`.
fn segment_distance(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a[0] + t * dx - p[0]).hypot(a[1] + t * dy - p[1])
}

#[derive(Clone, Debug)]
pub struct OdometryLocaliser {
    config: OdometryLocaliserConfig,
    /// Every node's odometry pose [x, y, yaw] in the map drive's odometry frame, in route order.
    nodes: Vec<[f64; 3]>,
    goal: usize,
    start: usize,
    /// The map's odometry frame from the robot's; None until the first cycle.
    map_from_odom: Option<Isometry2<f64>>,
    closest: usize,
    reached: bool,
    arrival_run: usize,
    window: RouteWindow,
    /// Whether the robot is off the route and being led back (`rejoin_off_route_m`).
    rejoining: bool,
}

impl OdometryLocaliser {
    /// `nodes`: the map's odometry poses; the robot starts at `start`, the route ends at `goal`.
    pub fn new(config: OdometryLocaliserConfig, nodes: Vec<[f64; 3]>, start: usize, goal: usize) -> OdometryLocaliser {
        let goal = goal.min(nodes.len().saturating_sub(1));
        let start = start.min(goal);
        let window = RouteWindow::new(config.radius, goal, config.lost_distance, config.lost_frames);
        OdometryLocaliser {
            config,
            nodes,
            goal,
            start,
            map_from_odom: None,
            closest: start,
            reached: false,
            arrival_run: 0,
            window,
            rejoining: false,
        }
    }

    /// The nodes the distance head is asked about this cycle: the whole route when relocalising.
    pub fn window(&self) -> std::ops::RangeInclusive<usize> {
        self.window.around(self.closest)
    }

    pub fn relocalisations(&self) -> usize {
        self.window.relocalisations()
    }

    /// The robot's pose in the map's odometry frame, once anchored.
    pub fn map_pose(&self, odom: [f64; 3]) -> Option<[f64; 3]> {
        self.map_from_odom.map(|m| pose_of(&(m * isometry(odom))))
    }

    /// The map's poses [x, y] ahead as point goals in the robot's odometry frame, for
    /// `point_subgoals` (empty: none): from `localisation`'s subgoal to the goal.
    pub fn point_subgoals(&self, odom: [f64; 3], localisation: &Localisation) -> Vec<[f64; 2]> {
        let Some(map_from_odom) = self.map_from_odom else { return Vec::new() };
        let odom_from_map = map_from_odom.inverse();
        let in_odom = |node: &[f64; 3]| {
            let p = odom_from_map * nalgebra::Point2::new(node[0], node[1]);
            [p.x, p.y]
        };
        let goal = self.nodes[self.goal];
        let ahead = || self.nodes[localisation.subgoal.min(self.goal)..=self.goal].iter().map(in_odom).collect();
        if localisation.reached {
            return Vec::new();
        }
        match self.config.point_subgoals {
            PointSubgoals::Off => Vec::new(),
            PointSubgoals::Final => {
                let here = self.map_pose(odom).unwrap_or(goal);
                if (goal[0] - here[0]).hypot(goal[1] - here[1]) <= self.config.final_approach_m {
                    vec![in_odom(&goal)]
                } else if self.rejoining {
                    ahead()
                } else {
                    Vec::new()
                }
            }
            PointSubgoals::All => ahead(),
        }
    }

    /// Whether the robot is being led back to the route (see `rejoin_off_route_m`).
    pub fn rejoining(&self) -> bool {
        self.rejoining
    }

    /// Metres from `pose` to the route's segments on either side of the closest node.
    fn off_route_m(&self, pose: [f64; 3]) -> f64 {
        let (lo, hi) = (self.closest.saturating_sub(1), (self.closest + 1).min(self.goal));
        if lo == hi {
            return segment_distance(pose, self.nodes[lo], self.nodes[lo]);
        }
        (lo..hi).map(|i| segment_distance(pose, self.nodes[i], self.nodes[i + 1])).fold(f64::INFINITY, f64::min)
    }

    /// Anchor odometry so that `odom` is at node `node`'s pose.
    fn anchor(&mut self, node: usize, odom: [f64; 3]) {
        self.map_from_odom = Some(isometry(self.nodes[node]) * isometry(odom).inverse());
        self.closest = node;
    }

    /// One cycle: the robot's odometry pose [x, y, yaw] at the frame, and the distance head's
    /// distances to the nodes of [`Self::window`] (non-finite ones ignored).
    pub fn update(&mut self, odom: [f64; 3], distances: &[(usize, f64)]) -> Localisation {
        let window = self.window();
        let finite = || distances.iter().filter(|(n, d)| window.contains(n) && d.is_finite());
        let relocalised = self.window.begin_cycle();
        if self.map_from_odom.is_none() {
            self.anchor(self.start, odom);
        } else if relocalised {
            let best = finite().min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0))).map(|(n, _)| *n);
            if let Some(node) = best {
                self.anchor(node, odom);
            }
        }
        let pose = self.map_pose(odom).unwrap_or(self.nodes[self.start]);
        // The pose is searched near the last closest node even while relocalising.
        let (lo, hi) = self.window.near(self.closest).into_inner();
        if let Some(i) = nearest_node(&self.nodes[lo..=hi], hi - lo + 1, pose) {
            self.closest = lo + i;
        }
        self.window.end_cycle(finite().map(|(_, d)| *d).min_by(f64::total_cmp));
        let rejoin = self.config.rejoin_off_route_m;
        if rejoin > 0.0 {
            let off = self.off_route_m(pose);
            self.rejoining = if self.rejoining { off > 0.5 * rejoin } else { off > rejoin };
        }
        let g = self.nodes[self.goal];
        let arriving = (g[0] - pose[0]).hypot(g[1] - pose[1]) <= self.config.arrival_radius_m;
        self.arrival_run = if arriving { self.arrival_run + 1 } else { 0 };
        self.reached |= self.arrival_run >= self.config.arrival_frames;
        Localisation {
            closest: self.closest,
            subgoal: (self.closest + 1).min(self.goal),
            reached: self.reached,
            relocalised,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight route along x, one node every 0.3 m.
    fn route(n: usize) -> Vec<[f64; 3]> {
        (0..n).map(|i| [0.3 * i as f64, 0.0, 0.0]).collect()
    }

    /// Distances the distance head would give a robot at node `at`: 3 steps per node.
    fn seen(window: std::ops::RangeInclusive<usize>, at: f64) -> Vec<(usize, f64)> {
        window.map(|n| (n, ((n as f64 - at) * 3.0).abs())).collect()
    }

    #[test]
    fn odometry_in_its_own_frame_is_anchored_at_the_start_node_and_followed() {
        // The robot's odometry starts at (5, 5, π/2), the map's at its node 2: only motion counts.
        let mut l = OdometryLocaliser::new(OdometryLocaliserConfig::default(), route(10), 2, 9);
        let odom = |x: f64| [5.0, 5.0 + x, std::f64::consts::FRAC_PI_2];
        let first = l.update(odom(0.0), &seen(l.window(), 2.0));
        assert_eq!((first.closest, first.subgoal), (2, 3));
        let mid = l.update(odom(0.95), &seen(l.window(), 5.0));
        assert_eq!((mid.closest, mid.subgoal), (5, 6), "0.95 m ahead of node 2 is nearest node 5");
        assert!(!mid.reached);
    }

    #[test]
    fn arrival_needs_the_goal_pose_for_several_cycles() {
        let config = OdometryLocaliserConfig { arrival_frames: 2, arrival_radius_m: 0.3, ..Default::default() };
        let mut l = OdometryLocaliser::new(config, route(4), 0, 3);
        l.update([0.0, 0.0, 0.0], &[]);
        for x in [0.3, 0.5] {
            l.update([x, 0.0, 0.0], &[]);
        }
        assert!(!l.update([0.8, 0.0, 0.0], &[]).reached, "one cycle at the goal is not arrival");
        assert!(l.update([0.85, 0.0, 0.0], &[]).reached);
        assert!(l.update([0.0, 0.0, 0.0], &[]).reached, "arrival stays declared");
    }

    #[test]
    fn a_robot_carried_away_relocalises_by_the_distance_head_and_re_anchors() {
        let config = OdometryLocaliserConfig { lost_distance: 10.0, lost_frames: 3, ..Default::default() };
        let mut l = OdometryLocaliser::new(config, route(30), 0, 29);
        l.update([0.0, 0.0, 0.0], &seen(l.window(), 0.0));
        // Carried to node 20 while odometry stays put: the window's images all look far.
        let mut relocalised_at = None;
        for cycle in 0..6 {
            let out = l.update([0.0, 0.0, 0.0], &seen(l.window(), 20.0));
            if out.relocalised {
                relocalised_at = Some((cycle, out.closest));
                break;
            }
        }
        assert_eq!(relocalised_at, Some((3, 20)), "three lost cycles, then the whole route: node 20");
        assert_eq!(l.relocalisations(), 1);
        // Odometry now counts from node 20: 0.6 m on is node 22.
        assert_eq!(l.update([0.6, 0.0, 0.0], &seen(l.window(), 22.0)).closest, 22);
        // With relocalisation off the localisation stays with odometry.
        let off = OdometryLocaliserConfig { lost_distance: 0.0, ..Default::default() };
        let mut stay = OdometryLocaliser::new(off, route(30), 0, 29);
        for _ in 0..10 {
            assert_eq!(stay.update([0.0, 0.0, 0.0], &seen(stay.window(), 20.0)).closest, 0);
        }
    }

    #[test]
    fn point_subgoals_are_the_maps_poses_ahead_in_the_robots_odometry_frame() {
        // The robot's odometry frame is the map's turned by π/2 and shifted: (x, y) -> (-y, x) + (1, 0).
        let odom_at = |map: [f64; 3]| [1.0 - map[1], map[0], map[2] + std::f64::consts::FRAC_PI_2];
        let nodes = route(10);
        let config = |point_subgoals| OdometryLocaliserConfig { point_subgoals, ..Default::default() };
        let mut all = OdometryLocaliser::new(config(PointSubgoals::All), nodes.clone(), 0, 9);
        let l = all.update(odom_at(nodes[0]), &[]);
        let points = all.point_subgoals(odom_at(nodes[0]), &l);
        assert_eq!(points.len(), 9, "nodes 1 to 9");
        let close = |a: [f64; 2], b: [f64; 3]| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9;
        assert!(close(points[0], odom_at(nodes[1])) && close(points[8], odom_at(nodes[9])), "{points:?}");
        // `final`: nothing until within final_approach_m (1 m) of the goal, then the goal alone.
        let mut last = OdometryLocaliser::new(config(PointSubgoals::Final), nodes.clone(), 0, 9);
        let l = last.update(odom_at(nodes[0]), &[]);
        assert!(last.point_subgoals(odom_at(nodes[0]), &l).is_empty());
        let near = [2.0, 0.0, 0.0];
        let l = last.update(odom_at(near), &[]);
        let points = last.point_subgoals(odom_at(near), &l);
        assert_eq!(points.len(), 1);
        assert!(close(points[0], odom_at(nodes[9])), "{points:?}");
        let mut off = OdometryLocaliser::new(config(PointSubgoals::Off), nodes.clone(), 0, 9);
        let l = off.update(odom_at(near), &[]);
        assert!(off.point_subgoals(odom_at(near), &l).is_empty());
    }

    #[test]
    fn a_robot_off_the_route_gets_the_poses_ahead_until_it_is_back_within_half_the_distance() {
        let config = OdometryLocaliserConfig { rejoin_off_route_m: 0.8, ..Default::default() };
        let mut l = OdometryLocaliser::new(config, route(20), 0, 19);
        let mut at = |x: f64, y: f64| {
            let odom = [x, y, 0.0];
            let out = l.update(odom, &[]);
            (l.rejoining(), l.point_subgoals(odom, &out).len(), out.subgoal)
        };
        assert_eq!(at(0.0, 0.0), (false, 0, 1));
        assert_eq!(at(0.9, 0.7), (false, 0, 4), "0.7 m beside the route is within 0.8 m");
        let (rejoining, points, subgoal) = at(0.9, 0.9);
        assert!(rejoining);
        assert_eq!(points, 19 - subgoal + 1, "the poses from the subgoal to the goal");
        assert!(at(1.2, 0.5).0, "0.5 m is not yet back within 0.4 m");
        assert_eq!(at(1.5, 0.3), (false, 0, 6));
    }

    #[test]
    fn the_search_window_keeps_a_route_that_passes_one_place_twice_apart() {
        // Out along x and back: nodes 0 and 8 share a position, told apart by the window.
        let mut nodes: Vec<[f64; 3]> = (0..5).map(|i| [0.3 * i as f64, 0.0, 0.0]).collect();
        nodes.extend((0..4).rev().map(|i| [0.3 * i as f64, 0.05, 0.0]));
        let mut l = OdometryLocaliser::new(OdometryLocaliserConfig { radius: 2, ..Default::default() }, nodes, 0, 8);
        assert_eq!(l.update([0.0, 0.0, 0.0], &[]).closest, 0);
        assert_eq!(l.update([0.0, 0.04, 0.0], &[]).closest, 0, "node 8 is out of the window");
        assert!(OdometryLocaliserConfig { arrival_frames: 0, ..Default::default() }.validate().is_err());
    }
}
