//! Localisation in a topological map (a route of goal images): NoMaD's rule — look at the nodes
//! within `radius` of the last closest node, take the one with the smallest predicted temporal
//! distance, and aim at the next node once it is closer than `close_threshold` — with two
//! additions against the flicker NoMaD is known for: each node's distance is smoothed over
//! cycles (an exponential average), and a step back along the route is only taken after it wins
//! `backward_confirm` cycles in a row. Arrival can be required to hold for `arrival_frames`
//! cycles under `arrival_threshold`, and when every node of the window looks farther than
//! `lost_distance` for `lost_frames` cycles the robot is taken as lost: the next cycle ranks the
//! whole route and starts again from its best node.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::checks::{check, count_within, within, FieldError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocaliserConfig {
    /// Nodes considered on each side of the last closest node.
    pub radius: usize,
    /// Temporal distance (steps) below which the subgoal moves to the next node.
    pub close_threshold: f64,
    /// Weight of the newest distance in each node's running average (1: no smoothing).
    pub smoothing: f64,
    /// Cycles a node behind the current one must win before the localisation steps back.
    pub backward_confirm: usize,
    /// Consecutive cycles the goal node must be the closest, with its smoothed distance under
    /// `arrival_threshold`, before arrival is declared.
    pub arrival_frames: usize,
    /// Steps; infinite: any distance.
    pub arrival_threshold: f64,
    /// Steps; when the window's best smoothed distance stays above it for `lost_frames` cycles,
    /// the next cycle relocalises over the whole route (0: never).
    pub lost_distance: f64,
    pub lost_frames: usize,
}

impl Default for LocaliserConfig {
    fn default() -> Self {
        LocaliserConfig {
            radius: 4,
            close_threshold: 3.0,
            smoothing: 0.5,
            backward_confirm: 2,
            arrival_frames: 3,
            arrival_threshold: 2.0,
            lost_distance: 10.0,
            lost_frames: 4,
        }
    }
}

impl LocaliserConfig {
    /// Every field in its range; `arrival_threshold` may be infinite (any distance).
    pub fn validate(&self) -> Result<(), FieldError> {
        count_within("radius", self.radius, 0, 1000)?;
        within("close_threshold", self.close_threshold, 0.0, 1e6, "steps")?;
        check(
            self.smoothing > 0.0 && self.smoothing <= 1.0,
            "smoothing",
            self.smoothing,
            "must be above 0 and at most 1",
        )?;
        count_within("backward_confirm", self.backward_confirm, 0, 1_000_000)?;
        count_within("arrival_frames", self.arrival_frames, 1, 1_000_000)?;
        check(
            self.arrival_threshold >= 0.0,
            "arrival_threshold",
            self.arrival_threshold,
            "must be at least 0 steps (.inf: any distance)",
        )?;
        within("lost_distance", self.lost_distance, 0.0, 1e6, "steps (0: never relocalise)")?;
        count_within("lost_frames", self.lost_frames, 1, 1_000_000)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Localisation {
    pub closest: usize,
    pub subgoal: usize,
    /// The goal node is the closest one (and stays reached once it was).
    pub reached: bool,
    /// This cycle ranked the whole route because the robot was lost.
    pub relocalised: bool,
}

/// The nodes searched around the closest one, and the lost rule that widens the search to the
/// whole route: when the window's best distance stays above `lost_distance` (steps; 0: never)
/// for `lost_frames` cycles, the next cycle ranks every node. Shared by both localisers.
#[derive(Clone, Debug)]
pub struct RouteWindow {
    radius: usize,
    goal: usize,
    lost_distance: f64,
    lost_frames: usize,
    /// Consecutive cycles the window looked far off.
    lost_run: usize,
    relocalising: bool,
    relocalisations: usize,
}

impl RouteWindow {
    pub fn new(radius: usize, goal: usize, lost_distance: f64, lost_frames: usize) -> RouteWindow {
        RouteWindow { radius, goal, lost_distance, lost_frames, lost_run: 0, relocalising: false, relocalisations: 0 }
    }

    /// The nodes to evaluate this cycle (inclusive): the whole route when relocalising.
    pub fn around(&self, closest: usize) -> std::ops::RangeInclusive<usize> {
        if self.relocalising {
            return 0..=self.goal;
        }
        self.near(closest)
    }

    /// The nodes within `radius` of `closest` (inclusive), whether relocalising or not.
    pub fn near(&self, closest: usize) -> std::ops::RangeInclusive<usize> {
        closest.saturating_sub(self.radius)..=(closest + self.radius).min(self.goal)
    }

    /// Whether this cycle ranks the whole route (it was lost); counted as a relocalisation.
    pub fn begin_cycle(&mut self) -> bool {
        let relocalising = std::mem::take(&mut self.relocalising);
        self.relocalisations += usize::from(relocalising);
        relocalising
    }

    /// The window's best distance this cycle (None: none seen), for the lost rule.
    pub fn end_cycle(&mut self, best: Option<f64>) {
        let lost = self.lost_distance > 0.0 && best.is_some_and(|d| d > self.lost_distance);
        self.lost_run = if lost { self.lost_run + 1 } else { 0 };
        if self.lost_run >= self.lost_frames {
            self.lost_run = 0;
            self.relocalising = true;
        }
    }

    pub fn relocalisations(&self) -> usize {
        self.relocalisations
    }
}

#[derive(Clone, Debug)]
pub struct Localiser {
    config: LocaliserConfig,
    goal: usize,
    closest: usize,
    smoothed: BTreeMap<usize, f64>,
    backward: Option<(usize, usize)>,
    reached: bool,
    /// Consecutive cycles the arrival rule held.
    arrival_run: usize,
    window: RouteWindow,
}

impl Localiser {
    /// Start at `start` on a route whose last node to reach is `goal`.
    pub fn new(config: LocaliserConfig, start: usize, goal: usize) -> Localiser {
        let window = RouteWindow::new(config.radius, goal, config.lost_distance, config.lost_frames);
        Localiser {
            config,
            goal,
            closest: start.min(goal),
            smoothed: BTreeMap::new(),
            backward: None,
            reached: false,
            arrival_run: 0,
            window,
        }
    }

    /// The nodes to evaluate this cycle (inclusive range): the whole route when relocalising.
    pub fn window(&self) -> std::ops::RangeInclusive<usize> {
        self.window.around(self.closest)
    }

    /// How often the robot was taken as lost and relocalised over the whole route.
    pub fn relocalisations(&self) -> usize {
        self.window.relocalisations()
    }

    pub fn closest(&self) -> usize {
        self.closest
    }

    /// One cycle: the predicted distance to each node of the window (non-finite ones ignored).
    pub fn update(&mut self, distances: &[(usize, f64)]) -> Localisation {
        let window = self.window();
        let relocalised = self.window.begin_cycle();
        if relocalised {
            // Lost: start again from the route's best node, with nothing carried over.
            self.smoothed.clear();
            self.backward = None;
        }
        self.smoothed.retain(|k, _| window.contains(k));
        let a = self.config.smoothing;
        for &(node, d) in distances.iter().filter(|(n, d)| window.contains(n) && d.is_finite()) {
            let s = self.smoothed.entry(node).or_insert(d);
            *s = a * d + (1.0 - a) * *s;
        }
        let best = self.smoothed.iter().min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0))).map(|(k, d)| (*k, *d));
        if let Some((node, _)) = best {
            if node >= self.closest || relocalised {
                self.closest = node;
                self.backward = None;
            } else {
                let count = match self.backward {
                    Some((n, c)) if n == node => c + 1,
                    _ => 1,
                };
                if count >= self.config.backward_confirm {
                    self.closest = node;
                    self.backward = None;
                } else {
                    self.backward = Some((node, count));
                }
            }
        }
        self.window.end_cycle(best.map(|(_, d)| d));
        let closest_d = self.smoothed.get(&self.closest).copied();
        let near = closest_d.is_some_and(|d| d < self.config.close_threshold);
        let subgoal = (self.closest + usize::from(near)).min(self.goal);
        let arriving = self.closest == self.goal && closest_d.is_some_and(|d| d < self.config.arrival_threshold);
        self.arrival_run = if arriving { self.arrival_run + 1 } else { 0 };
        self.reached |= self.arrival_run >= self.config.arrival_frames;
        Localisation { closest: self.closest, subgoal, reached: self.reached, relocalised }
    }
}

/// How a heading difference counts against a distance when matching a pose to a node (m per
/// rad): a route that starts by turning in place has several nodes at one position, told apart
/// by their headings only.
pub const HEADING_WEIGHT_M_PER_RAD: f64 = 0.5;

/// The node whose map pose [x, y, yaw] is nearest `pose` among the first `count` of `nodes`
/// (distance plus `HEADING_WEIGHT_M_PER_RAD` times the heading difference; the earlier node on
/// a tie), None when there are none.
pub fn nearest_node(nodes: &[[f64; 3]], count: usize, pose: [f64; 3]) -> Option<usize> {
    let d = |n: &[f64; 3]| {
        let turn = crate::control::wrap_angle(n[2] - pose[2]);
        (n[0] - pose[0]).hypot(n[1] - pose[1]) + HEADING_WEIGHT_M_PER_RAD * turn.abs()
    };
    nodes.iter().take(count).enumerate().min_by(|a, b| d(a.1).total_cmp(&d(b.1)).then(a.0.cmp(&b.0))).map(|(i, _)| i)
}

/// The oracle declares arrival within this distance of the goal node.
pub const ORACLE_ARRIVAL_M: f64 = 0.3;

/// An evaluation oracle in place of the distance head: the closest node is the one whose map
/// pose is nearest the robot's true pose, the subgoal the node after it, and arrival is declared
/// within `ORACLE_ARRIVAL_M` of the goal node. It measures the policy's goal following apart
/// from localisation (`navid eval --oracle-localisation`).
#[derive(Clone, Debug)]
pub struct OracleLocaliser {
    nodes: Vec<[f64; 3]>,
    goal: usize,
    reached: bool,
}

impl OracleLocaliser {
    /// `nodes`: every node's map pose [x, y, yaw], in route order; `goal` indexes it.
    pub fn new(nodes: Vec<[f64; 3]>, goal: usize) -> OracleLocaliser {
        OracleLocaliser { goal: goal.min(nodes.len().saturating_sub(1)), nodes, reached: false }
    }

    pub fn update(&mut self, true_pose: [f64; 3]) -> Localisation {
        let closest = nearest_node(&self.nodes, self.goal + 1, true_pose).unwrap_or(0);
        let to_goal = self.nodes.get(self.goal).map(|g| (g[0] - true_pose[0]).hypot(g[1] - true_pose[1]));
        self.reached |= to_goal.is_some_and(|d| d <= ORACLE_ARRIVAL_M);
        Localisation { closest, subgoal: (closest + 1).min(self.goal), reached: self.reached, relocalised: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distances as a robot at `at` (in node units along the route) would see them: 4 steps per node.
    fn seen(window: std::ops::RangeInclusive<usize>, at: f64) -> Vec<(usize, f64)> {
        window.map(|n| (n, ((n as f64 - at) * 4.0).abs())).collect()
    }

    #[test]
    fn the_robot_advances_node_by_node_to_the_goal() {
        let mut l = Localiser::new(LocaliserConfig::default(), 0, 9);
        let mut last = l.update(&seen(l.window(), 0.0));
        assert_eq!((last.closest, last.subgoal), (0, 1), "at node 0 (distance 0 < 3) aim at node 1");
        for step in 1..=60 {
            let at = step as f64 * 0.15;
            last = l.update(&seen(l.window(), at));
            assert!(last.subgoal >= last.closest && last.subgoal <= 9);
        }
        assert_eq!(last.closest, 9);
        assert!(last.reached);
    }

    #[test]
    fn a_single_noisy_cycle_does_not_move_the_localisation_back() {
        let mut l = Localiser::new(LocaliserConfig::default(), 5, 9);
        l.update(&seen(l.window(), 5.0));
        // One cycle where node 2 looks closest (a look-alike image): no jump back.
        let noisy: Vec<(usize, f64)> =
            seen(l.window(), 5.0).into_iter().map(|(n, d)| (n, if n == 2 { 0.0 } else { d })).collect();
        assert_eq!(l.update(&noisy).closest, 5, "smoothing keeps node 5");
        // Node 2 consistently closest for several cycles: the localisation follows.
        let mut back = 5;
        for _ in 0..6 {
            back = l.update(&seen(l.window(), 2.0)).closest;
        }
        assert_eq!(back, 2);
    }

    #[test]
    fn non_finite_distances_are_ignored_and_the_window_is_clipped() {
        let mut l = Localiser::new(LocaliserConfig::default(), 0, 3);
        assert_eq!(l.window(), 0..=3);
        let r = l.update(&[(0, f64::NAN), (1, 5.0), (2, f64::INFINITY), (7, 0.0)]);
        assert_eq!(r.closest, 1);
        assert!(LocaliserConfig { smoothing: 0.0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn the_oracle_takes_the_node_nearest_the_true_pose_and_aims_at_the_next() {
        let nodes: Vec<[f64; 3]> = (0..5).map(|i| [i as f64, 0.0, 0.0]).collect();
        assert_eq!(nearest_node(&nodes, 5, [2.4, 0.3, 0.0]), Some(2));
        assert_eq!(nearest_node(&nodes, 2, [2.4, 0.3, 0.0]), Some(1), "only the first two nodes count");
        assert_eq!(nearest_node(&[], 3, [0.0, 0.0, 0.0]), None);
        // A turn in place: three nodes at one position, told apart by heading (across ±π too).
        let turn: Vec<[f64; 3]> = [0.0, 1.5, 3.1].iter().map(|&yaw| [0.0, 0.0, yaw]).collect();
        assert_eq!(nearest_node(&turn, 3, [0.0, 0.0, 1.4]), Some(1));
        assert_eq!(nearest_node(&turn, 3, [0.0, 0.0, -3.1]), Some(2));
        let mut oracle = OracleLocaliser::new(nodes, 3);
        let l = oracle.update([1.2, 0.5, 0.0]);
        assert_eq!((l.closest, l.subgoal, l.reached), (1, 2, false));
        // Nearest the goal node but 1 m off it: not yet arrived; then at it: reached, and it stays so.
        let l = oracle.update([3.2, 1.0, 0.0]);
        assert_eq!((l.closest, l.subgoal, l.reached), (3, 3, false));
        assert!(oracle.update([3.1, 0.1, 0.0]).reached);
        assert!(oracle.update([0.0, 0.0, 0.0]).reached);
    }

    #[test]
    fn arrival_needs_the_goal_node_for_several_cycles_under_the_threshold() {
        // No smoothing, so that each frame's distances decide alone.
        let config =
            LocaliserConfig { arrival_frames: 3, arrival_threshold: 2.0, smoothing: 1.0, ..Default::default() };
        let mut l = Localiser::new(config, 8, 9);
        // One frame that makes the robot look at the goal, then it is seen at node 8 again.
        let flash = seen(l.window(), 9.0);
        let first = l.update(&flash);
        assert_eq!(first.closest, 9, "the goal node won this frame");
        assert!(!first.reached, "one frame does not declare arrival");
        assert!(!l.update(&seen(l.window(), 8.0)).reached);
        // At the goal for three frames: reached on the third.
        let arrivals: Vec<bool> = (0..3).map(|_| l.update(&seen(l.window(), 9.0)).reached).collect();
        assert_eq!(arrivals, [false, false, true]);
        // NoMaD's rule: the goal node closest once is arrival.
        let nomad_rule = LocaliserConfig {
            arrival_frames: 1,
            arrival_threshold: f64::INFINITY,
            smoothing: 1.0,
            ..Default::default()
        };
        let mut nomad = Localiser::new(nomad_rule, 8, 9);
        assert!(nomad.update(&flash).reached);
    }

    #[test]
    fn a_kidnapped_robot_relocalises_over_the_whole_route() {
        let config = LocaliserConfig { lost_distance: 10.0, lost_frames: 3, ..Default::default() };
        let run = |config: LocaliserConfig| {
            let mut l = Localiser::new(config, 20, 30);
            for _ in 0..3 {
                l.update(&seen(l.window(), 20.0));
            }
            assert_eq!(l.closest(), 20);
            // Carried back to node 5: the window (16..=24) looks 44 steps or more away.
            let mut cycles = Vec::new();
            for _ in 0..4 {
                let window = l.window();
                let whole = (*window.start(), *window.end()) == (0, 30);
                let r = l.update(&seen(window, 5.0));
                cycles.push((r.relocalised, whole, r.closest));
            }
            (l, cycles)
        };
        let (l, cycles) = run(config);
        assert_eq!(cycles[3], (true, true, 5), "lost for 3 cycles, the 4th ranks the whole route: {cycles:?}");
        assert!(cycles[..3].iter().all(|c| !c.0 && !c.1), "{cycles:?}");
        assert_eq!(l.relocalisations(), 1);
        assert_eq!(l.window(), 1..=9, "back to the window around the new node");
        // Without lost_distance the window only creeps back, confirming each step.
        let (stuck, cycles) = run(LocaliserConfig { lost_distance: 0.0, ..Default::default() });
        assert!(stuck.closest() > 8 && stuck.relocalisations() == 0, "{cycles:?}");
        assert!(LocaliserConfig { lost_distance: -1.0, ..Default::default() }.validate().is_err());
        assert!(LocaliserConfig { arrival_frames: 0, ..Default::default() }.validate().is_err());
    }
}
