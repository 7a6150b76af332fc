//! Path selection among the sampled candidates (Sec. III-C): consistency with the previously
//! chosen path, then the lowest total cost, then a weighted average with the previous path for
//! continuity. Paths are waypoints in metres in the current base_link. The controller's
//! collision rule is a hard constraint: a candidate it would stop on is not chosen while a free
//! one exists (otherwise the planner could keep choosing a path the robot never drives).

use nalgebra::{Isometry2, Point2};
use serde::{Deserialize, Serialize};

use crate::checks::{check, within, FieldError};
use crate::guidance::GridInBase;

/// How the planner picks its path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectionMode {
    /// The paper: the consistent set, lowest cost within it, smoothed with the previous path.
    Consistent,
    /// Lowest total cost, no history (the selection ablation).
    LowestCost,
    /// Sample 0, as the reference NoMaD code does.
    First,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionConfig {
    pub mode: SelectionMode,
    /// ε: the largest direction change from the previous path that counts as consistent.
    pub max_direction_change_rad: f64,
    /// α of the continuity filter: the previous path's share of the output.
    pub smoothing_alpha: f64,
    /// Never choose a blocked candidate while a free one exists (`consistent` and
    /// `lowest_cost`; `first` is the reference's sample 0 whatever it is).
    pub avoid_blocked: bool,
    /// A candidate is blocked when a cell of at least this cost lies on its first
    /// `blocked_distance_m`: the controller's `monitor_cost` over its `monitor_horizon_s` at
    /// full speed (0.45 and 1 s × 0.5 m/s by default).
    pub blocked_cost: f32,
    pub blocked_distance_m: f64,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        SelectionConfig {
            mode: SelectionMode::Consistent,
            max_direction_change_rad: std::f64::consts::FRAC_PI_4,
            smoothing_alpha: 0.3,
            avoid_blocked: true,
            blocked_cost: 0.45,
            blocked_distance_m: 0.5,
        }
    }
}

impl SelectionConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            self.max_direction_change_rad > 0.0 && self.max_direction_change_rad <= std::f64::consts::PI,
            "max_direction_change_rad",
            self.max_direction_change_rad,
            "must be above 0 and at most π",
        )?;
        check(
            (0.0..1.0).contains(&self.smoothing_alpha),
            "smoothing_alpha",
            self.smoothing_alpha,
            "must be from 0 up to (not including) 1",
        )?;
        within("blocked_cost", self.blocked_cost as f64, -1e6, 1e6, "")?;
        within("blocked_distance_m", self.blocked_distance_m, 0.001, 100.0, "m")
    }
}

/// Why a candidate was chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectionRule {
    /// Lowest cost among the candidates consistent with the previous path; smoothed.
    Consistent,
    /// No previous path (first cycle, or after a reset): lowest cost overall, not smoothed.
    NoHistory,
    /// No candidate was consistent: lowest cost overall, not smoothed, and the history restarts
    /// from it (the scene changed, e.g. an obstacle appeared, and the old direction is gone).
    NoneConsistent,
    LowestCost,
    First,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Selection {
    pub index: usize,
    /// The path to follow (the chosen candidate, smoothed where the rule says).
    pub path: Vec<[f64; 2]>,
    /// Per candidate: inside the consistent set V (all true without a previous path).
    pub consistent: Vec<bool>,
    /// Per candidate: the controller would stop on it (see [`path_blocked`]).
    pub blocked: Vec<bool>,
    /// Every candidate was blocked, so the constraint could not hold (the controller's monitor
    /// then holds the robot and its recovery takes over).
    pub all_blocked: bool,
    pub rule: SelectionRule,
}

/// Whether the controller's collision rule stops the robot on `path`: a cell costing at least
/// `cost` under the path's centre line within `distance_m` of arc length from the robot
/// (sampled every 2.5 cm, cell values as the controller reads them, no interpolation).
pub fn path_blocked(path: &[[f64; 2]], grid: &GridInBase, cost: f32, distance_m: f64) -> bool {
    let mut from = [0.0f64, 0.0];
    let mut travelled = 0.0;
    for w in path.iter().filter(|w| w[0].is_finite() && w[1].is_finite()) {
        let len = (w[0] - from[0]).hypot(w[1] - from[1]);
        let steps = ((len / 0.025).ceil() as usize).max(1);
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            if travelled + f * len > distance_m {
                return false;
            }
            let p = grid.grid_from_base * Point2::new(from[0] + f * (w[0] - from[0]), from[1] + f * (w[1] - from[1]));
            if grid.grid.cell_value([p.x, p.y]) >= cost {
                return true;
            }
        }
        travelled += len;
        from = *w;
    }
    false
}

/// The direction of a path: the bearing of its last waypoint from the robot, `None` for a path
/// that ends on the robot.
pub fn direction(path: &[[f64; 2]]) -> Option<f64> {
    let last = path.last()?;
    (last[0].hypot(last[1]) > 1e-6).then(|| last[1].atan2(last[0]))
}

/// |a − b| wrapped to [0, π].
pub fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// A path given in an earlier base_link, expressed in the current one.
pub fn transform_path(path: &[[f64; 2]], current_from_previous: &Isometry2<f64>) -> Vec<[f64; 2]> {
    path.iter()
        .map(|p| {
            let q = current_from_previous * Point2::new(p[0], p[1]);
            [q.x, q.y]
        })
        .collect()
}

fn lowest(costs: &[f64], allowed: impl Fn(usize) -> bool) -> Option<usize> {
    // NaN costs never win; ties go to the lower index so the choice is reproducible.
    (0..costs.len())
        .filter(|&i| allowed(i) && !costs[i].is_nan())
        .min_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)))
}

/// Choose among `candidates` with their total costs; `blocked` marks the candidates the
/// controller would stop on (empty: none); `previous` is the last chosen path already
/// transformed into the current base_link. `None` when there is no candidate with a cost.
pub fn select(
    candidates: &[Vec<[f64; 2]>],
    costs: &[f64],
    blocked: &[bool],
    previous: Option<&[[f64; 2]]>,
    config: &SelectionConfig,
) -> Option<Selection> {
    if candidates.is_empty() || candidates.len() != costs.len() || !(blocked.is_empty() || blocked.len() == costs.len())
    {
        return None;
    }
    let blocked: Vec<bool> = if blocked.is_empty() { vec![false; candidates.len()] } else { blocked.to_vec() };
    let all_blocked = blocked.iter().all(|b| *b);
    // The hard constraint, while it can hold: only free candidates are eligible.
    let constrained = config.avoid_blocked && !all_blocked;
    let eligible = |i: usize| !(constrained && blocked[i]);
    let all = vec![true; candidates.len()];
    let chosen = |index: usize, path: Vec<[f64; 2]>, consistent: Vec<bool>, rule: SelectionRule| Selection {
        index,
        path,
        consistent,
        blocked: blocked.clone(),
        all_blocked,
        rule,
    };
    match config.mode {
        SelectionMode::First => Some(chosen(0, candidates[0].clone(), all, SelectionRule::First)),
        SelectionMode::LowestCost => {
            let index = lowest(costs, eligible)?;
            Some(chosen(index, candidates[index].clone(), all, SelectionRule::LowestCost))
        }
        SelectionMode::Consistent => {
            let history = previous.and_then(|p| direction(p).map(|d| (p, d)));
            let Some((prev, prev_dir)) = history else {
                let index = lowest(costs, eligible)?;
                return Some(chosen(index, candidates[index].clone(), all, SelectionRule::NoHistory));
            };
            let consistent: Vec<bool> = candidates
                .iter()
                .map(|c| direction(c).is_some_and(|d| angle_difference(d, prev_dir) < config.max_direction_change_rad))
                .collect();
            if let Some(index) = lowest(costs, |i| consistent[i] && eligible(i)) {
                let a = config.smoothing_alpha;
                let path = candidates[index]
                    .iter()
                    .enumerate()
                    .map(|(k, w)| match prev.get(k) {
                        Some(p) => [(1.0 - a) * w[0] + a * p[0], (1.0 - a) * w[1] + a * p[1]],
                        None => *w,
                    })
                    .collect();
                Some(chosen(index, path, consistent, SelectionRule::Consistent))
            } else {
                let index = lowest(costs, eligible)?;
                Some(chosen(index, candidates[index].clone(), consistent, SelectionRule::NoneConsistent))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn straight(heading: f64, len: f64) -> Vec<[f64; 2]> {
        (1..=8).map(|i| [len * i as f64 / 8.0 * heading.cos(), len * i as f64 / 8.0 * heading.sin()]).collect()
    }

    #[test]
    fn the_consistent_candidate_wins_over_a_cheaper_one_in_another_direction() {
        let left = straight(0.6, 1.0);
        let right = straight(-0.6, 1.0);
        let previous = straight(0.5, 1.0);
        let s = select(&[right.clone(), left.clone()], &[0.1, 0.5], &[], Some(&previous), &SelectionConfig::default())
            .expect("a selection");
        assert_eq!((s.index, s.rule), (1, SelectionRule::Consistent));
        assert_eq!(s.consistent, vec![false, true]);
        // Continuity: 70 % of the candidate, 30 % of the previous path.
        let expect = [0.7 * left[7][0] + 0.3 * previous[7][0], 0.7 * left[7][1] + 0.3 * previous[7][1]];
        assert!((s.path[7][0] - expect[0]).abs() < 1e-12 && (s.path[7][1] - expect[1]).abs() < 1e-12);
    }

    #[test]
    fn ego_motion_is_removed_before_comparing_directions() {
        // Last cycle the robot chose a path straight ahead; since then it turned 60° left. In the
        // new base_link that old path points 60° to the right, so a straight-ahead candidate is
        // no longer consistent with it but a right-turning one is.
        let chosen_before = straight(0.0, 1.0);
        let odom_from_prev = Isometry2::new(Vector2::new(0.0, 0.0), 0.0);
        let odom_from_now = Isometry2::new(Vector2::new(0.1, 0.0), 60f64.to_radians());
        let now_from_prev = odom_from_now.inverse() * odom_from_prev;
        let previous = transform_path(&chosen_before, &now_from_prev);
        let dir = direction(&previous).expect("direction");
        assert!((dir + 60f64.to_radians()).abs() < 0.1, "old path now points {dir} rad");
        let ahead = straight(0.0, 1.0);
        let turn_right = straight(-1.0, 1.0);
        let s = select(&[ahead, turn_right], &[0.0, 1.0], &[], Some(&previous), &SelectionConfig::default())
            .expect("selection");
        assert_eq!(s.index, 1);
    }

    #[test]
    fn no_consistent_candidate_falls_back_to_the_cheapest_without_smoothing() {
        let previous = straight(0.0, 1.0);
        let a = straight(2.0, 1.0);
        let b = straight(-2.0, 1.0);
        let s =
            select(&[a, b.clone()], &[0.4, 0.2], &[], Some(&previous), &SelectionConfig::default()).expect("selection");
        assert_eq!((s.index, s.rule), (1, SelectionRule::NoneConsistent));
        assert_eq!(s.path, b);
        let first =
            select(&[straight(0.1, 1.0), b], &[0.4, 0.2], &[], None, &SelectionConfig::default()).expect("selection");
        assert_eq!((first.index, first.rule), (1, SelectionRule::NoHistory));
    }

    #[test]
    fn nan_costs_never_win_and_ties_go_to_the_lower_index() {
        let c = vec![straight(0.0, 1.0); 3];
        let config = SelectionConfig { mode: SelectionMode::LowestCost, ..Default::default() };
        assert_eq!(select(&c, &[f64::NAN, 0.3, 0.3], &[], None, &config).map(|s| s.index), Some(1));
        assert!(select(&c, &[f64::NAN; 3], &[], None, &config).is_none());
        assert!(select(&c, &[0.0; 2], &[], None, &config).is_none(), "costs must match candidates");
        let first = SelectionConfig { mode: SelectionMode::First, ..Default::default() };
        assert_eq!(select(&c, &[9.0, 0.0, 0.0], &[], None, &first).map(|s| s.index), Some(0));
    }

    #[test]
    fn a_blocked_candidate_is_never_chosen_while_a_free_one_exists() {
        let previous = straight(0.0, 1.0);
        let (ahead, left, right) = (straight(0.0, 1.0), straight(0.7, 1.0), straight(-1.2, 1.0));
        let paths = [ahead, left.clone(), right.clone()];
        // The cheapest and consistent one is blocked: the free consistent one wins.
        let s = select(&paths, &[0.1, 0.5, 0.2], &[true, false, false], Some(&previous), &SelectionConfig::default())
            .expect("selection");
        assert_eq!((s.index, s.rule, s.all_blocked), (1, SelectionRule::Consistent, false));
        // No free candidate is consistent: the cheapest free one, not the blocked one.
        let s = select(&paths, &[0.1, 0.5, 0.2], &[true, true, false], Some(&previous), &SelectionConfig::default())
            .expect("selection");
        assert_eq!((s.index, s.rule), (2, SelectionRule::NoneConsistent));
        // All blocked: the constraint cannot hold and the usual rule decides.
        let s = select(&paths, &[0.1, 0.5, 0.2], &[true; 3], Some(&previous), &SelectionConfig::default())
            .expect("selection");
        assert_eq!((s.index, s.all_blocked), (0, true));
        // Switched off it is the paper's selector.
        let off = SelectionConfig { avoid_blocked: false, ..Default::default() };
        let s = select(&paths, &[0.1, 0.5, 0.2], &[true, false, false], Some(&previous), &off).expect("selection");
        assert_eq!(s.index, 0);
        assert!(select(&paths, &[0.1, 0.5, 0.2], &[true], None, &off).is_none(), "flags must match candidates");
    }

    #[test]
    fn a_path_is_blocked_by_high_cost_within_the_distance_only() {
        // A wall at x >= 1.0 (odom); base_link at the origin facing +x.
        let cells: Vec<f32> = (0..40)
            .flat_map(|_| (0..40).map(|i| if -2.0 + (i as f64 + 0.5) * 0.1 >= 1.0 { 1.0 } else { 0.0 }))
            .collect();
        let grid = crate::CostGrid::new(0.1, [-2.0, -2.0], 40, 40, cells, 0.3).expect("grid");
        let view = GridInBase { grid: &grid, grid_from_base: Isometry2::identity() };
        let ahead = straight(0.0, 1.6);
        assert!(path_blocked(&ahead, &view, 0.45, 1.2));
        assert!(!path_blocked(&ahead, &view, 0.45, 0.5), "the wall is beyond the distance");
        assert!(!path_blocked(&straight(std::f64::consts::FRAC_PI_2, 1.6), &view, 0.45, 1.2), "along the wall");
        // Outside the grid counts as its outside cost (0.3 here, below the threshold).
        assert!(!path_blocked(&straight(std::f64::consts::PI, 3.0), &view, 0.45, 3.0));
    }

    #[test]
    fn angle_difference_wraps() {
        assert!((angle_difference(3.0, -3.0) - (std::f64::consts::TAU - 6.0)).abs() < 1e-12);
        assert!((angle_difference(0.1, 0.3) - 0.2).abs() < 1e-12);
    }
}
