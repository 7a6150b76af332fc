//! Camera frames matched with the pose (odometry or the simulator's true pose) at their own
//! stamp. Frames and poses travel on separate topics, so a node that took the newest pose would
//! localise with whichever pose happened to arrive first: a replay or a lockstep run through
//! DDS could then end somewhere else from one run to the next. A frame waits here until a pose
//! at or after its stamp has arrived.

use std::collections::VecDeque;

/// How many frames may wait for their pose; when one more arrives the oldest is localised with
/// the newest pose (odometry that lags the camera by more than a frame period, or has stopped).
pub const MAX_WAITING_FRAMES: usize = 2;

/// Seconds of poses kept (far more than a frame waits).
const HISTORY_S: f64 = 5.0;

/// Planar poses `[x, y, yaw]` by stamp (seconds), oldest first. Not navid_core's `PoseTrack`:
/// that one unwraps yaw and always interpolates, so a frame would get a pose a rounding away
/// from the odometry message of its own stamp; this returns that message's pose as it came.
#[derive(Default)]
pub struct StampedPoses {
    samples: VecDeque<(f64, [f64; 3])>,
}

impl StampedPoses {
    /// Add a pose; non-finite ones are ignored, an out-of-order one is put in its place.
    pub fn push(&mut self, stamp: f64, pose: [f64; 3]) {
        if !stamp.is_finite() || !pose.iter().all(|v| v.is_finite()) {
            return;
        }
        let i = self.samples.partition_point(|(s, _)| *s <= stamp);
        self.samples.insert(i, (stamp, pose));
        let newest = self.samples.back().map_or(stamp, |(s, _)| *s);
        while self.samples.len() > 2 && self.samples.front().is_some_and(|(s, _)| *s < newest - HISTORY_S) {
            self.samples.pop_front();
        }
    }

    /// Whether a pose at or after `stamp` has arrived.
    pub fn covers(&self, stamp: f64) -> bool {
        self.samples.back().is_some_and(|(s, _)| *s >= stamp)
    }

    /// The pose at `stamp`: a sample with that stamp as it came, else interpolated between its
    /// neighbours (yaw the short way), else the nearest sample (before the first, after the
    /// last). None without poses.
    pub fn at(&self, stamp: f64) -> Option<[f64; 3]> {
        let i = self.samples.partition_point(|(s, _)| *s < stamp);
        match (i.checked_sub(1).and_then(|k| self.samples.get(k)), self.samples.get(i)) {
            (_, Some((s, p))) if *s == stamp => Some(*p),
            (Some((s0, p0)), Some((s1, p1))) => {
                let u = (stamp - s0) / (s1 - s0);
                let turn =
                    (p1[2] - p0[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                Some([p0[0] + u * (p1[0] - p0[0]), p0[1] + u * (p1[1] - p0[1]), p0[2] + u * turn])
            }
            (Some((_, p)), None) | (None, Some((_, p))) => Some(*p),
            (None, None) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_at_the_frames_stamp_is_returned_as_it_came() {
        let mut poses = StampedPoses::default();
        poses.push(1.0, [0.1, 0.2, 3.0]);
        poses.push(1.05, [0.3, 0.4, -3.0]);
        assert_eq!(poses.at(1.05), Some([0.3, 0.4, -3.0]));
        assert_eq!(poses.at(1.0), Some([0.1, 0.2, 3.0]));
    }

    #[test]
    fn between_two_poses_yaw_turns_the_short_way() {
        let mut poses = StampedPoses::default();
        poses.push(0.0, [0.0, 0.0, 3.0]);
        poses.push(1.0, [1.0, 2.0, -3.0]);
        let p = poses.at(0.5).unwrap();
        assert!((p[0] - 0.5).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        // Half of the 0.28 rad turn through pi, not half of the 6 rad turn the other way.
        assert!((p[2] - (3.0 + (std::f64::consts::TAU - 6.0) / 2.0)).abs() < 1e-12, "{}", p[2]);
    }

    #[test]
    fn covers_only_once_a_pose_at_or_after_the_stamp_arrived() {
        let mut poses = StampedPoses::default();
        assert!(!poses.covers(0.0));
        assert_eq!(poses.at(0.0), None);
        poses.push(0.95, [0.0; 3]);
        assert!(!poses.covers(1.0));
        poses.push(1.0, [1.0, 0.0, 0.0]);
        assert!(poses.covers(1.0));
        // Out of order and non-finite samples.
        poses.push(0.5, [5.0, 0.0, 0.0]);
        poses.push(2.0, [f64::NAN, 0.0, 0.0]);
        assert!(!poses.covers(2.0));
        assert_eq!(poses.at(0.5), Some([5.0, 0.0, 0.0]));
        assert_eq!(poses.at(0.1), Some([5.0, 0.0, 0.0]), "before the first: the first");
        assert_eq!(poses.at(3.0), Some([1.0, 0.0, 0.0]), "after the last: the last");
    }

    #[test]
    fn old_poses_are_forgotten() {
        let mut poses = StampedPoses::default();
        for k in 0..200 {
            poses.push(k as f64 * 0.05, [k as f64, 0.0, 0.0]);
        }
        assert!(poses.samples.len() <= (HISTORY_S / 0.05) as usize + 2, "{}", poses.samples.len());
        assert_eq!(poses.at(199.0 * 0.05), Some([199.0, 0.0, 0.0]));
    }
}
