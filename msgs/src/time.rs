//! Conversions between stamps and nanoseconds.
use crate::builtin_interfaces::{Duration, Time};

const NANOS_PER_SEC: i64 = 1_000_000_000;

fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    let nanosec = nanos.rem_euclid(NANOS_PER_SEC) as u32;
    (sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanosec)
}

impl Time {
    /// From nanoseconds since the clock's epoch (negative values are before it).
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Time { sec, nanosec }
    }
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }
    pub fn from_secs_f64(secs: f64) -> Self {
        Self::from_nanos((secs * 1e9).round() as i64)
    }
    pub fn to_secs_f64(self) -> f64 {
        self.to_nanos() as f64 * 1e-9
    }
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

impl Duration {
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Duration { sec, nanosec }
    }
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }
}

impl From<std::time::Duration> for Duration {
    fn from(d: std::time::Duration) -> Self {
        Duration::from_nanos(d.as_nanos().min(i64::MAX as u128) as i64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanos_round_trip_including_negative() {
        for n in [0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789, -1, -1_500_000_000] {
            assert_eq!(Time::from_nanos(n).to_nanos(), n, "{n}");
            assert_eq!(Duration::from_nanos(n).to_nanos(), n, "{n}");
        }
        // ROS keeps nanosec in [0, 1e9): -1 ns is sec -1, nanosec 999999999.
        assert_eq!(Time::from_nanos(-1), Time { sec: -1, nanosec: 999_999_999 });
    }

    #[test]
    fn seconds_as_float() {
        assert_eq!(Time::from_secs_f64(1.25), Time { sec: 1, nanosec: 250_000_000 });
        assert!((Time { sec: 3, nanosec: 500_000_000 }.to_secs_f64() - 3.5).abs() < 1e-12);
    }
}
