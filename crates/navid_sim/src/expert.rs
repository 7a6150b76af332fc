//! The demonstrating expert: a route on the known world (A*, shortened, optionally through a
//! detour point and bent sideways) followed by a pure-pursuit controller within the robot's
//! limits, with seeded heading disturbances so the data also shows recoveries.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::planner::{path_length, resample, shorten, PlanningGrid};
use crate::pose::Pose2;

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Perturbations {
    /// Chance that the route goes through a random detour point.
    pub detour_probability: f64,
    /// Largest sideways bend of the route (m), where clearance allows it.
    pub lateral_offset_m: f64,
    /// Heading disturbances per second of driving, each 0.5..2 s of extra turning.
    pub disturbance_rate_hz: f64,
    pub disturbance_rps: f64,
    /// Episodes start beside their route, up to this far (m) sideways of a point 0.3–1.5 m along
    /// it (0: at the route's start), so the data shows the expert returning to a route it is off.
    pub start_offset_m: f64,
    /// With `start_offset_m`, the start heading is the route's direction there up to this far
    /// (rad) off either way.
    pub start_heading_rad: f64,
}

impl Default for Perturbations {
    fn default() -> Self {
        Perturbations {
            detour_probability: 0.3,
            lateral_offset_m: 0.35,
            disturbance_rate_hz: 0.04,
            disturbance_rps: 0.3,
            start_offset_m: 0.0,
            start_heading_rad: 0.0,
        }
    }
}

impl Perturbations {
    pub const NONE: Perturbations = Perturbations {
        detour_probability: 0.0,
        lateral_offset_m: 0.0,
        disturbance_rate_hz: 0.0,
        disturbance_rps: 0.0,
        start_offset_m: 0.0,
        start_heading_rad: 0.0,
    };
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    pub max_linear_mps: f64,
    pub max_angular_rps: f64,
    pub lookahead_m: f64,
    pub goal_tolerance_m: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig { max_linear_mps: 0.5, max_angular_rps: 0.4, lookahead_m: 0.45, goal_tolerance_m: 0.3 }
    }
}

/// Plan the expert's route from `start` to `goal`: A* keeping `clearance_m`, through a detour
/// point if drawn, shortened, resampled every 0.1 m and bent sideways.
pub fn plan_route(
    grid: &PlanningGrid,
    start: [f64; 2],
    goal: [f64; 2],
    clearance_m: f32,
    perturb: &Perturbations,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<[f64; 2]>> {
    // Shortcuts keep a wider berth than A* needs, so pure pursuit's corner cutting stays clear.
    let shortcut = clearance_m + 0.1;
    let direct = grid.astar(start, goal, clearance_m)?;
    let mut route = shorten(grid, &direct, shortcut, 0.1);
    if perturb.detour_probability > 0.0 && rng.random::<f64>() < perturb.detour_probability {
        // A detour point beside the middle of the direct route.
        let mid = route[route.len() / 2];
        for _ in 0..20 {
            let (a, r) = (rng.random_range(0.0..std::f64::consts::TAU), rng.random_range(1.5..4.0));
            let via = [mid[0] + r * a.cos(), mid[1] + r * a.sin()];
            if grid.clearance_at(via) <= clearance_m + 0.2 {
                continue;
            }
            if let (Some(p1), Some(p2)) = (grid.astar(start, via, clearance_m), grid.astar(via, goal, clearance_m)) {
                let (s1, s2) = (shorten(grid, &p1, shortcut, 0.1), shorten(grid, &p2, shortcut, 0.1));
                let candidate: Vec<[f64; 2]> = s1.into_iter().chain(s2.into_iter().skip(1)).collect();
                if path_length(&candidate) < path_length(&route) * 2.0 {
                    route = candidate;
                }
                break;
            }
        }
    }
    if perturb.lateral_offset_m > 0.0 && route.len() > 4 {
        route = bend(grid, &route, clearance_m, perturb.lateral_offset_m, rng);
    }
    Some(route)
}

/// A start beside `route` (see [`Perturbations::start_offset_m`]) and the part of the route
/// still ahead of it; `None` where the route is too short or no drawn offset is clear.
pub fn perturbed_start(
    grid: &PlanningGrid,
    route: &[[f64; 2]],
    clearance_m: f32,
    perturb: &Perturbations,
    rng: &mut ChaCha8Rng,
) -> Option<(Pose2, Vec<[f64; 2]>)> {
    let along = rng.random_range(0.3..1.5);
    let mut s = 0.0;
    let mut at = None;
    for i in 1..route.len() {
        s += ((route[i][0] - route[i - 1][0]).powi(2) + (route[i][1] - route[i - 1][1]).powi(2)).sqrt();
        if s >= along {
            at = Some(i);
            break;
        }
    }
    let i = at.filter(|&i| i + 1 < route.len() && path_length(&route[i..]) > 1.0)?;
    let (a, b) = (route[i - 1], route[i + 1]);
    let tangent = (b[1] - a[1]).atan2(b[0] - a[0]);
    let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let offset = side * rng.random_range(0.3..=1.0) * perturb.start_offset_m;
    let heading = tangent + rng.random_range(-1.0..=1.0) * perturb.start_heading_rad;
    // Where the expert will head back to: the route point a metre on (plan_route resamples
    // every 0.1 m, so ten points).
    let rejoin = route[(i + 10).min(route.len() - 1)];
    // Shrink the offset until the start and the way back to the route are clear.
    for shrink in [1.0, 0.75, 0.5, 0.25] {
        let d = offset * shrink;
        let p = [route[i][0] - tangent.sin() * d, route[i][1] + tangent.cos() * d];
        if grid.clearance_at(p) > clearance_m && grid.segment_clear(p, rejoin, clearance_m) {
            return Some((Pose2::new(p[0], p[1], heading), route[i..].to_vec()));
        }
    }
    None
}

/// Shift each point sideways by a smooth random profile, scaled down where clearance is short.
fn bend(
    grid: &PlanningGrid,
    route: &[[f64; 2]],
    clearance_m: f32,
    amplitude: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<[f64; 2]> {
    let (f1, f2) = (rng.random_range(0.1..0.4), rng.random_range(0.4..1.0));
    let (p1, p2) = (rng.random_range(0.0..6.3), rng.random_range(0.0..6.3));
    let (a1, a2) = (rng.random_range(0.3..1.0) * amplitude, rng.random_range(0.0..0.4) * amplitude);
    let n = route.len();
    let mut s = 0.0;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i > 0 {
            s += ((route[i][0] - route[i - 1][0]).powi(2) + (route[i][1] - route[i - 1][1]).powi(2)).sqrt();
        }
        let (a, b) = (route[i.saturating_sub(1)], route[(i + 1).min(n - 1)]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt().max(1e-9);
        let normal = [-dy / len, dx / len];
        // Fade in and out so the start and the goal stay put.
        let fade = (s / 1.5).min((path_length(&route[i..]) / 1.5).min(1.0)).min(1.0);
        let mut offset = fade * (a1 * (f1 * s + p1).sin() + a2 * (f2 * s + p2).sin());
        let room = (grid.clearance_at(route[i]) - clearance_m - 0.05).max(0.0) as f64;
        offset = offset.clamp(-room, room);
        out.push([route[i][0] + normal[0] * offset, route[i][1] + normal[1] * offset]);
    }
    resample(&out, 0.1)
}

/// Pure pursuit on a route, with turn-in-place for large heading errors and a slow approach.
pub struct Tracker {
    pub config: TrackerConfig,
    route: Vec<[f64; 2]>,
    progress: usize,
    disturbance_until_s: f64,
    disturbance_rps: f64,
    backing_until_s: f64,
    rng: ChaCha8Rng,
    perturb: Perturbations,
}

impl Tracker {
    pub fn new(route: Vec<[f64; 2]>, config: TrackerConfig, perturb: Perturbations, seed: u64) -> Tracker {
        Tracker {
            config,
            route,
            progress: 0,
            disturbance_until_s: -1.0,
            disturbance_rps: 0.0,
            backing_until_s: -1.0,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7_2AC4),
            perturb,
        }
    }

    pub fn route(&self) -> &[[f64; 2]] {
        &self.route
    }

    pub fn goal(&self) -> [f64; 2] {
        self.route.last().copied().unwrap_or_default()
    }

    pub fn reached(&self, pose: &Pose2) -> bool {
        let g = self.goal();
        ((pose.x - g[0]).powi(2) + (pose.y - g[1]).powi(2)).sqrt() < self.config.goal_tolerance_m
    }

    /// Command (v, w) at time `t_s` for the robot at `pose`, called once per control period `dt_s`;
    /// `in_contact` makes it back off for a moment before it tracks again (a recovery).
    pub fn command(&mut self, pose: &Pose2, in_contact: bool, t_s: f64, dt_s: f64) -> (f64, f64) {
        if self.route.is_empty() || self.reached(pose) {
            return (0.0, 0.0);
        }
        if in_contact && t_s >= self.backing_until_s {
            self.backing_until_s = t_s + 1.0;
        }
        if t_s < self.backing_until_s {
            return (-0.2, 0.0);
        }
        // Progress: nearest route point within a window ahead of the last one.
        let window = (self.progress + 40).min(self.route.len());
        let dist = |p: &[f64; 2]| (p[0] - pose.x).powi(2) + (p[1] - pose.y).powi(2);
        if let Some((i, _)) =
            self.route[self.progress..window].iter().enumerate().min_by(|a, b| dist(a.1).total_cmp(&dist(b.1)))
        {
            self.progress += i;
        }
        let mut target = self.progress;
        let mut along = 0.0;
        while target + 1 < self.route.len() && along < self.config.lookahead_m {
            let (a, b) = (self.route[target], self.route[target + 1]);
            along += ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            target += 1;
        }
        let p = self.route[target];
        let local = pose.inverse_compose(Pose2::new(p[0], p[1], 0.0));
        let alpha = local.y.atan2(local.x);
        let c = &self.config;
        let (mut v, mut w);
        if alpha.abs() > 0.6 {
            v = 0.0;
            w = alpha.signum() * c.max_angular_rps;
        } else {
            let l = (local.x * local.x + local.y * local.y).sqrt().max(0.05);
            let kappa = 2.0 * alpha.sin() / l;
            v = c.max_linear_mps * (1.0 - 0.5 * alpha.abs() / 0.6);
            let goal = self.goal();
            let to_goal = ((goal[0] - pose.x).powi(2) + (goal[1] - pose.y).powi(2)).sqrt();
            v = v.min(0.8 * to_goal + 0.08);
            w = kappa * v;
            if w.abs() > c.max_angular_rps {
                v *= c.max_angular_rps / w.abs();
                w = w.signum() * c.max_angular_rps;
            }
        }
        // Heading disturbances: a burst of extra turning the tracker must recover from.
        if self.perturb.disturbance_rate_hz > 0.0 {
            if t_s >= self.disturbance_until_s && self.rng.random::<f64>() < self.perturb.disturbance_rate_hz * dt_s {
                self.disturbance_until_s = t_s + self.rng.random_range(0.5..2.0);
                self.disturbance_rps =
                    self.perturb.disturbance_rps * if self.rng.random::<bool>() { 1.0 } else { -1.0 };
            }
            if t_s < self.disturbance_until_s {
                w = (w + self.disturbance_rps).clamp(-c.max_angular_rps, c.max_angular_rps);
            }
        }
        (v, w)
    }
}
