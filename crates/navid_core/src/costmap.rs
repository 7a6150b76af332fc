//! The collision cost grid from a TSDF: obstacle cells hold a surface (or the inside of one)
//! between `ground_clearance_m` and `robot_height_m`; observed cells hold any fused voxel. The
//! cost is a smooth, non-negative function of the Euclidean distance to the nearest obstacle —
//! `obstacle_cost · (1 - d / safety_distance)²` inside the safety distance, 0 beyond, so value
//! and slope are continuous — raised to `unobserved_cost` where nothing was seen, then Gaussian
//! smoothed so that its interpolation (navid_core::costgrid) has a useful gradient.

use serde::{Deserialize, Serialize};

use crate::checks::{check, memory_within, within, FieldError};
use crate::costgrid::CostGrid;
use crate::tsdf::Tsdf;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostmapConfig {
    /// The grid spans ±this around the robot in odom x and y.
    pub half_extent_m: f64,
    pub ground_clearance_m: f64,
    pub robot_height_m: f64,
    pub safety_distance_m: f64,
    pub obstacle_cost: f32,
    pub unobserved_cost: f32,
    pub smoothing_sigma_m: f64,
    /// Voxels with less fused weight are ignored.
    pub min_weight: f32,
    /// A voxel in the height band is an obstacle when its fused signed distance is below this
    /// (metres; negative: that far behind the fused surface). Voxels just behind a surface are
    /// where every view agrees something is; a voxel straddling a surface that noisy views put
    /// at different depths averages near zero, and counting it thickens walls towards the robot.
    /// The default, 1.5 voxels behind, is what estimated depth needs (README, Perception); the
    /// map's obstacle faces sit that much behind the fused surface, inside the safety distance.
    pub obstacle_below_sdf_m: f64,
    /// Obstacle cells farther than this from observed free space are treated as unobserved: they
    /// hold only the negative distances behind a surface (the truncation band, thickened by depth
    /// noise), never seen themselves. The visible face of every obstacle stays. 0 keeps all.
    pub max_behind_free_m: f64,
}

impl Default for CostmapConfig {
    fn default() -> Self {
        CostmapConfig {
            half_extent_m: 6.0,
            ground_clearance_m: 0.1,
            robot_height_m: 0.8,
            safety_distance_m: 0.6,
            obstacle_cost: 1.0,
            unobserved_cost: 0.3,
            smoothing_sigma_m: 0.1,
            min_weight: 1.0,
            obstacle_below_sdf_m: -0.075,
            max_behind_free_m: 0.1,
        }
    }
}

/// The most memory the cost grid and its working arrays may take: 1 GiB.
pub const MAX_GRID_BYTES: f64 = 1_073_741_824.0;
/// Bytes per cell of the grid while it is built (costs, masks, the distance transform's f64s).
const GRID_BYTES_PER_CELL: f64 = 40.0;
/// The largest cost a cell may be given (costs are f32 and summed along paths).
pub const MAX_COST: f64 = 1e6;

impl CostmapConfig {
    /// Every field in its range.
    pub fn validate(&self) -> Result<(), FieldError> {
        within("half_extent_m", self.half_extent_m, 0.05, 100.0, "m")?;
        within("ground_clearance_m", self.ground_clearance_m, -10.0, 10.0, "m")?;
        check(
            self.robot_height_m > self.ground_clearance_m && self.robot_height_m <= 10.0,
            "robot_height_m",
            self.robot_height_m,
            "must be above ground_clearance_m and at most 10 m",
        )?;
        within("safety_distance_m", self.safety_distance_m, 0.01, 10.0, "m")?;
        within("obstacle_cost", self.obstacle_cost as f64, 0.0, MAX_COST, "")?;
        within("unobserved_cost", self.unobserved_cost as f64, 0.0, MAX_COST, "")?;
        check(
            self.smoothing_sigma_m == 0.0 || (0.001..=2.0).contains(&self.smoothing_sigma_m),
            "smoothing_sigma_m",
            self.smoothing_sigma_m,
            "must be 0 (no smoothing) or from 0.001 m to 2 m",
        )?;
        within("min_weight", self.min_weight as f64, 0.0, 1e6, "")?;
        within("obstacle_below_sdf_m", self.obstacle_below_sdf_m, -1.0, 1.0, "m")?;
        within("max_behind_free_m", self.max_behind_free_m, 0.0, 10.0, "m")
    }

    /// The grid at `resolution_m` (the TSDF's voxel) within [`MAX_GRID_BYTES`].
    pub fn validate_at(&self, resolution_m: f64) -> Result<(), FieldError> {
        self.validate()?;
        let n = self.cells_per_side(resolution_m) as f64;
        memory_within("half_extent_m", self.half_extent_m, n * n, GRID_BYTES_PER_CELL, MAX_GRID_BYTES)
    }

    /// Cells along each side of the square grid at `resolution_m`.
    pub fn cells_per_side(&self, resolution_m: f64) -> usize {
        (2.0 * self.half_extent_m / resolution_m).ceil() as usize
    }
}

/// Per-cell masks of a grid (row-major like the cost grid).
#[derive(Clone, Debug, PartialEq)]
pub struct Occupancy {
    pub obstacle: Vec<bool>,
    pub observed: Vec<bool>,
}

/// Stands for "no obstacle" in the squared transform; finite so the lower envelope stays exact.
const FAR: f64 = 1e18;

/// Squared Euclidean distance transform in one dimension (Felzenszwalb & Huttenlocher's lower
/// envelope of parabolas).
fn edt_1d(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let mut s;
        loop {
            let p = v[k];
            s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                break;
            }
        }
        if s <= z[k] {
            v[k] = q; // only when k == 0: q's parabola covers everything so far
        } else {
            k += 1;
            v[k] = q;
            z[k] = s;
        }
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - v[k] as f64;
        *o = d * d + f[v[k]];
    }
}

/// Distance (in cells) from every cell to the nearest `true` cell; +inf when there is none.
pub fn distance_transform(mask: &[bool], width: usize, height: usize) -> Vec<f64> {
    let n = width.max(height);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    let mut grid: Vec<f64> = mask.iter().map(|&m| if m { 0.0 } else { FAR }).collect();
    let (mut col, mut out) = (vec![0.0; height], vec![0.0; height]);
    for i in 0..width {
        for j in 0..height {
            col[j] = grid[j * width + i];
        }
        edt_1d(&col, &mut out, &mut v, &mut z);
        for j in 0..height {
            grid[j * width + i] = out[j];
        }
    }
    let mut row_out = vec![0.0; width];
    for j in 0..height {
        let row = grid[j * width..(j + 1) * width].to_vec();
        edt_1d(&row, &mut row_out, &mut v, &mut z);
        grid[j * width..(j + 1) * width].copy_from_slice(&row_out);
    }
    grid.iter().map(|&d| if d >= FAR / 2.0 { f64::INFINITY } else { d.sqrt() }).collect()
}

/// Separable Gaussian blur with edge values replicated. Both passes are written as sums of
/// whole contiguous runs (a padded row shifted per tap; whole rows per tap), which the compiler
/// vectorises.
pub fn gaussian_blur(values: &mut [f32], width: usize, height: usize, sigma_cells: f64) {
    // Below a thousandth of a cell the kernel is the identity (and its centre tap 0/0).
    if sigma_cells.is_nan() || sigma_cells < 1e-3 || width == 0 || height == 0 {
        return;
    }
    let r = (3.0 * sigma_cells).ceil() as usize;
    let mut kernel: Vec<f32> = (0..=2 * r)
        .map(|k| (-((k as f64 - r as f64).powi(2)) / (2.0 * sigma_cells * sigma_cells)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    // Along x: each row padded with its edge values, then one shifted run per tap.
    let mut padded = vec![0f32; width + 2 * r];
    let mut tmp = vec![0f32; values.len()];
    for j in 0..height {
        let row = &values[j * width..(j + 1) * width];
        padded[..r].fill(row[0]);
        padded[r..r + width].copy_from_slice(row);
        padded[r + width..].fill(row[width - 1]);
        let out = &mut tmp[j * width..(j + 1) * width];
        for (k, w) in kernel.iter().enumerate() {
            for (o, p) in out.iter_mut().zip(&padded[k..k + width]) {
                *o += w * p;
            }
        }
    }
    // Along y: each output row is a weighted sum of whole input rows (edge rows replicated).
    values.fill(0.0);
    for j in 0..height {
        for (k, w) in kernel.iter().enumerate() {
            let src = (j + k).saturating_sub(r).min(height - 1);
            let (out, inp) = (&mut values[j * width..(j + 1) * width], &tmp[src * width..(src + 1) * width]);
            for (o, p) in out.iter_mut().zip(inp.iter()) {
                *o += w * p;
            }
        }
    }
}

/// Obstacle and observed masks of the square grid around `robot`, at the TSDF's voxel size,
/// aligned with its columns. Returns (origin of cell (0, 0)'s corner, cells per side, masks).
pub fn occupancy(tsdf: &Tsdf, robot: [f64; 2], config: &CostmapConfig) -> ([f64; 2], usize, Occupancy) {
    let v = tsdf.config().voxel_m;
    let n = config.cells_per_side(v);
    let corner = robot.map(|c| (c / v).floor() as i64 - (n / 2) as i64);
    let origin = corner.map(|c| c as f64 * v);
    let t_origin = tsdf.origin();
    let t_corner = t_origin.map(|c| (c / v).round() as i64);
    let (tn, _) = tsdf.dims();
    let mut obstacle = vec![false; n * n];
    let mut observed = vec![false; n * n];
    // Voxel layers whose centres (z_min + (l + 1/2) v) lie in the obstacle height band.
    let layer = |z: f64| (z - tsdf.config().z_min_m) / v - 0.5;
    let n_z = tsdf.dims().1 as f64;
    let band = (
        layer(config.ground_clearance_m).ceil().clamp(0.0, n_z) as usize,
        (layer(config.robot_height_m).floor() + 1.0).clamp(0.0, n_z) as usize,
    );
    for j in 0..n {
        let tj = corner[1] + j as i64 - t_corner[1];
        if !(0..tn as i64).contains(&tj) {
            continue;
        }
        for i in 0..n {
            let ti = corner[0] + i as i64 - t_corner[0];
            if !(0..tn as i64).contains(&ti) {
                continue;
            }
            let (sdf, weight) = tsdf.column_slices(ti as usize, tj as usize);
            let k = j * n + i;
            observed[k] = weight.iter().any(|w| *w >= config.min_weight);
            if observed[k] {
                obstacle[k] = (band.0..band.1)
                    .any(|l| weight[l] >= config.min_weight && (sdf[l] as f64) < config.obstacle_below_sdf_m);
            }
        }
    }
    let reach = (config.max_behind_free_m / v).round() as usize;
    if config.max_behind_free_m > 0.0 {
        keep_visible_faces(&mut obstacle, &mut observed, n, reach.max(1));
    }
    (origin, n, Occupancy { obstacle, observed })
}

/// Obstacle cells with no observed free cell within `reach` cells (Chebyshev) become unobserved.
fn keep_visible_faces(obstacle: &mut [bool], observed: &mut [bool], n: usize, reach: usize) {
    let free: Vec<bool> = obstacle.iter().zip(observed.iter()).map(|(o, s)| *s && !*o).collect();
    let near_free = dilate(&free, n, reach);
    for k in 0..n * n {
        if obstacle[k] && !near_free[k] {
            obstacle[k] = false;
            observed[k] = false;
        }
    }
}

/// Square (Chebyshev) dilation by `r` cells of an n x n mask, in two separable passes.
fn dilate(mask: &[bool], n: usize, r: usize) -> Vec<bool> {
    let pass = |src: &[bool], along_rows: bool| -> Vec<bool> {
        let mut out = vec![false; n * n];
        for line in 0..n {
            let at = |i: usize| if along_rows { line * n + i } else { i * n + line };
            // Running count of set cells in the window [i - r, i + r].
            let mut count = (0..=r.min(n - 1)).filter(|&i| src[at(i)]).count();
            for i in 0..n {
                out[at(i)] = count > 0;
                if i + r + 1 < n && src[at(i + r + 1)] {
                    count += 1;
                }
                if i >= r && src[at(i - r)] {
                    count -= 1;
                }
            }
        }
        out
    };
    pass(&pass(mask, true), false)
}

/// The smoothed cost grid (odom frame) around `robot`.
pub fn cost_grid(tsdf: &Tsdf, robot: [f64; 2], config: &CostmapConfig) -> CostGrid {
    let v = tsdf.config().voxel_m;
    let (origin, n, occ) = occupancy(tsdf, robot, config);
    cost_from_occupancy(&occ, origin, n, v, config)
}

/// The cost grid of given masks (exposed for tests and for ground-truth maps).
pub fn cost_from_occupancy(
    occ: &Occupancy,
    origin: [f64; 2],
    n: usize,
    resolution_m: f64,
    config: &CostmapConfig,
) -> CostGrid {
    let dist = distance_transform(&occ.obstacle, n, n);
    let mut cells: Vec<f32> = dist
        .iter()
        .zip(&occ.observed)
        .map(|(&d_cells, &seen)| {
            let d = d_cells * resolution_m;
            let near = if d < config.safety_distance_m { (1.0 - d / config.safety_distance_m).powi(2) } else { 0.0 };
            let c = config.obstacle_cost * near as f32;
            if seen {
                c
            } else {
                c.max(config.unobserved_cost)
            }
        })
        .collect();
    gaussian_blur(&mut cells, n, n, config.smoothing_sigma_m / resolution_m);
    CostGrid { resolution_m, origin, width: n, height: n, cells, outside_cost: config.unobserved_cost }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilation_is_a_square_window_and_hidden_obstacle_cells_become_unobserved() {
        let n = 7;
        let mut m = vec![false; n * n];
        m[3 * n + 3] = true;
        let d = dilate(&m, n, 1);
        assert_eq!(d.iter().filter(|v| **v).count(), 9);
        assert!(d[2 * n + 2] && d[4 * n + 4] && !d[n + 3]);
        // A wall two cells thick seen from the left: free columns 0..3, obstacle 3..7 (the back
        // part is only the band behind the surface).
        let observed = vec![true; n * n];
        let obstacle: Vec<bool> = (0..n * n).map(|k| k % n >= 3).collect();
        let (mut o, mut s) = (obstacle.clone(), observed.clone());
        keep_visible_faces(&mut o, &mut s, n, 2);
        for row in 0..n {
            assert_eq!(
                (0..n).map(|c| o[row * n + c]).collect::<Vec<_>>(),
                [false, false, false, true, true, false, false]
            );
            assert!(!s[row * n + 6] && s[row * n + 4]);
        }
    }

    #[test]
    fn distance_transform_is_euclidean() {
        let (w, h) = (9, 7);
        let mut mask = vec![false; w * h];
        mask[3 * w + 4] = true;
        mask[6 * w] = true;
        let d = distance_transform(&mask, w, h);
        for j in 0..h {
            for i in 0..w {
                let a = (((i as f64) - 4.0).powi(2) + ((j as f64) - 3.0).powi(2)).sqrt();
                let b = ((i as f64).powi(2) + ((j as f64) - 6.0).powi(2)).sqrt();
                assert!((d[j * w + i] - a.min(b)).abs() < 1e-9, "({i}, {j})");
            }
        }
        assert!(distance_transform(&[false; 6], 3, 2).iter().all(|d| d.is_infinite()));
    }

    #[test]
    fn blur_keeps_constants_and_mass_in_the_middle() {
        let mut flat = vec![2.0f32; 100];
        gaussian_blur(&mut flat, 10, 10, 1.5);
        assert!(flat.iter().all(|v| (v - 2.0).abs() < 1e-5));
        let mut spike = vec![0.0f32; 21 * 21];
        spike[10 * 21 + 10] = 1.0;
        gaussian_blur(&mut spike, 21, 21, 1.0);
        assert!((spike.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        assert!(spike[10 * 21 + 10] > spike[10 * 21 + 11] && spike[10 * 21 + 11] > spike[10 * 21 + 12]);
    }

    #[test]
    fn cost_falls_from_obstacles_and_unseen_space_costs() {
        let n = 40;
        let mut occ = Occupancy { obstacle: vec![false; n * n], observed: vec![true; n * n] };
        occ.obstacle[20 * n + 20] = true;
        for j in 0..n {
            occ.observed[j * n] = false;
        }
        let cfg = CostmapConfig { smoothing_sigma_m: 0.0, ..CostmapConfig::default() };
        let g = cost_from_occupancy(&occ, [0.0, 0.0], n, 0.05, &cfg);
        let at = |i: usize, j: usize| g.cells[j * n + i];
        assert_eq!(at(20, 20), 1.0);
        assert!(at(22, 20) < at(21, 20) && at(21, 20) < 1.0);
        assert_eq!(at(20 + 12, 20), 0.0, "beyond the safety distance");
        assert_eq!(at(0, 5), cfg.unobserved_cost);
        assert!(g.cells.iter().all(|c| *c >= 0.0));
    }
}
