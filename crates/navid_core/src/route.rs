//! Point goals along a route: a sequence of waypoints (Nav2's waypoint follower takes them as a
//! `nav_msgs/Path`) followed as successive point subgoals. The paper's point goal is one
//! straight-line goal cost, which cannot lead a robot around walls; a route's points can. The
//! current point advances when the robot comes within `advance_radius_m` of it, or has passed it
//! toward the next one; a point the robot makes no progress toward for `stall_s` is reported as
//! unreachable (the follower keeps it: what to do is the caller's choice).
//! Positions are in one fixed frame (odom); time is the caller's.

use serde::{Deserialize, Serialize};

use crate::checks::{within, FieldError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RouteConfig {
    pub advance_radius_m: f64,
    /// No progress of `stall_progress_m` toward the current point for this long: unreachable.
    pub stall_s: f64,
    pub stall_progress_m: f64,
}

impl Default for RouteConfig {
    fn default() -> Self {
        RouteConfig { advance_radius_m: 1.0, stall_s: 20.0, stall_progress_m: 0.3 }
    }
}

impl RouteConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("advance_radius_m", self.advance_radius_m, 0.01, 100.0, "m")?;
        within("stall_s", self.stall_s, 0.001, 86_400.0, "s")?;
        within("stall_progress_m", self.stall_progress_m, 0.001, 100.0, "m")
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RouteError {
    #[error("a route needs at least one point")]
    Empty,
    #[error("route point {index} ({x}, {y}) is not finite")]
    NotFinite { index: usize, x: f64, y: f64 },
}

/// Where the follower stands after an update.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RouteStatus {
    /// The point being driven to, counted from 0.
    pub index: usize,
    pub points: usize,
    pub subgoal: [f64; 2],
    /// The current point advanced in this update.
    pub advanced: bool,
    /// No progress toward the current point for `stall_s`.
    pub unreachable: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct RouteFollower {
    config: RouteConfig,
    points: Vec<[f64; 2]>,
    current: usize,
    /// The closest the robot has come to the current point, and when it last got closer.
    best: Option<(f64, f64)>,
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl RouteFollower {
    pub fn new(points: Vec<[f64; 2]>, config: RouteConfig) -> Result<RouteFollower, RouteError> {
        if points.is_empty() {
            return Err(RouteError::Empty);
        }
        if let Some((index, p)) = points.iter().enumerate().find(|(_, p)| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(RouteError::NotFinite { index, x: p[0], y: p[1] });
        }
        Ok(RouteFollower { config, points, current: 0, best: None })
    }

    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The last point: the route's goal.
    pub fn goal(&self) -> [f64; 2] {
        self.points[self.points.len() - 1]
    }

    /// Whether the current point is the last one.
    pub fn on_last(&self) -> bool {
        self.current + 1 == self.points.len()
    }

    /// The robot is at `position` at `t_s`: advance past every point it has reached or passed.
    pub fn update(&mut self, position: [f64; 2], t_s: f64) -> RouteStatus {
        let mut advanced = false;
        while !self.on_last() && self.reached_or_passed(position) {
            self.current += 1;
            self.best = None;
            advanced = true;
        }
        let d = distance(position, self.points[self.current]);
        let unreachable = match self.best {
            Some((best, _)) if best - d >= self.config.stall_progress_m => {
                self.best = Some((d, t_s));
                false
            }
            Some((_, since)) => t_s - since >= self.config.stall_s,
            None => {
                self.best = Some((d, t_s));
                false
            }
        };
        RouteStatus {
            index: self.current,
            points: self.points.len(),
            subgoal: self.points[self.current],
            advanced,
            unreachable,
        }
    }

    /// Within the advance radius of the current point, or past it: nearer the next point than
    /// the current point is, and on the next point's side of the current one.
    fn reached_or_passed(&self, p: [f64; 2]) -> bool {
        let c = self.points[self.current];
        if distance(p, c) <= self.config.advance_radius_m {
            return true;
        }
        let n = self.points[self.current + 1];
        let along = (p[0] - c[0]) * (n[0] - c[0]) + (p[1] - c[1]) * (n[1] - c[1]);
        along > 0.0 && distance(p, n) < distance(c, n)
    }
}

/// Points of a driven path every `spacing_m` of its length (the first point left out: it is
/// where the robot starts), always ending with its last point: a route from an expert's drive.
pub fn resample(path: &[[f64; 2]], spacing_m: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let Some(&last) = path.last() else { return out };
    if spacing_m.is_nan() || spacing_m <= 0.0 {
        return vec![last];
    }
    let mut since = 0.0;
    for w in path.windows(2) {
        since += distance(w[0], w[1]);
        if since >= spacing_m {
            out.push(w[1]);
            since = 0.0;
        }
    }
    if out.last().is_none_or(|p| distance(*p, last) > 1e-9) {
        // A last stretch shorter than half the spacing replaces the point before it.
        if out.len() > 1 && distance(out[out.len() - 1], last) < 0.5 * spacing_m {
            out.pop();
        }
        out.push(last);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn follower() -> RouteFollower {
        RouteFollower::new(vec![[2.0, 0.0], [2.0, 3.0], [5.0, 3.0]], RouteConfig::default()).expect("route")
    }

    #[test]
    fn subgoals_advance_in_order_as_the_robot_reaches_or_passes_them() {
        let mut r = follower();
        let s = r.update([0.0, 0.0], 0.0);
        assert_eq!((s.index, s.subgoal, s.advanced), (0, [2.0, 0.0], false));
        // Within the radius of the first point: the second is next.
        let s = r.update([1.2, 0.1], 1.0);
        assert_eq!((s.index, s.advanced), (1, true));
        // Cut the corner past the second point, nearer the third: the third, and it stays last.
        let s = r.update([3.5, 3.2], 2.0);
        assert_eq!((s.index, s.subgoal), (2, [5.0, 3.0]));
        assert!(r.on_last());
        let s = r.update([5.0, 3.0], 3.0);
        assert_eq!(s.index, 2, "the last point is the goal: it never advances past it");
    }

    #[test]
    fn a_point_without_progress_is_reported_unreachable() {
        let mut r = follower();
        assert!(!r.update([0.0, 0.0], 0.0).unreachable);
        // Moving about without getting closer for 20 s.
        assert!(!r.update([0.0, 0.3], 10.0).unreachable);
        assert!(r.update([0.0, -0.3], 20.0).unreachable);
        // Progress clears it.
        assert!(!r.update([0.5, 0.0], 21.0).unreachable);
    }

    #[test]
    fn bad_routes_are_refused_and_driven_paths_resample() {
        assert_eq!(RouteFollower::new(vec![], RouteConfig::default()), Err(RouteError::Empty));
        assert!(matches!(
            RouteFollower::new(vec![[0.0, 0.0], [f64::NAN, 1.0]], RouteConfig::default()),
            Err(RouteError::NotFinite { index: 1, .. })
        ));
        let path: Vec<[f64; 2]> = (0..=50).map(|i| [i as f64 / 10.0, 0.0]).collect();
        let points = resample(&path, 1.45);
        assert_eq!(points, vec![[1.5, 0.0], [3.0, 0.0], [5.0, 0.0]]);
        assert_eq!(resample(&path[..3], 1.5), vec![[0.2, 0.0]]);
    }
}
