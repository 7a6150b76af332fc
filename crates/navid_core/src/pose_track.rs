//! A robot's planar track (odometry or ground truth, from a log or streaming in): poses sorted by
//! stamp with yaw unwrapped, so that linear interpolation between neighbours turns the short way.

pub struct PoseTrack {
    stamps: Vec<f64>,
    /// [x, y, yaw], yaw continuous along the track.
    poses: Vec<[f64; 3]>,
}

/// How far before the first pose a stamp may lie and still get it (one odometry period at
/// 20 Hz, with margin).
const START_TOLERANCE_S: f64 = 0.06;

impl PoseTrack {
    /// From (stamp seconds, [x, y, yaw]) samples in any order.
    pub fn new(mut samples: Vec<(f64, [f64; 3])>) -> PoseTrack {
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        for i in 1..samples.len() {
            let d = samples[i].1[2] - samples[i - 1].1[2];
            samples[i].1[2] -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
        let (stamps, poses) = samples.into_iter().unzip();
        PoseTrack { stamps, poses }
    }

    /// Add a sample (usually the newest; an older one is inserted in order).
    pub fn push(&mut self, stamp: f64, mut pose: [f64; 3]) {
        let i = self.stamps.partition_point(|s| *s <= stamp);
        if let Some(prev) = i.checked_sub(1).map(|k| self.poses[k][2]) {
            pose[2] -= ((pose[2] - prev) / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
        self.stamps.insert(i, stamp);
        self.poses.insert(i, pose);
        // Keep the following samples continuous with the inserted one.
        for k in i + 1..self.poses.len() {
            let d = self.poses[k][2] - self.poses[k - 1][2];
            self.poses[k][2] -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        }
    }

    /// Forget samples older than `stamp`, keeping the last one before it (for interpolation).
    pub fn forget_before(&mut self, stamp: f64) {
        let i = self.stamps.partition_point(|s| *s < stamp).saturating_sub(1);
        self.stamps.drain(..i);
        self.poses.drain(..i);
    }

    /// The newest stamp.
    pub fn last_stamp(&self) -> Option<f64> {
        self.stamps.last().copied()
    }

    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    fn between(&self, i: usize, t: f64) -> [f64; 3] {
        let (a, b) = (i - 1, i);
        let span = self.stamps[b] - self.stamps[a];
        let u = if span > 0.0 { (t - self.stamps[a]) / span } else { 0.0 };
        [0, 1, 2].map(|k| self.poses[a][k] + u * (self.poses[b][k] - self.poses[a][k]))
    }

    /// The pose at `t`, interpolated; the first or last pose outside the track. Needs a
    /// non-empty track.
    pub fn at_clamped(&self, t: f64) -> [f64; 3] {
        let i = self.stamps.partition_point(|s| *s < t);
        if i == 0 {
            self.poses[0]
        } else if i >= self.stamps.len() {
            self.poses[self.poses.len() - 1]
        } else {
            self.between(i, t)
        }
    }

    /// The pose at `t` when the track covers it (or starts within a few hundredths of a
    /// second after it); None otherwise.
    pub fn at(&self, t: f64) -> Option<[f64; 3]> {
        let i = self.stamps.partition_point(|s| *s < t);
        if i == 0 {
            return self.stamps.first().filter(|s| *s - t < START_TOLERANCE_S).map(|_| self.poses[0]);
        }
        (i < self.stamps.len()).then(|| self.between(i, t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_interpolate_and_clamp() {
        let track = PoseTrack::new(vec![(1.0, [1.0, 2.0, 0.5]), (0.0, [0.0, 0.0, 0.0])]);
        assert_eq!(track.at_clamped(0.5), [0.5, 1.0, 0.25]);
        assert_eq!(track.at_clamped(-1.0), [0.0, 0.0, 0.0]);
        assert_eq!(track.at_clamped(9.0), [1.0, 2.0, 0.5]);
        assert_eq!(track.at(0.5), Some([0.5, 1.0, 0.25]));
        assert_eq!(track.at(-0.05), Some([0.0, 0.0, 0.0]), "just before the start");
        assert_eq!(track.at(-1.0), None);
        assert_eq!(track.at(1.5), None, "after the end");
    }

    #[test]
    fn streaming_samples_keep_order_and_forget_old_ones() {
        let mut track = PoseTrack::new(Vec::new());
        track.push(0.0, [0.0, 0.0, 3.0]);
        track.push(2.0, [2.0, 0.0, -3.0 + std::f64::consts::TAU * 0.0]);
        track.push(1.0, [1.0, 0.0, -3.1]);
        assert_eq!(track.len(), 3);
        assert_eq!(track.at(1.5).unwrap()[0], 1.5);
        let yaw = track.at(1.5).unwrap()[2];
        assert!((yaw - (std::f64::consts::TAU - 3.05)).abs() < 1e-9, "continuous across pi: {yaw}");
        track.forget_before(1.5);
        assert_eq!(track.len(), 2, "keeps the sample before the cut");
        assert_eq!(track.last_stamp(), Some(2.0));
        assert!(track.at(1.2).is_some() && track.at(0.5).is_none());
    }

    #[test]
    fn yaw_interpolates_the_short_way_across_pi() {
        let track = PoseTrack::new(vec![(0.0, [0.0, 0.0, 3.0]), (1.0, [0.0, 0.0, -3.0])]);
        let yaw = track.at(0.5).unwrap()[2];
        assert!((yaw - std::f64::consts::PI).abs() < 1e-9, "{yaw}");
    }
}
