//! builtin_interfaces: Time and Duration.
use serde::{Deserialize, Serialize};

/// A point in time: seconds and nanoseconds since the epoch of its clock (wall or sim).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// A signed span of time.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
