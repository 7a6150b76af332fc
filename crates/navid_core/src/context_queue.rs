//! The observation context: the newest camera frame and the `size - 1` frames before it spaced
//! at the model's training period, picked from a short history by stamp, so the planner can run
//! on every camera frame while the network sees frames as far apart as in training.

use std::collections::VecDeque;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ContextError {
    #[error("collecting context: {have_s:.2} s of frames, the model needs {need_s:.2} s")]
    Collecting { have_s: f64, need_s: f64 },
    #[error(
        "no camera frame within {tolerance_s:.3} s of {wanted_s:.3} s for the context (a gap in the camera stream)"
    )]
    Gap { wanted_s: f64, tolerance_s: f64 },
}

pub struct ContextQueue {
    size: usize,
    period_s: f64,
    /// (stamp, frame) in stamp order.
    frames: VecDeque<(f64, Vec<u8>)>,
}

impl ContextQueue {
    /// `size` frames (context + the current one) `period_s` apart.
    pub fn new(size: usize, period_s: f64) -> ContextQueue {
        ContextQueue { size: size.max(1), period_s, frames: VecDeque::new() }
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Add a frame (older stamps than the newest are ignored: the context only moves forward).
    pub fn push(&mut self, stamp: f64, frame: Vec<u8>) {
        if self.frames.back().is_some_and(|(t, _)| *t >= stamp) {
            return;
        }
        self.frames.push_back((stamp, frame));
        let keep_from = stamp - self.period_s * (self.size as f64 + 1.0);
        while self.frames.len() > 1 && self.frames.front().is_some_and(|(t, _)| *t < keep_from) {
            self.frames.pop_front();
        }
    }

    /// The context, oldest first, ending with the newest frame. Each earlier frame is the one
    /// nearest to `newest - k · period`, within half a period.
    pub fn frames(&self) -> Result<Vec<&[u8]>, ContextError> {
        let Some((newest, _)) = self.frames.back() else {
            return Err(ContextError::Collecting { have_s: 0.0, need_s: self.span_s() });
        };
        let oldest = self.frames.front().map(|(t, _)| *t).unwrap_or(*newest);
        let tolerance = self.period_s / 2.0;
        if newest - oldest < self.span_s() - tolerance {
            return Err(ContextError::Collecting { have_s: newest - oldest, need_s: self.span_s() });
        }
        let mut out = Vec::with_capacity(self.size);
        for k in (0..self.size).rev() {
            let wanted = newest - k as f64 * self.period_s;
            let nearest = self
                .frames
                .iter()
                .min_by(|a, b| (a.0 - wanted).abs().total_cmp(&(b.0 - wanted).abs()))
                .filter(|(t, _)| (t - wanted).abs() <= tolerance + 1e-9)
                .ok_or(ContextError::Gap { wanted_s: wanted, tolerance_s: tolerance })?;
            out.push(nearest.1.as_slice());
        }
        Ok(out)
    }

    fn span_s(&self) -> f64 {
        (self.size - 1) as f64 * self.period_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_10_hz_camera_gives_a_4_hz_context_ending_at_the_newest_frame() {
        let mut q = ContextQueue::new(4, 0.25);
        for i in 0..7 {
            q.push(i as f64 * 0.1, vec![i as u8]);
            assert!(matches!(q.frames(), Err(ContextError::Collecting { .. })), "frame {i}");
        }
        for i in 7..30 {
            q.push(i as f64 * 0.1, vec![i as u8]);
        }
        // Newest 2.9 s: wanted 2.15, 2.4, 2.65, 2.9 → nearest 2.1 or 2.2 (tie: the first), 2.4, 2.6 or 2.7, 2.9.
        let f: Vec<u8> = q.frames().expect("context").iter().map(|f| f[0]).collect();
        assert_eq!(f.len(), 4);
        assert_eq!(f[3], 29);
        assert!([21, 22].contains(&f[0]) && f[1] == 24 && [26, 27].contains(&f[2]), "{f:?}");
    }

    #[test]
    fn a_gap_in_the_camera_stream_is_reported_and_old_frames_are_ignored() {
        let mut q = ContextQueue::new(3, 0.25);
        for t in [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6] {
            q.push(t, vec![0]);
        }
        assert!(q.frames().is_ok());
        q.push(0.3, vec![9]);
        assert!(q.frames().expect("context").iter().all(|f| f[0] == 0), "a stale frame is not added");
        // A 0.5 s gap: the frame 0.25 s before the newest is missing.
        q.push(1.15, vec![1]);
        assert!(matches!(q.frames(), Err(ContextError::Gap { .. })));
    }
}
