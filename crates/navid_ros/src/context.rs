//! The DDS participant of a process, configured from ROS 2's environment variables.
//!
//! ros2-client reads none of them, so navid does: `ROS_DOMAIN_ID`, and the loopback switches
//! `ROS_LOCALHOST_ONLY=1` (Humble) and `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST|OFF` (Jazzy),
//! which restrict the participant to 127.0.0.1. One participant per process: RustDDS finds only
//! about a dozen participants per host without multicast.

use std::net::{IpAddr, Ipv4Addr};

use ros2_client::Context;
use rustdds::DomainParticipantBuilder;

/// Socket buffers large enough for bursts of 640x480 and 1280x720 images (the kernel clamps
/// them to net.core.rmem_max / wmem_max; `.ci/run` raises those where it may).
pub const SOCKET_BUFFER_BYTES: usize = 16 * 1024 * 1024;

#[derive(Debug, thiserror::Error)]
pub enum ContextError {
    #[error("ROS_DOMAIN_ID='{0}' is not a domain id (0..=232)")]
    BadDomainId(String),
    #[error("could not create the DDS participant: {0}")]
    Participant(String),
}

/// What the environment asks of the participant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsEnvironment {
    pub domain_id: u16,
    pub localhost_only: bool,
}

impl DdsEnvironment {
    pub fn from_env() -> Result<Self, ContextError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Read the variables through `lookup` (testable without touching the process environment).
    pub fn from_lookup(lookup: impl Fn(&str) -> Option<String>) -> Result<Self, ContextError> {
        let domain_id = match lookup("ROS_DOMAIN_ID").map(|s| s.trim().to_string()) {
            None => 0,
            Some(s) if s.is_empty() => 0,
            Some(s) => match s.parse::<u16>() {
                Ok(id) if id <= 232 => id,
                _ => return Err(ContextError::BadDomainId(s)),
            },
        };
        let localhost_only = lookup("ROS_LOCALHOST_ONLY").is_some_and(|v| v.trim() == "1")
            || lookup("ROS_AUTOMATIC_DISCOVERY_RANGE")
                .is_some_and(|v| matches!(v.trim().to_ascii_uppercase().as_str(), "LOCALHOST" | "OFF"));
        Ok(DdsEnvironment { domain_id, localhost_only })
    }
}

/// Create the process's ros2-client Context.
pub fn create_context(env: &DdsEnvironment) -> Result<Context, ContextError> {
    let mut builder = DomainParticipantBuilder::new(env.domain_id)
        .socket_receive_buffer_size(SOCKET_BUFFER_BYTES)
        .socket_send_buffer_size(SOCKET_BUFFER_BYTES);
    if env.localhost_only {
        builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let participant = builder.build().map_err(|e| ContextError::Participant(e.to_string()))?;
    Context::from_domain_participant(participant).map_err(|e| ContextError::Participant(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> Result<DdsEnvironment, ContextError> {
        let map: HashMap<String, String> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        DdsEnvironment::from_lookup(|k| map.get(k).cloned())
    }

    #[test]
    fn reads_domain_and_both_loopback_switches() {
        assert_eq!(env(&[]).unwrap(), DdsEnvironment { domain_id: 0, localhost_only: false });
        assert_eq!(env(&[("ROS_DOMAIN_ID", "42")]).unwrap().domain_id, 42);
        assert!(env(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap().localhost_only);
        assert!(!env(&[("ROS_LOCALHOST_ONLY", "0")]).unwrap().localhost_only);
        assert!(env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")]).unwrap().localhost_only);
        assert!(!env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")]).unwrap().localhost_only);
    }

    #[test]
    fn rejects_bad_domain_ids() {
        assert!(matches!(env(&[("ROS_DOMAIN_ID", "233")]), Err(ContextError::BadDomainId(_))));
        assert!(matches!(env(&[("ROS_DOMAIN_ID", "robot")]), Err(ContextError::BadDomainId(_))));
    }
}
