//! The paper's path costs and their gradients (Sec. III-B, Eq. 4–6), and the guidance step that
//! moves diffusion samples against them.
//!
//! Everything is in metres in base_link. A sample is NoMaD's normalised deltas; its waypoints are
//! `W_t = Σ_{s≤t} unnormalise(n_s) · spacing`, so the gradient of a cost with respect to the
//! sample is `∂F/∂n_s = scale ⊙ spacing · Σ_{t≥s} ∂F/∂W_t` (the chain rule through the
//! cumulative sum and the linear un-normalisation), carried back analytically.

use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::actions::ActionStats;
use crate::checks::{count_within, within, FieldError};
use crate::costgrid::CostGrid;

/// Weights of Eq. 6 and the robot's size, with the paper's defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostWeights {
    /// α of Eq. 6.
    pub goal_weight: f64,
    /// β of Eq. 6.
    pub collision_weight: f64,
    /// σ_R of Eq. 5: half the robot's width.
    pub robot_half_width_m: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        CostWeights { goal_weight: 0.03, collision_weight: 0.006, robot_half_width_m: 0.2 }
    }
}

impl CostWeights {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("goal_weight", self.goal_weight, 0.0, 1e6, "")?;
        within("collision_weight", self.collision_weight, 0.0, 1e6, "")?;
        within("robot_half_width_m", self.robot_half_width_m, 0.0, 10.0, "m")
    }
}

/// Which sample the gradient is evaluated at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceTarget {
    /// The noisy sample x_{t-1} (the paper's Algorithm 1 and the reference code).
    NoisySample,
    /// The step's predicted clean sample x̂_0; the update still moves x_{t-1}.
    PredictedClean,
}

/// When and how hard to guide.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceConfig {
    pub enabled: bool,
    /// Guide after every denoising step whose timestep t is at most this (the reference: 6).
    pub last_steps_from: usize,
    /// s_t of Algorithm 1, the same for every guided step.
    pub scale: f64,
    pub target: GuidanceTarget,
}

impl Default for GuidanceConfig {
    fn default() -> Self {
        GuidanceConfig { enabled: true, last_steps_from: 6, scale: 1.0, target: GuidanceTarget::NoisySample }
    }
}

impl GuidanceConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("scale", self.scale, 0.0, 1e6, "")?;
        count_within("last_steps_from", self.last_steps_from, 0, 100_000)
    }

    pub fn guides_step(&self, t: usize) -> bool {
        self.enabled && t <= self.last_steps_from
    }
}

/// A cost grid with the pose of base_link in the grid's frame (odom), so costs can be read at
/// base_link points.
#[derive(Clone, Debug)]
pub struct GridInBase<'a> {
    pub grid: &'a CostGrid,
    pub grid_from_base: Isometry2<f64>,
}

impl GridInBase<'_> {
    /// Cost at a base_link point and its gradient in base_link axes.
    pub fn sample(&self, p: [f64; 2]) -> (f64, [f64; 2]) {
        let q = self.grid_from_base * Point2::new(p[0], p[1]);
        let (c, g) = self.grid.sample([q.x, q.y]);
        let g = self.grid_from_base.rotation.inverse() * Vector2::new(g[0], g[1]);
        (c, [g.x, g.y])
    }
}

/// F_g of Eq. 4: squared distance from the last waypoint to the goal, and ∂F_g/∂W_t.
pub fn goal_cost(waypoints: &[[f64; 2]], goal: [f64; 2]) -> (f64, Vec<[f64; 2]>) {
    let mut grad = vec![[0.0; 2]; waypoints.len()];
    let Some(last) = waypoints.last() else { return (0.0, grad) };
    let d = [last[0] - goal[0], last[1] - goal[1]];
    grad[waypoints.len() - 1] = [2.0 * d[0], 2.0 * d[1]];
    (d[0] * d[0] + d[1] * d[1], grad)
}

/// k_t of Eq. 5: rising linearly from 0 at the nearest waypoint to 1 at the farthest.
pub fn waypoint_weight(t: usize, n: usize) -> f64 {
    if n <= 1 {
        1.0
    } else {
        t as f64 / (n - 1) as f64
    }
}

/// The left unit normal of the path at waypoint t (from the segment W_{t-1} → W_t, W_{-1} the
/// robot) and its Jacobian with respect to that segment, `None` for a zero-length segment.
fn normal_of(segment: [f64; 2]) -> Option<([f64; 2], [[f64; 2]; 2])> {
    let len = segment[0].hypot(segment[1]);
    if len.is_nan() || len <= 1e-9 {
        return None;
    }
    let u = [segment[0] / len, segment[1] / len];
    // n = J u with J the +90° rotation; dn/dd = J (I - u uᵀ) / len.
    let p = [[1.0 - u[0] * u[0], -u[0] * u[1]], [-u[1] * u[0], 1.0 - u[1] * u[1]]];
    let jac = [[-p[1][0] / len, -p[1][1] / len], [p[0][0] / len, p[0][1] / len]];
    Some(([-u[1], u[0]], jac))
}

/// F_c of Eq. 5 over the waypoints, `cost` giving C and its gradient at a base_link point, and
/// ∂F_c/∂W_t including the dependence of each side point on the path's normal.
pub fn collision_cost(
    waypoints: &[[f64; 2]],
    half_width_m: f64,
    cost: impl Fn([f64; 2]) -> (f64, [f64; 2]),
) -> (f64, Vec<[f64; 2]>) {
    let n = waypoints.len();
    let mut grad = vec![[0.0; 2]; n];
    let mut total = 0.0;
    let mut normal = ([0.0, 1.0], None);
    for t in 0..n {
        let k = waypoint_weight(t, n);
        let w = waypoints[t];
        let prev = if t == 0 { [0.0, 0.0] } else { waypoints[t - 1] };
        // A zero-length segment keeps the previous normal, with no derivative.
        normal = match normal_of([w[0] - prev[0], w[1] - prev[1]]) {
            Some((nv, jac)) => (nv, Some(jac)),
            None => (normal.0, None),
        };
        let (nv, jac) = normal;
        for side in [0.0, 1.0, -1.0] {
            let off = side * half_width_m;
            let (c, g) = cost([w[0] + off * nv[0], w[1] + off * nv[1]]);
            total += k * c;
            grad[t][0] += k * g[0];
            grad[t][1] += k * g[1];
            if let (Some(j), true) = (jac, side != 0.0) {
                // ∂/∂d of off·n(d) applied to g: off · jacᵀ g; d = W_t - W_{t-1}.
                let dn = [off * (j[0][0] * g[0] + j[1][0] * g[1]), off * (j[0][1] * g[0] + j[1][1] * g[1])];
                grad[t][0] += k * dn[0];
                grad[t][1] += k * dn[1];
                if t > 0 {
                    grad[t - 1][0] -= k * dn[0];
                    grad[t - 1][1] -= k * dn[1];
                }
            }
        }
    }
    (total, grad)
}

/// ∂F/∂n_s of a normalised sample from ∂F/∂W_t (see the module comment).
pub fn sample_gradient(waypoint_grad: &[[f64; 2]], stats: &ActionStats, spacing_m: f64) -> Vec<[f64; 2]> {
    let scale = stats.scale();
    let mut out = vec![[0.0; 2]; waypoint_grad.len()];
    let mut suffix = [0.0f64; 2];
    for s in (0..waypoint_grad.len()).rev() {
        suffix[0] += waypoint_grad[s][0];
        suffix[1] += waypoint_grad[s][1];
        out[s] = [scale[0] * spacing_m * suffix[0], scale[1] * spacing_m * suffix[1]];
    }
    out
}

/// The costs of one path, weighted as Eq. 6.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PathCosts {
    pub goal: f64,
    pub collision: f64,
    /// α·goal + β·collision.
    pub total: f64,
}

/// Everything needed to cost a normalised sample: action statistics, spacing, the cost grid
/// (collision) and the point goal in base_link (goal), either optional.
#[derive(Clone, Debug)]
pub struct PathObjective<'a> {
    pub stats: ActionStats,
    pub spacing_m: f64,
    pub weights: CostWeights,
    pub grid: Option<GridInBase<'a>>,
    pub goal_in_base: Option<[f64; 2]>,
}

impl PathObjective<'_> {
    /// Waypoints in metres of one sample, `horizon` (x, y) pairs.
    pub fn waypoints(&self, sample: &[f32]) -> Vec<[f64; 2]> {
        let pairs: Vec<[f32; 2]> = sample.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        crate::actions::waypoints_from_normalised(&pairs, &self.stats, self.spacing_m)
    }

    /// Costs of waypoints in metres and ∂F/∂W_t of the weighted total.
    pub fn evaluate_waypoints(&self, waypoints: &[[f64; 2]]) -> (PathCosts, Vec<[f64; 2]>) {
        let mut grad = vec![[0.0; 2]; waypoints.len()];
        let mut costs = PathCosts::default();
        let mut add = |g: &[[f64; 2]], w: f64| {
            for (a, b) in grad.iter_mut().zip(g) {
                a[0] += w * b[0];
                a[1] += w * b[1];
            }
        };
        if let Some(goal) = self.goal_in_base {
            let (f, g) = goal_cost(waypoints, goal);
            costs.goal = f;
            add(&g, self.weights.goal_weight);
        }
        if let Some(grid) = &self.grid {
            let (f, g) = collision_cost(waypoints, self.weights.robot_half_width_m, |p| grid.sample(p));
            costs.collision = f;
            add(&g, self.weights.collision_weight);
        }
        costs.total = self.weights.goal_weight * costs.goal + self.weights.collision_weight * costs.collision;
        (costs, grad)
    }

    /// Costs of one normalised sample and ∂F/∂sample (flat, like the sample).
    pub fn evaluate(&self, sample: &[f32]) -> (PathCosts, Vec<f64>) {
        let (costs, wgrad) = self.evaluate_waypoints(&self.waypoints(sample));
        let g = sample_gradient(&wgrad, &self.stats, self.spacing_m);
        (costs, g.into_iter().flatten().collect())
    }

    /// One guidance update of a batch (flat (N, horizon, 2)) after the denoising step at `t`:
    /// `x ← x − s_t ∇F`, the gradient taken where `config.target` says. Returns whether it guided.
    pub fn guide(
        &self,
        config: &GuidanceConfig,
        t: usize,
        sample: &mut [f32],
        predicted_clean: &[f32],
        horizon: usize,
    ) -> bool {
        if !config.guides_step(t) || horizon == 0 || (self.grid.is_none() && self.goal_in_base.is_none()) {
            return false;
        }
        let len = horizon * 2;
        for (i, x) in sample.chunks_exact_mut(len).enumerate() {
            let at = match config.target {
                GuidanceTarget::NoisySample => x.to_vec(),
                GuidanceTarget::PredictedClean => predicted_clean[i * len..(i + 1) * len].to_vec(),
            };
            let (_, g) = self.evaluate(&at);
            for (v, gv) in x.iter_mut().zip(g) {
                *v -= (config.scale * gv) as f32;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth analytic cost, so finite differences test the path algebra, not interpolation.
    fn bump(p: [f64; 2]) -> (f64, [f64; 2]) {
        let (dx, dy) = (p[0] - 0.6, p[1] - 0.1);
        let e = (-(dx * dx + dy * dy) / 0.08).exp();
        (e, [-2.0 * dx / 0.08 * e, -2.0 * dy / 0.08 * e])
    }

    fn curved_path() -> Vec<[f64; 2]> {
        (1..=8).map(|i| [0.12 * i as f64, 0.02 * (i * i) as f64 * 0.3 - 0.05]).collect()
    }

    fn finite_difference(f: impl Fn(&[[f64; 2]]) -> f64, at: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let h = 1e-6;
        (0..at.len())
            .map(|t| {
                [0, 1].map(|k| {
                    let mut a = at.to_vec();
                    let mut b = at.to_vec();
                    a[t][k] += h;
                    b[t][k] -= h;
                    (f(&a) - f(&b)) / (2.0 * h)
                })
            })
            .collect()
    }

    fn assert_close(a: &[[f64; 2]], b: &[[f64; 2]], tol: f64) {
        for (t, (x, y)) in a.iter().zip(b).enumerate() {
            for k in 0..2 {
                assert!((x[k] - y[k]).abs() <= tol * (1.0 + y[k].abs()), "waypoint {t} axis {k}: {} vs {}", x[k], y[k]);
            }
        }
    }

    #[test]
    fn goal_cost_gradient_matches_finite_differences() {
        let path = curved_path();
        let (f, g) = goal_cost(&path, [1.5, -0.4]);
        let last = path[7];
        assert!((f - ((last[0] - 1.5).powi(2) + (last[1] + 0.4).powi(2))).abs() < 1e-12);
        assert_close(&g, &finite_difference(|p| goal_cost(p, [1.5, -0.4]).0, &path), 1e-6);
        assert!(g[..7].iter().all(|v| *v == [0.0, 0.0]), "only the last waypoint moves the goal cost");
    }

    #[test]
    fn collision_cost_gradient_matches_finite_differences_through_the_normals() {
        let path = curved_path();
        let (_, g) = collision_cost(&path, 0.2, bump);
        let fd = finite_difference(|p| collision_cost(p, 0.2, bump).0, &path);
        assert_close(&g, &fd, 1e-5);
        // Without the normal's derivative the gradient would be wrong: check it matters here.
        let (_, g0) = collision_cost(&path, 0.0, bump);
        assert!(g0.iter().zip(&fd).any(|(a, b)| (a[0] - b[0]).abs() > 1e-3), "side points must change the gradient");
    }

    #[test]
    fn near_waypoints_weigh_less_than_far_ones() {
        assert_eq!(waypoint_weight(0, 8), 0.0);
        assert_eq!(waypoint_weight(7, 8), 1.0);
        // A unit cost everywhere sums k_t over three points per waypoint: 3 · (0+1+…+7)/7 = 12.
        let (f, g) = collision_cost(&curved_path(), 0.2, |_| (1.0, [0.0, 0.0]));
        assert!((f - 12.0).abs() < 1e-12);
        assert!(g.iter().all(|v| v[0].abs() < 1e-12 && v[1].abs() < 1e-12));
    }

    #[test]
    fn sample_gradient_is_the_chain_rule_through_cumulative_deltas() {
        let stats = ActionStats::NOMAD;
        let spacing = 0.1;
        let sample: Vec<f32> = (0..16).map(|i| ((i as f32) * 0.37).sin() * 0.5).collect();
        let objective = PathObjective {
            stats,
            spacing_m: spacing,
            weights: CostWeights { goal_weight: 1.0, collision_weight: 1.0, robot_half_width_m: 0.2 },
            grid: None,
            goal_in_base: Some([0.7, 0.3]),
        };
        let (_, g) = objective.evaluate(&sample);
        let h = 1e-3f32;
        for i in 0..16 {
            let (mut a, mut b) = (sample.clone(), sample.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (objective.evaluate(&a).0.total - objective.evaluate(&b).0.total) / (2.0 * h as f64);
            assert!((fd - g[i]).abs() < 2e-3 * (1.0 + fd.abs()), "element {i}: {} vs {fd}", g[i]);
        }
    }

    #[test]
    fn grid_costs_read_in_base_link_rotate_their_gradient() {
        // Cost rising along odom +y; base_link yawed +90° has its x axis along odom +y, so in
        // base_link the cost rises along +x.
        let cells: Vec<f32> = (0..40).flat_map(|j| (0..40).map(move |_| j as f32 * 0.05)).collect();
        let grid = CostGrid::new(0.1, [-2.0, -2.0], 40, 40, cells, 0.0).expect("grid");
        let view = GridInBase {
            grid: &grid,
            grid_from_base: Isometry2::new(Vector2::new(0.0, 0.0), std::f64::consts::FRAC_PI_2),
        };
        let (_, g) = view.sample([0.3, 0.0]);
        assert!((g[0] - 0.5).abs() < 1e-6 && g[1].abs() < 1e-6, "gradient {g:?}");
    }

    #[test]
    fn guidance_runs_only_on_the_configured_steps() {
        let config = GuidanceConfig::default();
        assert!(config.guides_step(6) && config.guides_step(0) && !config.guides_step(7));
        assert!(!GuidanceConfig { enabled: false, ..config.clone() }.guides_step(0));
        let objective = PathObjective {
            stats: ActionStats::NOMAD,
            spacing_m: 0.1,
            weights: CostWeights::default(),
            grid: None,
            goal_in_base: Some([0.0, 1.0]),
        };
        let mut sample = vec![0.0f32; 16];
        let clean = sample.clone();
        assert!(!objective.guide(&config, 9, &mut sample, &clean, 8));
        assert!(sample.iter().all(|v| *v == 0.0));
        assert!(objective.guide(&config, 3, &mut sample, &clean, 8));
        let before = objective.evaluate(&clean).0.goal;
        assert!(objective.evaluate(&sample).0.goal < before, "a step against the gradient lowers the goal cost");
    }
}
