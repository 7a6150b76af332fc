//! Hand-off from a node's DDS loop to its processing thread. Frames (camera or depth images) can
//! be slower to process than they arrive; with dropping on, a new frame replaces the one still
//! waiting (counted), so the worker always takes the newest and never falls behind. Other inputs
//! (calibration, transforms, odometry) are never dropped and keep their order.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

pub enum Item<F, O> {
    Frame(F),
    Other(O),
}

struct State<F, O> {
    items: VecDeque<Item<F, O>>,
    dropped: u64,
    closed: bool,
}

pub struct FrameQueue<F, O> {
    drop_frames: bool,
    state: Mutex<State<F, O>>,
    ready: Condvar,
}

impl<F, O> FrameQueue<F, O> {
    pub fn new(drop_frames: bool) -> Self {
        FrameQueue {
            drop_frames,
            state: Mutex::new(State { items: VecDeque::new(), dropped: 0, closed: false }),
            ready: Condvar::new(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State<F, O>> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn push_frame(&self, frame: F) {
        let mut s = self.lock();
        if self.drop_frames {
            let before = s.items.len();
            s.items.retain(|i| !matches!(i, Item::Frame(_)));
            s.dropped += (before - s.items.len()) as u64;
        }
        s.items.push_back(Item::Frame(frame));
        self.ready.notify_one();
    }

    pub fn push_other(&self, other: O) {
        self.lock().items.push_back(Item::Other(other));
        self.ready.notify_one();
    }

    /// The next item, waiting up to `timeout`; None on timeout or once closed and empty.
    pub fn pop(&self, timeout: Duration) -> Option<Item<F, O>> {
        let mut s = self.lock();
        if s.items.is_empty() && !s.closed {
            s = self.ready.wait_timeout(s, timeout).unwrap_or_else(|p| p.into_inner()).0;
        }
        s.items.pop_front()
    }

    /// Frames replaced before the worker took them.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Wake the worker; `pop` returns what is left, then None.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    pub fn is_closed(&self) -> bool {
        self.lock().closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(q: &FrameQueue<u32, &'static str>) -> Vec<String> {
        let mut out = Vec::new();
        while let Some(i) = q.pop(Duration::from_millis(1)) {
            out.push(match i {
                Item::Frame(f) => format!("f{f}"),
                Item::Other(o) => o.to_string(),
            });
        }
        out
    }

    #[test]
    fn a_new_frame_replaces_the_waiting_one_but_other_inputs_stay() {
        let q = FrameQueue::new(true);
        q.push_frame(1);
        q.push_other("info");
        q.push_frame(2);
        q.push_frame(3);
        assert_eq!(drain(&q), ["info", "f3"]);
        assert_eq!(q.dropped(), 2);
    }

    #[test]
    fn without_dropping_every_frame_is_kept_in_order() {
        let q = FrameQueue::new(false);
        for f in 0..4 {
            q.push_frame(f);
        }
        assert_eq!(drain(&q), ["f0", "f1", "f2", "f3"]);
        assert_eq!(q.dropped(), 0);
    }

    #[test]
    fn close_wakes_a_waiting_worker() {
        let q = std::sync::Arc::new(FrameQueue::<u32, ()>::new(true));
        let worker = {
            let q = q.clone();
            std::thread::spawn(move || q.pop(Duration::from_secs(30)).is_none())
        };
        std::thread::sleep(Duration::from_millis(50));
        q.close();
        assert!(worker.join().unwrap());
    }
}
