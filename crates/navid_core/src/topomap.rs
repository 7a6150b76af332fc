//! Localisation in a topological map (a route of goal images): NoMaD's rule — look at the nodes
//! within `radius` of the last closest node, take the one with the smallest predicted temporal
//! distance, and aim at the next node once it is closer than `close_threshold` — with two
//! additions against the flicker NoMaD is known for: each node's distance is smoothed over
//! cycles (an exponential average), and a step back along the route is only taken after it wins
//! `backward_confirm` cycles in a row.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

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
}

impl Default for LocaliserConfig {
    fn default() -> Self {
        LocaliserConfig { radius: 4, close_threshold: 3.0, smoothing: 0.5, backward_confirm: 2 }
    }
}

impl LocaliserConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(format!("smoothing must be in (0, 1], got {}", self.smoothing));
        }
        if !(self.close_threshold.is_finite() && self.close_threshold >= 0.0) {
            return Err(format!("close_threshold must be non-negative, got {}", self.close_threshold));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Localisation {
    pub closest: usize,
    pub subgoal: usize,
    /// The goal node is the closest one (and stays reached once it was).
    pub reached: bool,
}

#[derive(Clone, Debug)]
pub struct Localiser {
    config: LocaliserConfig,
    goal: usize,
    closest: usize,
    smoothed: BTreeMap<usize, f64>,
    backward: Option<(usize, usize)>,
    reached: bool,
}

impl Localiser {
    /// Start at `start` on a route whose last node to reach is `goal`.
    pub fn new(config: LocaliserConfig, start: usize, goal: usize) -> Localiser {
        Localiser { config, goal, closest: start.min(goal), smoothed: BTreeMap::new(), backward: None, reached: false }
    }

    /// The nodes to evaluate this cycle (inclusive range).
    pub fn window(&self) -> std::ops::RangeInclusive<usize> {
        self.closest.saturating_sub(self.config.radius)..=(self.closest + self.config.radius).min(self.goal)
    }

    pub fn closest(&self) -> usize {
        self.closest
    }

    /// One cycle: the predicted distance to each node of the window (non-finite ones ignored).
    pub fn update(&mut self, distances: &[(usize, f64)]) -> Localisation {
        let window = self.window();
        self.smoothed.retain(|k, _| window.contains(k));
        let a = self.config.smoothing;
        for &(node, d) in distances.iter().filter(|(n, d)| window.contains(n) && d.is_finite()) {
            let s = self.smoothed.entry(node).or_insert(d);
            *s = a * d + (1.0 - a) * *s;
        }
        let best = self.smoothed.iter().min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0))).map(|(k, d)| (*k, *d));
        if let Some((node, _)) = best {
            if node >= self.closest {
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
        let near = self.smoothed.get(&self.closest).is_some_and(|d| *d < self.config.close_threshold);
        let subgoal = (self.closest + usize::from(near)).min(self.goal);
        self.reached |= self.closest == self.goal;
        Localisation { closest: self.closest, subgoal, reached: self.reached }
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
}
