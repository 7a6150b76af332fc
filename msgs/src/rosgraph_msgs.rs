//! rosgraph_msgs.
use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// The simulated time on `/clock`, which nodes follow when `use_sim_time` is true.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clock {
    pub clock: Time,
}
