//! A 2-D cost grid in a metric frame and its C¹ interpolation with an analytic gradient, the
//! collision cost C(·) that guidance differentiates.
//!
//! Layout follows nav_msgs/OccupancyGrid: `origin` is the metric position of the outer corner of
//! cell (0, 0), cells are `resolution_m` wide, row-major with x (columns) fastest, and the value
//! of a cell belongs to its centre, `origin + (i + 0.5, j + 0.5) · resolution`. Interpolation is
//! bicubic convolution with the Catmull-Rom kernel (Keys, a = -1/2): it passes through every cell
//! value, is continuous with a continuous gradient everywhere, reproduces linear fields exactly,
//! and may overshoot slightly next to a step. Cells beyond the grid count as `outside_cost`.

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CostGridError {
    #[error("cost grid of {width}x{height} cells needs {expected} values, got {got}")]
    Size { width: usize, height: usize, expected: usize, got: usize },
    #[error("cost grid resolution {0} m must be positive and finite")]
    Resolution(f64),
    #[error("cost grid cell {index} is {value}; costs must be finite and non-negative")]
    Value { index: usize, value: f32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct CostGrid {
    pub resolution_m: f64,
    /// Metric (x, y) of the outer corner of cell (0, 0).
    pub origin: [f64; 2],
    pub width: usize,
    pub height: usize,
    /// Row-major, `cells[j * width + i]` for column i (x) and row j (y).
    pub cells: Vec<f32>,
    /// Cost of cells beyond the grid (unobserved space).
    pub outside_cost: f32,
}

/// Catmull-Rom weights of the four samples at offsets -1, 0, 1, 2 for a fraction t in [0, 1),
/// and their derivatives with respect to t.
fn catmull_rom(t: f64) -> ([f64; 4], [f64; 4]) {
    let (t2, t3) = (t * t, t * t * t);
    (
        [
            (-t3 + 2.0 * t2 - t) / 2.0,
            (3.0 * t3 - 5.0 * t2 + 2.0) / 2.0,
            (-3.0 * t3 + 4.0 * t2 + t) / 2.0,
            (t3 - t2) / 2.0,
        ],
        [
            (-3.0 * t2 + 4.0 * t - 1.0) / 2.0,
            (9.0 * t2 - 10.0 * t) / 2.0,
            (-9.0 * t2 + 8.0 * t + 1.0) / 2.0,
            (3.0 * t2 - 2.0 * t) / 2.0,
        ],
    )
}

impl CostGrid {
    pub fn new(
        resolution_m: f64,
        origin: [f64; 2],
        width: usize,
        height: usize,
        cells: Vec<f32>,
        outside_cost: f32,
    ) -> Result<CostGrid, CostGridError> {
        if !(resolution_m > 0.0 && resolution_m.is_finite()) {
            return Err(CostGridError::Resolution(resolution_m));
        }
        if cells.len() != width * height {
            return Err(CostGridError::Size { width, height, expected: width * height, got: cells.len() });
        }
        if let Some((index, &value)) = cells.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
            return Err(CostGridError::Value { index, value });
        }
        Ok(CostGrid { resolution_m, origin, width, height, cells, outside_cost })
    }

    /// Metric centre of cell (i, j).
    pub fn cell_center(&self, i: usize, j: usize) -> [f64; 2] {
        [self.origin[0] + (i as f64 + 0.5) * self.resolution_m, self.origin[1] + (j as f64 + 0.5) * self.resolution_m]
    }

    /// The cell holding a metric point, if inside the grid.
    pub fn cell_of(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let u = ((p[0] - self.origin[0]) / self.resolution_m).floor();
        let v = ((p[1] - self.origin[1]) / self.resolution_m).floor();
        (u >= 0.0 && v >= 0.0 && (u as usize) < self.width && (v as usize) < self.height)
            .then_some((u as usize, v as usize))
    }

    /// The value of the cell under a metric point, `outside_cost` beyond the grid (no
    /// interpolation: what the controller's collision monitor compares).
    pub fn cell_value(&self, p: [f64; 2]) -> f32 {
        match self.cell_of(p) {
            Some((i, j)) => self.cells[j * self.width + i],
            None => self.outside_cost,
        }
    }

    fn value(&self, i: i64, j: i64) -> f64 {
        if i < 0 || j < 0 || i as usize >= self.width || j as usize >= self.height {
            self.outside_cost as f64
        } else {
            self.cells[j as usize * self.width + i as usize] as f64
        }
    }

    /// Interpolated cost at a metric point and its gradient (∂C/∂x, ∂C/∂y) per metre.
    pub fn sample(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        // Continuous cell coordinates with cell centres at integers.
        let u = (p[0] - self.origin[0]) / self.resolution_m - 0.5;
        let v = (p[1] - self.origin[1]) / self.resolution_m - 0.5;
        if !(u.is_finite() && v.is_finite()) {
            return (self.outside_cost as f64, [0.0, 0.0]);
        }
        let (i0, j0) = (u.floor(), v.floor());
        let (wu, du) = catmull_rom(u - i0);
        let (wv, dv) = catmull_rom(v - j0);
        let (i0, j0) = (i0 as i64, j0 as i64);
        let (mut c, mut gu, mut gv) = (0.0, 0.0, 0.0);
        for (b, (wvb, dvb)) in wv.iter().zip(&dv).enumerate() {
            let (mut row, mut drow) = (0.0, 0.0);
            for (a, (wua, dua)) in wu.iter().zip(&du).enumerate() {
                let x = self.value(i0 - 1 + a as i64, j0 - 1 + b as i64);
                row += wua * x;
                drow += dua * x;
            }
            c += wvb * row;
            gu += wvb * drow;
            gv += dvb * row;
        }
        (c, [gu / self.resolution_m, gv / self.resolution_m])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(f: impl Fn(f64, f64) -> f64) -> CostGrid {
        let (w, h, res, origin) = (20, 16, 0.05, [-0.3, 0.7]);
        let mut cells = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let x = origin[0] + (i as f64 + 0.5) * res;
                let y = origin[1] + (j as f64 + 0.5) * res;
                cells.push(f(x, y) as f32);
            }
        }
        CostGrid::new(res, origin, w, h, cells, 0.0).unwrap()
    }

    #[test]
    fn values_at_cell_centres_are_the_cells() {
        let g = grid(|x, y| (3.0 * x).sin().abs() + y * y);
        for (i, j) in [(0, 0), (5, 7), (19, 15), (10, 3)] {
            let (c, _) = g.sample(g.cell_center(i, j));
            assert!((c - g.cells[j * g.width + i] as f64).abs() < 1e-6, "({i}, {j})");
        }
        assert_eq!(g.cell_of(g.cell_center(4, 9)), Some((4, 9)));
        assert_eq!(g.cell_of([g.origin[0] - 1e-9, g.origin[1]]), None);
        // The corner of cell (0, 0) is the origin: no half-cell shift.
        assert_eq!(g.cell_of([g.origin[0] + 1e-9, g.origin[1] + 1e-9]), Some((0, 0)));
    }

    #[test]
    fn linear_fields_and_their_gradients_are_exact_inside() {
        let g = grid(|x, y| 4.0 + 3.0 * x - 1.5 * y);
        for p in [[0.12, 1.0], [0.3711, 1.234], [0.0, 0.95]] {
            let (c, grad) = g.sample(p);
            assert!((c - (4.0 + 3.0 * p[0] - 1.5 * p[1])).abs() < 1e-5, "{p:?}: {c}");
            assert!((grad[0] - 3.0).abs() < 1e-4 && (grad[1] + 1.5).abs() < 1e-4, "{grad:?}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let g = grid(|x, y| (4.0 * x).sin() * (3.0 * y).cos() + 1.0);
        let h = 1e-6;
        for k in 0..50 {
            let p = [-0.35 + 0.021 * k as f64, 0.65 + 0.0173 * k as f64];
            let (_, grad) = g.sample(p);
            let dx = (g.sample([p[0] + h, p[1]]).0 - g.sample([p[0] - h, p[1]]).0) / (2.0 * h);
            let dy = (g.sample([p[0], p[1] + h]).0 - g.sample([p[0], p[1] - h]).0) / (2.0 * h);
            assert!((grad[0] - dx).abs() < 1e-5 && (grad[1] - dy).abs() < 1e-5, "{p:?}: {grad:?} vs {dx}, {dy}");
        }
    }

    #[test]
    fn value_and_gradient_are_continuous_across_cell_borders() {
        let g = grid(|x, y| ((5.0 * x).sin() + (7.0 * y).cos()).abs());
        let border_x = g.origin[0] + 7.0 * g.resolution_m + 0.5 * g.resolution_m; // between two centres
        for y in [0.8, 0.93, 1.2] {
            let (a, ga) = g.sample([border_x - 1e-9, y]);
            let (b, gb) = g.sample([border_x + 1e-9, y]);
            assert!((a - b).abs() < 1e-7 && (ga[0] - gb[0]).abs() < 1e-5 && (ga[1] - gb[1]).abs() < 1e-5);
        }
    }

    #[test]
    fn outside_is_the_outside_cost_and_bad_grids_are_errors() {
        let g = CostGrid::new(0.1, [0.0, 0.0], 2, 2, vec![0.0; 4], 5.0).unwrap();
        assert_eq!(g.sample([100.0, 100.0]), (5.0, [0.0, 0.0]));
        assert_eq!(g.sample([f64::NAN, 0.0]).0, 5.0);
        assert!(matches!(CostGrid::new(0.1, [0.0, 0.0], 2, 2, vec![0.0; 3], 0.0), Err(CostGridError::Size { .. })));
        assert!(matches!(CostGrid::new(0.0, [0.0, 0.0], 1, 1, vec![0.0], 0.0), Err(CostGridError::Resolution(_))));
        assert!(matches!(
            CostGrid::new(0.1, [0.0, 0.0], 1, 1, vec![f32::NAN], 0.0),
            Err(CostGridError::Value { index: 0, .. })
        ));
    }
}
