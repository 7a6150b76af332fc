//! Bumper contacts in the cost map. Monocular depth can read a low box as floor; then the map
//! shows free space where the robot just hit something, and after backing off it drives into
//! the same spot again. A touched point is a solid whatever the camera says: each contact marks
//! the cells within `radius_m` of it as obstacles, in the odom frame, for `keep_s` seconds.

use serde::{Deserialize, Serialize};

use crate::costmap::Occupancy;

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct BumperConfig {
    pub enabled: bool,
    /// Cells within this distance of a contact point are obstacles.
    pub radius_m: f64,
    /// The marked disc is centred this far behind the touched point (away from the robot): the
    /// solid is there, and the robot, which stands at its footprint's radius from the touched
    /// point, stays outside the cost the collision monitor stops at and can drive away.
    pub behind_m: f64,
    /// A contact is forgotten this long after it was last reported (odometry drifts, and a
    /// moved obstacle should not block a place for ever).
    pub keep_s: f64,
}

impl Default for BumperConfig {
    fn default() -> Self {
        BumperConfig { enabled: true, radius_m: 0.1, behind_m: 0.2, keep_s: 60.0 }
    }
}

/// The most contacts kept; beyond it the oldest go (a robot pressed against a wall for minutes
/// reports the same few points).
pub const MAX_CONTACTS: usize = 256;

/// Contact points (odom x, y) with the stamp each was last reported at.
#[derive(Clone, Debug, Default)]
pub struct ContactMarks {
    config: BumperConfig,
    marks: Vec<(f64, [f64; 2])>,
}

impl ContactMarks {
    pub fn new(config: BumperConfig) -> ContactMarks {
        ContactMarks { config, marks: Vec::new() }
    }

    pub fn config(&self) -> &BumperConfig {
        &self.config
    }

    /// Contacts currently marked.
    pub fn len(&self) -> usize {
        self.marks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.marks.is_empty()
    }

    /// A contact at `touched` (odom) reported by a robot whose centre is at `robot`: marked
    /// `behind_m` beyond the touched point, away from the robot.
    pub fn add_touch(&mut self, stamp_s: f64, robot: [f64; 2], touched: [f64; 2]) -> bool {
        let (dx, dy) = (touched[0] - robot[0], touched[1] - robot[1]);
        let d = dx.hypot(dy);
        let shift = if d > 1e-6 { self.config.behind_m / d } else { 0.0 };
        self.add(stamp_s, [touched[0] + dx * shift, touched[1] + dy * shift])
    }

    /// A contact at `point` (odom) at `stamp_s`. A point within a quarter radius of a kept one
    /// refreshes it instead of adding another. Returns whether it was taken (enabled, finite).
    pub fn add(&mut self, stamp_s: f64, point: [f64; 2]) -> bool {
        if !self.config.enabled || !stamp_s.is_finite() || !point.iter().all(|c| c.is_finite()) {
            return false;
        }
        let near = 0.25 * self.config.radius_m;
        match self.marks.iter_mut().find(|(_, p)| (p[0] - point[0]).hypot(p[1] - point[1]) <= near) {
            Some(mark) => mark.0 = mark.0.max(stamp_s),
            None => {
                self.marks.push((stamp_s, point));
                if self.marks.len() > MAX_CONTACTS {
                    let oldest =
                        (0..self.marks.len()).min_by(|&a, &b| self.marks[a].0.total_cmp(&self.marks[b].0)).unwrap_or(0);
                    self.marks.remove(oldest);
                }
            }
        }
        true
    }

    /// Drop contacts last reported more than `keep_s` before `now_s`.
    pub fn forget_before(&mut self, now_s: f64) {
        let keep = self.config.keep_s;
        self.marks.retain(|(t, _)| now_s - t <= keep);
    }

    /// Mark the contacts in a square grid of `n` x `n` cells of `resolution_m` whose cell (0, 0)
    /// has its corner at `origin`: cells whose centres lie within `radius_m` become observed
    /// obstacles.
    pub fn mark(&self, occ: &mut Occupancy, origin: [f64; 2], n: usize, resolution_m: f64) {
        let r = self.config.radius_m;
        let reach = (r / resolution_m).ceil() as i64 + 1;
        for (_, p) in &self.marks {
            let ci = ((p[0] - origin[0]) / resolution_m).floor() as i64;
            let cj = ((p[1] - origin[1]) / resolution_m).floor() as i64;
            for j in (cj - reach).max(0)..(cj + reach + 1).min(n as i64) {
                for i in (ci - reach).max(0)..(ci + reach + 1).min(n as i64) {
                    let centre =
                        [origin[0] + (i as f64 + 0.5) * resolution_m, origin[1] + (j as f64 + 0.5) * resolution_m];
                    if (centre[0] - p[0]).hypot(centre[1] - p[1]) <= r {
                        let k = j as usize * n + i as usize;
                        occ.obstacle[k] = true;
                        occ.observed[k] = true;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free(n: usize) -> Occupancy {
        Occupancy { obstacle: vec![false; n * n], observed: vec![true; n * n] }
    }

    #[test]
    fn a_contact_marks_a_disc_of_obstacle_cells_around_its_point() {
        // 0.11 m: no cell centre lies on the circle itself.
        let mut marks = ContactMarks::new(BumperConfig { radius_m: 0.11, ..BumperConfig::default() });
        assert!(marks.add(1.0, [1.025, 0.525]));
        let n = 40;
        let mut occ = free(n);
        marks.mark(&mut occ, [0.0, 0.0], n, 0.05);
        let set: Vec<(usize, usize)> = (0..n * n).filter(|k| occ.obstacle[*k]).map(|k| (k % n, k / n)).collect();
        // Cell (20, 10) and every cell whose centre is within 0.11 m: a radius-2 disc.
        assert!(set.contains(&(20, 10)) && set.contains(&(22, 10)) && set.contains(&(20, 8)));
        assert!(!set.contains(&(22, 12)) && !set.contains(&(23, 10)));
        assert_eq!(set.len(), 13);
    }

    #[test]
    fn contacts_refresh_nearby_points_and_expire_after_keep_s() {
        let mut marks = ContactMarks::new(BumperConfig { keep_s: 10.0, ..BumperConfig::default() });
        marks.add(1.0, [0.0, 0.0]);
        marks.add(5.0, [0.01, 0.0]);
        marks.add(5.0, [0.5, 0.0]);
        assert_eq!(marks.len(), 2);
        marks.forget_before(12.0);
        assert_eq!(marks.len(), 2, "the first point was refreshed at 5 s");
        marks.forget_before(15.5);
        assert!(marks.is_empty());
        assert!(!marks.add(16.0, [f64::NAN, 0.0]));
        let mut off = ContactMarks::new(BumperConfig { enabled: false, ..BumperConfig::default() });
        assert!(!off.add(1.0, [0.0, 0.0]) && off.is_empty());
    }

    #[test]
    fn a_touch_is_marked_behind_the_touched_point_away_from_the_robot() {
        let mut marks = ContactMarks::new(BumperConfig { behind_m: 0.2, radius_m: 0.05, ..BumperConfig::default() });
        // Robot centre at the origin, touched 0.2 m to its left: the disc is at y = 0.4.
        marks.add_touch(0.0, [0.0, 0.0], [0.0, 0.2]);
        let n = 20;
        let mut occ = free(n);
        marks.mark(&mut occ, [-0.5, -0.5], n, 0.05);
        let cell = |x: f64, y: f64| (((y + 0.5) / 0.05) as usize) * n + ((x + 0.5) / 0.05) as usize;
        assert!(occ.obstacle[cell(0.01, 0.41)]);
        assert!(!occ.obstacle[cell(0.01, 0.21)] && !occ.obstacle[cell(0.01, 0.01)]);
    }

    #[test]
    fn the_oldest_contact_goes_beyond_the_cap() {
        let mut marks = ContactMarks::new(BumperConfig::default());
        for i in 0..=MAX_CONTACTS {
            marks.add(i as f64, [i as f64, 0.0]);
        }
        assert_eq!(marks.len(), MAX_CONTACTS);
        let mut occ = free(10);
        marks.mark(&mut occ, [-0.25, -0.25], 10, 0.05);
        assert!(!occ.obstacle[5 * 10 + 5], "the contact at the origin was the oldest");
    }
}
