//! Point-goal subgoals from the robot's own cost grid. The paper's goal cost pulls a path's last
//! waypoint straight toward the goal, which leads into a wall whenever the goal lies behind one
//! (indoors, half of the failed point goals of the quick protocol). A shortest path over the cost
//! grid that costmap_node builds from depth (Dijkstra, 8-connected, cost-weighted, unobserved
//! space passable at its cost, cells the footprint would touch passable only at a heavy penalty)
//! gives a carrot `lookahead_m` along it; the goal cost then pulls in the carrot's direction.
//! Nav2's global planner plus a pure-pursuit carrot is the model; nothing but the grid and the
//! goal goes in, so the subgoal is a pure function of the planner's inputs.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::checks::{check, within, FieldError};
use crate::CostGrid;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridPathConfig {
    /// Plan over the grid (false: the paper's straight-line goal).
    pub enabled: bool,
    /// The carrot's distance along the grid path from the robot.
    pub lookahead_m: f64,
    /// Cells at or above this cost are too near an obstacle to drive through: the controller's
    /// `monitor_cost` and the selection's `blocked_cost` (0.45 of the default cost grid: 0.2 m
    /// from an obstacle cell, where the footprint touches it; unobserved cells, 0.3, stay
    /// passable). A path through cells the monitor refuses would lead the policy
    /// where the robot is stopped.
    pub lethal_cost: f32,
    /// A metre through a cell of cost c counts as 1 + cost_weight·c metres.
    pub cost_weight: f64,
    /// A metre through a lethal cell counts this many more: such cells are crossed only where no
    /// way around exists (the robot itself may stand in one).
    pub lethal_penalty: f64,
    /// Once a free grid path to the final goal is no longer than this, the plan is that path:
    /// the policy's fixed-length paths overshoot a goal nearer than their own length and tend
    /// to circle it. 0: never.
    pub final_approach_m: f64,
    /// A goal in a lethal cell (estimated depth puts obstacle faces up to half a metre off) is
    /// approached at the nearest free cell within this of it; the goal cost still pulls at the
    /// goal.
    pub goal_search_m: f64,
    /// Cells within 0.25 m of the previous cycle's path cost this share less: the path keeps its
    /// way round an obstacle unless another is clearly shorter, instead of flipping sides as the
    /// map fills in. 0: none.
    pub hysteresis: f64,
}

/// Cells this near the previous path get `hysteresis`'s discount.
const HYSTERESIS_RADIUS_M: f64 = 0.25;

impl Default for GridPathConfig {
    fn default() -> Self {
        GridPathConfig {
            enabled: true,
            lookahead_m: 1.5,
            lethal_cost: 0.45,
            cost_weight: 4.0,
            lethal_penalty: 100.0,
            final_approach_m: 1.0,
            goal_search_m: 0.5,
            hysteresis: 0.3,
        }
    }
}

impl GridPathConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("lookahead_m", self.lookahead_m, 0.01, 100.0, "m")?;
        within("lethal_cost", self.lethal_cost as f64, 1e-6, 1e6, "")?;
        within("cost_weight", self.cost_weight, 0.0, 1e6, "")?;
        within("lethal_penalty", self.lethal_penalty, 1e-6, 1e9, "")?;
        within("final_approach_m", self.final_approach_m, 0.0, 100.0, "m")?;
        within("goal_search_m", self.goal_search_m, 0.0, 10.0, "m")?;
        check(
            (0.0..1.0).contains(&self.hysteresis),
            "hysteresis",
            self.hysteresis,
            "must be from 0 up to (not including) 1",
        )
    }
}

/// A cycle's grid path and the carrot taken from it (grid frame, metres).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GridSubgoal {
    /// What the goal cost pulls toward: as far from the robot as the goal, in the direction of
    /// the path's point `lookahead_m` along it (the goal itself once it is nearer than that).
    pub subgoal: [f64; 2],
    /// Cell centres from the robot's cell to the target (the goal's cell, or the border cell
    /// through which the goal outside the grid is nearest).
    pub path: Vec<[f64; 2]>,
    pub path_length_m: f64,
    /// The goal lies inside the grid (the path ends at it, or at the free cell nearest it).
    pub goal_in_grid: bool,
    /// How far the path's end is from a goal in a lethal cell (0: it ends at the goal).
    pub goal_moved_m: f64,
    /// The path crosses lethal cells (other than those the robot stands in, or the goal's): no
    /// free way to the goal is known.
    pub blocked: bool,
}

impl GridSubgoal {
    /// The final approach (see [`GridPathConfig::final_approach_m`]): the path itself, every
    /// `spacing_m`, when it reaches the goal through free cells within `final_approach_m`.
    pub fn final_approach(&self, config: &GridPathConfig, spacing_m: f64) -> Option<Vec<[f64; 2]>> {
        (self.goal_in_grid && !self.blocked && self.path_length_m <= config.final_approach_m)
            .then(|| crate::route::resample(&self.path, spacing_m))
    }
}

#[derive(Clone, Copy, PartialEq)]
struct Open {
    cost: f64,
    cell: usize,
}

impl Eq for Open {}

impl Ord for Open {
    // Min-heap on cost; ties by cell index so the order (and so the path) is deterministic.
    fn cmp(&self, other: &Self) -> Ordering {
        other.cost.total_cmp(&self.cost).then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

const NEIGHBOURS: [(i64, i64, f64); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f64::consts::SQRT_2),
    (1, -1, std::f64::consts::SQRT_2),
    (-1, 1, std::f64::consts::SQRT_2),
    (-1, -1, std::f64::consts::SQRT_2),
];

/// The cells whose centres lie within `radius_m` of a point inside the grid, with their
/// distances, row by row; nothing for a point outside it.
fn cells_within(grid: &CostGrid, p: [f64; 2], radius_m: f64) -> impl Iterator<Item = (usize, f64)> + '_ {
    let r = (radius_m / grid.resolution_m).ceil() as i64;
    let centre = grid.cell_of(p).map(|(i, j)| (i as i64, j as i64));
    centre
        .into_iter()
        .flat_map(move |(ci, cj)| (-r..=r).flat_map(move |dj| (-r..=r).map(move |di| (ci + di, cj + dj))))
        .filter(|&(i, j)| i >= 0 && j >= 0 && (i as usize) < grid.width && (j as usize) < grid.height)
        .filter_map(move |(i, j)| {
            let c = grid.cell_center(i as usize, j as usize);
            let d = (c[0] - p[0]).hypot(c[1] - p[1]);
            (d <= radius_m).then_some((j as usize * grid.width + i as usize, d))
        })
}

/// Cells within `radius_m` of a polyline (grid frame).
fn near_path(grid: &CostGrid, path: &[[f64; 2]], radius_m: f64) -> Vec<bool> {
    let mut mask = vec![false; grid.width * grid.height];
    let step = grid.resolution_m * 0.5;
    let mut mark = |p: [f64; 2]| {
        for (cell, _) in cells_within(grid, p, radius_m) {
            mask[cell] = true;
        }
    };
    for pair in path.windows(2) {
        let len = (pair[1][0] - pair[0][0]).hypot(pair[1][1] - pair[0][1]);
        let n = ((len / step).ceil() as usize).clamp(1, 10_000);
        for k in 0..=n {
            let f = k as f64 / n as f64;
            mark([pair[0][0] + f * (pair[1][0] - pair[0][0]), pair[0][1] + f * (pair[1][1] - pair[0][1])]);
        }
    }
    if let [only] = path {
        mark(*only);
    }
    mask
}

/// Where the path ends for a goal inside the grid: the goal's own cell, or, when that one is
/// lethal, the free cell nearest the goal within `goal_search_m` (the goal's own without one);
/// with the distance from the goal to that cell's centre (`None`: the goal's own cell).
fn goal_target(grid: &CostGrid, goal: [f64; 2], config: &GridPathConfig) -> Option<(usize, Option<f64>)> {
    let (gi, gj) = grid.cell_of(goal)?;
    let own = gj * grid.width + gi;
    if grid.cells[own] < config.lethal_cost {
        return Some((own, None));
    }
    // Ties go to the lower index, so the choice is reproducible.
    let nearest_free = cells_within(grid, goal, config.goal_search_m)
        .filter(|&(cell, _)| grid.cells[cell] < config.lethal_cost)
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    Some(nearest_free.map_or((own, None), |(cell, d)| (cell, Some(d))))
}

/// The subgoal toward `goal` for a robot at `start` (both in the grid's frame), keeping to the
/// `previous` cycle's path where it is about as good; `None` when the robot is outside the grid
/// (the caller keeps the straight-line goal).
pub fn plan_subgoal(
    grid: &CostGrid,
    start: [f64; 2],
    goal: [f64; 2],
    previous: Option<&[[f64; 2]]>,
    config: &GridPathConfig,
) -> Option<GridSubgoal> {
    let (si, sj) = grid.cell_of(start)?;
    let (w, h) = (grid.width, grid.height);
    let kept = match previous {
        Some(p) if config.hysteresis > 0.0 && !p.is_empty() => near_path(grid, p, HYSTERESIS_RADIUS_M),
        _ => Vec::new(),
    };
    let step_cost = |cell: usize| {
        let c = grid.cells[cell] as f64;
        let lethal = if grid.cells[cell] >= config.lethal_cost { config.lethal_penalty } else { 0.0 };
        let discount = if kept.get(cell).copied().unwrap_or(false) { 1.0 - config.hysteresis } else { 1.0 };
        grid.resolution_m * (1.0 + config.cost_weight * c + lethal) * discount
    };
    let mut best = vec![f64::INFINITY; w * h];
    let mut parent = vec![usize::MAX; w * h];
    let start_cell = sj * w + si;
    let target_of_goal = goal_target(grid, goal, config);
    let goal_cell = target_of_goal.map(|(cell, _)| cell);
    let moved_m = target_of_goal.and_then(|(_, moved)| moved);
    best[start_cell] = 0.0;
    let mut open = BinaryHeap::from([Open { cost: 0.0, cell: start_cell }]);
    while let Some(Open { cost, cell }) = open.pop() {
        if cost > best[cell] {
            continue;
        }
        if Some(cell) == goal_cell {
            break;
        }
        let (i, j) = ((cell % w) as i64, (cell / w) as i64);
        for (di, dj, len) in NEIGHBOURS {
            let (ni, nj) = (i + di, j + dj);
            if ni < 0 || nj < 0 || ni as usize >= w || nj as usize >= h {
                continue;
            }
            let next = nj as usize * w + ni as usize;
            let c = cost + len * step_cost(next);
            if c < best[next] {
                best[next] = c;
                parent[next] = cell;
                open.push(Open { cost: c, cell: next });
            }
        }
    }
    let target = match goal_cell {
        Some(g) => g,
        None => {
            // The goal beyond the grid: the border cell whose path cost plus the straight rest
            // through unobserved space is least (border cells only, so no rest crosses a wall
            // the grid shows).
            let rest_per_m = 1.0 + config.cost_weight * grid.outside_cost as f64;
            let border = (0..w * h).filter(|&c| {
                let (i, j) = (c % w, c / w);
                i == 0 || j == 0 || i == w - 1 || j == h - 1
            });
            border
                .filter(|&c| best[c].is_finite())
                .map(|c| {
                    let p = grid.cell_center(c % w, c / w);
                    (best[c] + rest_per_m * (p[0] - goal[0]).hypot(p[1] - goal[1]), c)
                })
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?
                .1
        }
    };
    let mut cells = vec![target];
    while let Some(&c) = cells.last() {
        if c == start_cell || parent[c] == usize::MAX {
            break;
        }
        cells.push(parent[c]);
    }
    cells.reverse();
    let mut path: Vec<[f64; 2]> = cells.iter().map(|&c| grid.cell_center(c % w, c / w)).collect();
    if goal_cell.is_some() && moved_m.is_none() {
        if let Some(last) = path.last_mut() {
            *last = goal;
        }
    }
    let (mut travelled, mut subgoal, mut blocked, mut left_start) = (0.0, None, false, false);
    let mut from = start;
    for (p, &c) in path.iter().zip(&cells) {
        let len = (p[0] - from[0]).hypot(p[1] - from[1]);
        travelled += len;
        from = *p;
        if subgoal.is_none() && travelled >= config.lookahead_m {
            subgoal = Some(*p);
        }
        // The lethal cells the robot stands in (next to a wall) are its way out, not a block.
        let lethal = grid.cells[c] >= config.lethal_cost;
        left_start |= !lethal;
        blocked |= lethal && left_start && Some(c) != goal_cell;
    }
    let subgoal = match subgoal {
        // The goal cost is the squared distance of the path's end to its goal, so a carrot
        // nearer than the goal would pull more weakly: keep the goal's distance, take the grid
        // path's direction. On an open line to the goal this is the goal itself.
        Some(carrot) => {
            let (dx, dy) = (carrot[0] - start[0], carrot[1] - start[1]);
            let along = dx.hypot(dy);
            let reach = (goal[0] - start[0]).hypot(goal[1] - start[1]).max(along);
            if along > 0.0 {
                [start[0] + dx / along * reach, start[1] + dy / along * reach]
            } else {
                goal
            }
        }
        None => goal,
    };
    Some(GridSubgoal {
        subgoal,
        path,
        path_length_m: travelled,
        goal_in_grid: goal_cell.is_some(),
        goal_moved_m: moved_m.unwrap_or(0.0),
        blocked,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 4 m × 4 m at 5 cm, free, with obstacle cells where `wall` says (cost 1).
    fn grid(wall: impl Fn(f64, f64) -> bool) -> CostGrid {
        let (n, r) = (80, 0.05);
        let cells = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f64 * r + r / 2.0 - 2.0, (k / n) as f64 * r + r / 2.0 - 2.0);
                if wall(x, y) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        CostGrid::new(r, [-2.0, -2.0], n, n, cells, 0.3).unwrap()
    }

    #[test]
    fn free_grid_gives_the_straight_line() {
        let g = grid(|_, _| false);
        let s = plan_subgoal(&g, [-1.5, 0.0], [1.5, 0.0], None, &GridPathConfig::default()).unwrap();
        assert!(s.goal_in_grid && !s.blocked);
        assert!((s.path_length_m - 3.0).abs() < 0.1, "{}", s.path_length_m);
        // An open line: the subgoal is the goal (direction along the path, the goal's distance).
        assert!((s.subgoal[0] - 1.5).abs() < 0.06 && s.subgoal[1].abs() < 0.06, "{:?}", s.subgoal);
        assert_eq!(*s.path.last().unwrap(), [1.5, 0.0]);
    }

    #[test]
    fn a_wall_between_robot_and_goal_is_walked_around() {
        // A wall at x = 0 from y = -2 to y = 1: the way round is through y > 1.
        let g = grid(|x, y| x.abs() < 0.1 && y < 1.0);
        let s = plan_subgoal(&g, [-1.0, 0.0], [1.0, 0.0], None, &GridPathConfig::default()).unwrap();
        assert!(!s.blocked);
        assert!(s.path.iter().all(|p| !(p[0].abs() < 0.1 && p[1] < 1.0)), "the path crosses the wall");
        assert!(s.path.iter().any(|p| p[1] > 1.0));
        // Heading up, round the wall, as far out as the goal is.
        assert!(s.subgoal[1] > 0.5, "the carrot leads up, around the wall: {:?}", s.subgoal);
        assert!(((s.subgoal[0] + 1.0).hypot(s.subgoal[1]) - 2.0).abs() < 1e-9);
        assert!(s.path_length_m > 2.5);
    }

    #[test]
    fn a_near_goal_with_a_free_way_is_approached_along_the_grid_path() {
        let g = grid(|x, y| x.abs() < 0.1 && y < 0.0);
        let config = GridPathConfig::default();
        let near = plan_subgoal(&g, [-0.4, -0.3], [0.4, -0.3], None, &config).unwrap();
        assert!(near.path_length_m > 0.8, "round the wall's end: {}", near.path_length_m);
        let mut roomy = config.clone();
        roomy.final_approach_m = 2.0;
        let approach = near.final_approach(&roomy, 0.1).expect("within 2 m");
        assert_eq!(*approach.last().unwrap(), [0.4, -0.3]);
        assert!(approach.windows(2).all(|w| (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]) < 0.2));
        assert!(near.final_approach(&GridPathConfig { final_approach_m: 0.5, ..config.clone() }, 0.1).is_none());
        // Far, or through a wall: no approach.
        let far = plan_subgoal(&g, [-1.5, 1.5], [1.5, -1.5], None, &roomy).unwrap();
        assert!(far.final_approach(&roomy, 0.1).is_none());
        let walled = grid(|x, _| x.abs() < 0.1);
        let blocked = plan_subgoal(&walled, [-0.3, 0.0], [0.3, 0.0], None, &roomy).unwrap();
        assert!(blocked.blocked && blocked.final_approach(&roomy, 0.1).is_none());
    }

    #[test]
    fn a_closed_wall_is_crossed_only_as_the_last_resort_and_reported() {
        let g = grid(|x, _| x.abs() < 0.1);
        let s = plan_subgoal(&g, [-1.0, 0.0], [1.0, 0.0], None, &GridPathConfig::default()).unwrap();
        assert!(s.blocked);
        // Straight through: no detour helps.
        assert!(s.path_length_m < 2.2, "{}", s.path_length_m);
    }

    #[test]
    fn a_goal_beyond_the_grid_leaves_through_the_nearest_border() {
        let g = grid(|_, _| false);
        let s = plan_subgoal(&g, [0.0, 0.0], [10.0, 0.5], None, &GridPathConfig::default()).unwrap();
        assert!(!s.goal_in_grid && !s.blocked);
        let end = *s.path.last().unwrap();
        assert!(end[0] > 1.9, "{end:?}");
        assert!((s.subgoal[0] - 10.0).abs() < 0.1 && s.subgoal[1].abs() < 0.6, "{:?}", s.subgoal);
        // A robot off the grid gets nothing.
        assert!(plan_subgoal(&g, [5.0, 0.0], [10.0, 0.0], None, &GridPathConfig::default()).is_none());
    }

    #[test]
    fn a_goal_inside_an_obstacle_is_approached_at_the_nearest_free_cell() {
        // A block from x = 0.8 to 1.6; the goal 0.1 m inside its face.
        let g = grid(|x, y| (0.8..1.6).contains(&x) && y.abs() < 0.5);
        let config = GridPathConfig::default();
        let s = plan_subgoal(&g, [-1.0, 0.0], [0.9, 0.0], None, &config).unwrap();
        assert!(!s.blocked, "the free cell before the face is reachable");
        assert!(s.goal_moved_m > 0.05 && s.goal_moved_m < 0.2, "{}", s.goal_moved_m);
        let end = *s.path.last().unwrap();
        assert!(end[0] < 0.8 && end[1].abs() < 0.06, "{end:?}");
        // Nothing free within goal_search_m: the goal's own cell, and the path is blocked.
        let strict = GridPathConfig { goal_search_m: 0.05, ..config };
        let s = plan_subgoal(&g, [-1.0, 0.0], [1.2, 0.0], None, &strict).unwrap();
        assert!(s.blocked && s.goal_moved_m == 0.0);
    }

    #[test]
    fn the_previous_way_round_is_kept_unless_another_is_clearly_shorter() {
        // A post a little below the straight line: round the top is shorter, round the bottom
        // only a little longer.
        let g = grid(|x, y| x.abs() < 0.2 && (-0.9..0.1).contains(&y));
        let config = GridPathConfig::default();
        let goal = [1.5, 0.0];
        let fresh = plan_subgoal(&g, [-1.5, 0.0], goal, None, &config).unwrap();
        assert!(fresh.path.iter().any(|p| p[1] > 0.1), "round the top without history");
        let bottom = [[-1.5, 0.0], [-0.4, -1.1], [0.4, -1.1], [1.5, 0.0]];
        let kept = plan_subgoal(&g, [-1.5, 0.0], goal, Some(&bottom), &config).unwrap();
        assert!(kept.path.iter().all(|p| p[1] < 0.1), "kept round the bottom");
        let none = GridPathConfig { hysteresis: 0.0, ..config };
        let again = plan_subgoal(&g, [-1.5, 0.0], goal, Some(&bottom), &none).unwrap();
        assert_eq!(again.path, fresh.path, "hysteresis 0 ignores the history");
    }

    #[test]
    fn the_same_inputs_give_the_same_path() {
        let g = grid(|x, y| (x - 0.3).abs() < 0.2 && y.abs() < 0.5);
        let a = plan_subgoal(&g, [-1.0, 0.0], [1.2, 0.0], None, &GridPathConfig::default()).unwrap();
        let b = plan_subgoal(&g, [-1.0, 0.0], [1.2, 0.0], None, &GridPathConfig::default()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_values_are_refused_by_name() {
        let c = GridPathConfig { lookahead_m: 0.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().within("grid_path").field, "grid_path.lookahead_m");
        let c = GridPathConfig { cost_weight: f64::NAN, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "cost_weight");
        let c = GridPathConfig { hysteresis: 1.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "hysteresis");
        let c = GridPathConfig { goal_search_m: -1.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().field, "goal_search_m");
        assert!(GridPathConfig::default().validate().is_ok());
    }
}
