//! NoMaD's action representation: a path of N waypoints is N deltas between consecutive
//! positions (the first from the robot), in units of the metric waypoint spacing, each axis
//! mapped linearly from [min, max] to [-1, 1]. The planner needs metres in base_link:
//! un-normalise, cumulate, scale by the spacing.

use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActionStats {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl ActionStats {
    /// NoMaD's `action_stats` (data_config.yaml): min [-2.5, -4], max [5, 4].
    pub const NOMAD: ActionStats = ActionStats { min: [-2.5, -4.0], max: [5.0, 4.0] };

    pub fn validate(&self) -> Result<(), String> {
        let ok = (0..2).all(|k| self.min[k].is_finite() && self.max[k].is_finite() && self.max[k] > self.min[k]);
        if ok {
            Ok(())
        } else {
            Err(format!("action stats {:?}..{:?} need finite min < max on both axes", self.min, self.max))
        }
    }

    /// Delta (spacing units) to [-1, 1].
    pub fn normalise(&self, delta: [f64; 2]) -> [f64; 2] {
        [0, 1].map(|k| (delta[k] - self.min[k]) / (self.max[k] - self.min[k]) * 2.0 - 1.0)
    }

    /// [-1, 1] to a delta in spacing units.
    pub fn unnormalise(&self, n: [f64; 2]) -> [f64; 2] {
        [0, 1].map(|k| (n[k] + 1.0) * 0.5 * (self.max[k] - self.min[k]) + self.min[k])
    }

    /// d(delta)/d(normalised) per axis: the chain-rule factor from metres back to the sample.
    pub fn scale(&self) -> [f64; 2] {
        [0, 1].map(|k| 0.5 * (self.max[k] - self.min[k]))
    }
}

/// Waypoints in metres (base_link) from a normalised sample of deltas.
pub fn waypoints_from_normalised(sample: &[[f32; 2]], stats: &ActionStats, spacing_m: f64) -> Vec<[f64; 2]> {
    let mut at = [0.0f64; 2];
    sample
        .iter()
        .map(|n| {
            let d = stats.unnormalise([n[0] as f64, n[1] as f64]);
            at = [at[0] + d[0] * spacing_m, at[1] + d[1] * spacing_m];
            at
        })
        .collect()
}

/// The normalised deltas of waypoints in metres (the inverse of [`waypoints_from_normalised`]).
pub fn normalised_from_waypoints(waypoints: &[[f64; 2]], stats: &ActionStats, spacing_m: f64) -> Vec<[f32; 2]> {
    let mut last = [0.0f64; 2];
    waypoints
        .iter()
        .map(|w| {
            let d = [(w[0] - last[0]) / spacing_m, (w[1] - last[1]) / spacing_m];
            last = *w;
            let n = stats.normalise(d);
            [n[0] as f32, n[1] as f32]
        })
        .collect()
}

/// The points `k * spacing_m` metres (k = 1..=count) along a polyline that starts at the robot,
/// linearly interpolated; past the polyline's end, its last point. The labels of a model trained
/// with `waypoints: path` (training/navid_training/samples.py `positions_along_path`).
pub fn points_along_path(path: &[[f64; 2]], count: usize, spacing_m: f64) -> Vec<[f64; 2]> {
    let Some(&last) = path.last() else { return vec![[0.0, 0.0]; count] };
    let mut out = Vec::with_capacity(count);
    let (mut segment, mut walked) = (0usize, 0.0f64);
    for k in 1..=count {
        let target = k as f64 * spacing_m;
        let point = loop {
            let Some(pair) = path.get(segment..segment + 2) else { break last };
            let length = (pair[1][0] - pair[0][0]).hypot(pair[1][1] - pair[0][1]);
            if walked + length >= target && length > 1e-12 {
                let w = (target - walked) / length;
                break [pair[0][0] + w * (pair[1][0] - pair[0][0]), pair[0][1] + w * (pair[1][1] - pair[0][1])];
            }
            walked += length;
            segment += 1;
        };
        out.push(point);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_along_a_path_skip_standing_still_and_stop_at_its_end() {
        // Turning in place (three samples at the origin), then 0.3 m left, then 0.2 m ahead.
        let path = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.3], [0.2, 0.3]];
        let p = points_along_path(&path, 6, 0.1);
        let want = [[0.0, 0.1], [0.0, 0.2], [0.0, 0.3], [0.1, 0.3], [0.2, 0.3], [0.2, 0.3]];
        for (a, b) in p.iter().zip(&want) {
            assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9, "{p:?}");
        }
        assert_eq!(points_along_path(&[], 2, 0.1), vec![[0.0, 0.0]; 2]);
    }

    #[test]
    fn nomad_stats_map_their_range_to_unit() {
        let s = ActionStats::NOMAD;
        assert_eq!(s.normalise([-2.5, -4.0]), [-1.0, -1.0]);
        assert_eq!(s.normalise([5.0, 4.0]), [1.0, 1.0]);
        assert_eq!(s.normalise([1.25, 0.0]), [0.0, 0.0]);
        assert_eq!(s.scale(), [3.75, 4.0]);
        assert!(ActionStats { min: [1.0, 0.0], max: [1.0, 1.0] }.validate().is_err());
    }

    #[test]
    fn waypoints_round_trip_through_normalised_deltas() {
        let s = ActionStats::NOMAD;
        // A zero sample is a constant step of (1.25, 0) spacings: straight ahead.
        let straight = waypoints_from_normalised(&[[0.0, 0.0]; 8], &s, 0.2);
        assert!((straight[7][0] - 8.0 * 1.25 * 0.2).abs() < 1e-9 && straight[7][1].abs() < 1e-12);
        let path: Vec<[f64; 2]> = (1..=8).map(|i| [0.2 * i as f64, 0.05 * (i * i) as f64 * 0.1]).collect();
        let n = normalised_from_waypoints(&path, &s, 0.25);
        let back = waypoints_from_normalised(&n, &s, 0.25);
        for (a, b) in back.iter().zip(&path) {
            assert!((a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }
}
