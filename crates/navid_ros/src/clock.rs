//! Node time: the wall clock, or `/clock` (rosgraph_msgs/Clock) when `use_sim_time` is true.
//!
//! ros2-client's own sim time subscribes `/clock` as builtin_interfaces/Time, which does not
//! match rosgraph_msgs/Clock publishers, so navid follows `/clock` itself.

use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::Arc;

use navid_msgs::builtin_interfaces::Time;

/// Sim time before the first `/clock` message: zero, as in rclcpp.
const UNSET: i64 = 0;

#[derive(Clone, Debug)]
pub struct Clock {
    sim_nanos: Option<Arc<AtomicI64>>,
}

impl Clock {
    pub fn wall() -> Self {
        Clock { sim_nanos: None }
    }

    /// A simulated clock; feed it with [`Clock::set_sim_time`].
    pub fn simulated() -> Self {
        Clock { sim_nanos: Some(Arc::new(AtomicI64::new(UNSET))) }
    }

    pub fn is_simulated(&self) -> bool {
        self.sim_nanos.is_some()
    }

    /// Current time: wall time, or the latest `/clock` (zero until one arrived).
    pub fn now(&self) -> Time {
        match &self.sim_nanos {
            Some(n) => Time::from_nanos(n.load(Ordering::Acquire)),
            None => wall_now(),
        }
    }

    /// Advance sim time (ignored on a wall clock). Time may jump backwards when a replay loops.
    pub fn set_sim_time(&self, t: Time) {
        if let Some(n) = &self.sim_nanos {
            n.store(t.to_nanos(), Ordering::Release);
        }
    }

    /// True once a simulated clock has received a time (always true on the wall clock).
    pub fn is_running(&self) -> bool {
        self.sim_nanos.as_ref().is_none_or(|n| n.load(Ordering::Acquire) != UNSET)
    }
}

/// Wall time since the Unix epoch. Used for stamps of live data and logs, never for decisions.
pub fn wall_now() -> Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time::from_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_follows_set_time_and_starts_at_zero() {
        let c = Clock::simulated();
        assert!(!c.is_running());
        assert_eq!(c.now(), Time::default());
        c.set_sim_time(Time { sec: 12, nanosec: 5 });
        assert_eq!(c.now(), Time { sec: 12, nanosec: 5 });
        assert!(c.is_running());
        let wall = Clock::wall();
        wall.set_sim_time(Time { sec: 1, nanosec: 0 });
        assert!(wall.now().sec > 1_600_000_000);
    }
}
