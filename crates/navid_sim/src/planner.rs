//! Planning on the known world: an occupancy grid from parry2d point queries, a distance
//! transform for clearance, A* that prefers the middle of free space, and path shortening.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::scene::SceneGeometry;

/// Occupancy and clearance over the world's bounds.
pub struct PlanningGrid {
    pub resolution_m: f32,
    pub origin: [f32; 2],
    pub cols: usize,
    pub rows: usize,
    /// Distance (m) from each cell centre to the nearest occupied cell (its edge).
    pub clearance: Vec<f32>,
}

impl PlanningGrid {
    pub fn new(scene: &SceneGeometry, resolution_m: f32) -> PlanningGrid {
        let b = scene.world.bounds;
        let cols = (b.width() / resolution_m).ceil() as usize;
        let rows = (b.height() / resolution_m).ceil() as usize;
        let mut occupied = vec![false; cols * rows];
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = (b.min[0] + (c as f32 + 0.5) * resolution_m, b.min[1] + (r as f32 + 0.5) * resolution_m);
                let edge = c == 0 || r == 0 || c + 1 == cols || r + 1 == rows;
                occupied[r * cols + c] = edge || scene.contains(x, y);
            }
        }
        // Conservative: a cell centre's distance to the nearest occupied cell's edge, not centre.
        let clearance = distance_transform(&occupied, cols, rows, resolution_m)
            .into_iter()
            .map(|d| (d - 0.5 * resolution_m).max(0.0))
            .collect();
        PlanningGrid { resolution_m, origin: b.min, cols, rows, clearance }
    }

    pub fn cell(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let c = ((p[0] as f32 - self.origin[0]) / self.resolution_m).floor();
        let r = ((p[1] as f32 - self.origin[1]) / self.resolution_m).floor();
        (c >= 0.0 && r >= 0.0 && (c as usize) < self.cols && (r as usize) < self.rows)
            .then_some((c as usize, r as usize))
    }

    pub fn centre(&self, c: usize, r: usize) -> [f64; 2] {
        [
            (self.origin[0] + (c as f32 + 0.5) * self.resolution_m) as f64,
            (self.origin[1] + (r as f32 + 0.5) * self.resolution_m) as f64,
        ]
    }

    pub fn clearance_at(&self, p: [f64; 2]) -> f32 {
        self.cell(p).map_or(0.0, |(c, r)| self.clearance[r * self.cols + c])
    }

    /// Cells whose clearance exceeds `min_clearance_m`, as centres (for sampling starts and goals).
    pub fn free_cells(&self, min_clearance_m: f32) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for r in 0..self.rows {
            for c in 0..self.cols {
                if self.clearance[r * self.cols + c] > min_clearance_m {
                    out.push((c, r));
                }
            }
        }
        out
    }

    /// Is the straight segment a..b at least `min_clearance_m` from obstacles everywhere?
    pub fn segment_clear(&self, a: [f64; 2], b: [f64; 2], min_clearance_m: f32) -> bool {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let steps = (len / (self.resolution_m as f64 * 0.5)).ceil().max(1.0) as usize;
        (0..=steps).all(|i| {
            let t = i as f64 / steps as f64;
            self.clearance_at([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]) > min_clearance_m
        })
    }

    /// A* over 8-connected cells with clearance above `min_clearance_m`; the step cost grows
    /// near obstacles so routes keep to the middle of corridors. Returns cell centres.
    pub fn astar(&self, start: [f64; 2], goal: [f64; 2], min_clearance_m: f32) -> Option<Vec<[f64; 2]>> {
        let (sc, sr) = self.cell(start)?;
        let (gc, gr) = self.cell(goal)?;
        let free = |c: usize, r: usize| self.clearance[r * self.cols + c] > min_clearance_m;
        if !free(sc, sr) || !free(gc, gr) {
            return None;
        }
        let n = self.cols * self.rows;
        let mut cost = vec![f32::INFINITY; n];
        let mut parent = vec![u32::MAX; n];
        let mut open = BinaryHeap::new();
        let start_i = sr * self.cols + sc;
        let goal_i = gr * self.cols + gc;
        cost[start_i] = 0.0;
        let h = |c: usize, r: usize| {
            let (dx, dy) = (c as f32 - gc as f32, r as f32 - gr as f32);
            (dx * dx + dy * dy).sqrt()
        };
        open.push(Open { f: h(sc, sr), index: start_i as u32 });
        while let Some(Open { index, .. }) = open.pop() {
            let i = index as usize;
            if i == goal_i {
                break;
            }
            let (c, r) = (i % self.cols, i / self.cols);
            for (dc, dr, step) in NEIGHBOURS {
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if nc < 0 || nr < 0 || nc as usize >= self.cols || nr as usize >= self.rows {
                    continue;
                }
                let (nc, nr) = (nc as usize, nr as usize);
                if !free(nc, nr) {
                    continue;
                }
                let j = nr * self.cols + nc;
                let near = 1.0 + 0.6 / (self.clearance[j] - min_clearance_m + 0.15);
                let g = cost[i] + step * near;
                if g < cost[j] {
                    cost[j] = g;
                    parent[j] = i as u32;
                    open.push(Open { f: g + h(nc, nr), index: j as u32 });
                }
            }
        }
        if !cost[goal_i].is_finite() {
            return None;
        }
        let mut cells = vec![goal_i];
        while let Some(&last) = cells.last() {
            if last == start_i {
                break;
            }
            cells.push(parent[last] as usize);
        }
        cells.reverse();
        let mut path: Vec<[f64; 2]> = cells.iter().map(|&i| self.centre(i % self.cols, i / self.cols)).collect();
        if let Some(first) = path.first_mut() {
            *first = start;
        }
        if let Some(last) = path.last_mut() {
            *last = goal;
        }
        Some(path)
    }
}

const D: f32 = std::f32::consts::SQRT_2;
const NEIGHBOURS: [(i64, i64, f32); 8] =
    [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, D), (1, -1, D), (-1, 1, D), (-1, -1, D)];

#[derive(PartialEq)]
struct Open {
    f: f32,
    index: u32,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.total_cmp(&self.f).then_with(|| other.index.cmp(&self.index))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Two-pass 8-neighbour chamfer distance (error under 8 %), in metres.
fn distance_transform(occupied: &[bool], cols: usize, rows: usize, res: f32) -> Vec<f32> {
    let big = f32::MAX / 4.0;
    let mut d: Vec<f32> = occupied.iter().map(|&o| if o { 0.0 } else { big }).collect();
    let (a, b) = (res, res * D);
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            let mut v = d[i];
            if c > 0 {
                v = v.min(d[i - 1] + a);
            }
            if r > 0 {
                v = v.min(d[i - cols] + a);
                if c > 0 {
                    v = v.min(d[i - cols - 1] + b);
                }
                if c + 1 < cols {
                    v = v.min(d[i - cols + 1] + b);
                }
            }
            d[i] = v;
        }
    }
    for r in (0..rows).rev() {
        for c in (0..cols).rev() {
            let i = r * cols + c;
            let mut v = d[i];
            if c + 1 < cols {
                v = v.min(d[i + 1] + a);
            }
            if r + 1 < rows {
                v = v.min(d[i + cols] + a);
                if c + 1 < cols {
                    v = v.min(d[i + cols + 1] + b);
                }
                if c > 0 {
                    v = v.min(d[i + cols - 1] + b);
                }
            }
            d[i] = v;
        }
    }
    d
}

/// Drop waypoints while the shortcut keeps `min_clearance_m`, then resample every `step_m`.
pub fn shorten(grid: &PlanningGrid, path: &[[f64; 2]], min_clearance_m: f32, step_m: f64) -> Vec<[f64; 2]> {
    if path.len() < 3 {
        return resample(path, step_m);
    }
    let mut kept = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut j = path.len() - 1;
        while j > i + 1 && !grid.segment_clear(path[i], path[j], min_clearance_m) {
            j -= 1;
        }
        kept.push(path[j]);
        i = j;
    }
    resample(&kept, step_m)
}

/// Points every `step_m` along a polyline (ends included).
pub fn resample(path: &[[f64; 2]], step_m: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let Some(&first) = path.first() else { return out };
    out.push(first);
    let mut carry = 0.0;
    for seg in path.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let mut s = step_m - carry;
        while s <= len {
            let t = s / len;
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            s += step_m;
        }
        carry = len - (s - step_m);
    }
    if let (Some(&last), Some(&end)) = (out.last(), path.last()) {
        if (last[0] - end[0]).abs() + (last[1] - end[1]).abs() > 1e-6 {
            out.push(end);
        }
    }
    out
}

pub fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2).map(|s| ((s[1][0] - s[0][0]).powi(2) + (s[1][1] - s[0][1]).powi(2)).sqrt()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;

    fn wall_world() -> SceneGeometry {
        // A 10 x 6 m room split by a wall with a 1.4 m gap near the top.
        let w = World::from_yaml(
            r#"
name: gap
kind: indoor
bounds: {min: [0, 0], max: [10, 6]}
materials: {m: {kind: solid, color: [0.5, 0.5, 0.5]}}
floor: {material: m}
ceiling: {height: 2.5, material: m}
walls:
  - {points: [[5, 0], [5, 4.3]], thickness: 0.15, height: 2.5, material: m}
"#,
            "gap",
        )
        .unwrap();
        SceneGeometry::new(&w)
    }

    #[test]
    fn astar_goes_through_the_gap_and_shortcuts_keep_clearance() {
        let scene = wall_world();
        let grid = PlanningGrid::new(&scene, 0.1);
        let path = grid.astar([2.0, 1.0], [8.0, 1.0], 0.35).expect("a route through the gap");
        assert!(path.iter().any(|p| (p[0] - 5.0).abs() < 0.2 && p[1] > 4.4), "crosses x = 5 in the gap");
        for p in &path {
            assert!(scene.clearance(p[0] as f32, p[1] as f32) > 0.3, "{p:?}");
        }
        let short = shorten(&grid, &path, 0.35, 0.1);
        assert!(path_length(&short) < path_length(&path));
        assert!(path_length(&short) > 9.5, "still goes round the wall (straight: 6 m)");
        for p in &short {
            assert!(scene.clearance(p[0] as f32, p[1] as f32) > 0.3, "{p:?}");
        }
        // A goal inside the wall, or one that needs more clearance than the gap has, fails.
        assert!(grid.astar([2.0, 1.0], [5.0, 2.0], 0.35).is_none());
        assert!(grid.astar([2.0, 1.0], [8.0, 1.0], 0.9).is_none());
    }

    #[test]
    fn resample_spaces_points_evenly() {
        let r = resample(&[[0.0, 0.0], [1.0, 0.0], [1.0, 0.55]], 0.1);
        assert_eq!(r.first(), Some(&[0.0, 0.0]));
        assert_eq!(r.last(), Some(&[1.0, 0.55]));
        for pair in r.windows(2).take(r.len() - 2) {
            let d = ((pair[1][0] - pair[0][0]).powi(2) + (pair[1][1] - pair[0][1]).powi(2)).sqrt();
            assert!(d <= 0.1 + 1e-9 && d > 0.06, "{d}");
        }
    }
}
