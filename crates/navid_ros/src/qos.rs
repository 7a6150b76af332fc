//! QoS presets matching rclcpp's, and the parameter that picks one for a subscription.

use std::time::Duration;

use ros2_client::QosProfile;
use serde::{Deserialize, Serialize};

use ros2_client::qos::{Durability, History, Liveliness, Reliability, WhenFull};

fn profile(reliability: Reliability, durability: Durability, depth: usize) -> QosProfile {
    QosProfile {
        reliability,
        durability,
        history: History::KeepLast { depth },
        deadline: None,
        lifespan: None,
        liveliness: Liveliness::Automatic,
        liveliness_lease: None,
    }
}

/// A reliable writer waits this long for room in a full history before the write fails.
const RELIABLE_BLOCK: Duration = Duration::from_millis(200);

/// rclcpp's `SensorDataQoS`: best effort, keep last 5, volatile. What camera drivers publish.
pub fn sensor_data() -> QosProfile {
    profile(Reliability::BestEffort, Durability::Volatile, 5)
}

/// Reliable, keep last `depth`, volatile: rclcpp's default with a chosen depth.
pub fn reliable(depth: usize) -> QosProfile {
    profile(Reliability::Reliable { when_full: WhenFull::Wait(RELIABLE_BLOCK) }, Durability::Volatile, depth.max(1))
}

/// Reliable + transient local, keep last 1: late joiners get the last sample (maps, camera info,
/// static transforms), like rclcpp's `rclcpp::QoS(1).transient_local()`.
pub fn latched() -> QosProfile {
    profile(Reliability::Reliable { when_full: WhenFull::Wait(RELIABLE_BLOCK) }, Durability::TransientLocal, 1)
}

/// rclcpp's `ClockQoS`: best effort, keep last 1.
pub fn clock() -> QosProfile {
    profile(Reliability::BestEffort, Durability::Volatile, 1)
}

/// The `*_qos` parameter of a subscription: `sensor_data` (best effort, matches every
/// publisher) or `reliable` (lossless, matches only reliable publishers).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum SubscriptionQos {
    #[default]
    SensorData,
    Reliable,
}

impl SubscriptionQos {
    pub fn profile(self, depth: usize) -> QosProfile {
        match self {
            Self::SensorData => profile(Reliability::BestEffort, Durability::Volatile, depth.max(1)),
            Self::Reliable => reliable(depth),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_the_documented_policies() {
        assert_eq!(sensor_data().reliability, Reliability::BestEffort);
        assert_eq!(sensor_data().history, History::KeepLast { depth: 5 });
        assert!(matches!(reliable(10).reliability, Reliability::Reliable { .. }));
        assert_eq!(reliable(0).history, History::KeepLast { depth: 1 });
        assert_eq!(latched().durability, Durability::TransientLocal);
        assert_eq!(SubscriptionQos::Reliable.profile(3), reliable(3));
        let parsed: SubscriptionQos = serde_yaml::from_str("reliable").unwrap();
        assert_eq!(parsed, SubscriptionQos::Reliable);
    }
}
