//! /diagnostics for nodes that process frames on a worker thread: the worker reports results,
//! problems (logged at most once a second) and its latest status; the DDS loop publishes the
//! status periodically as `diagnostic_msgs/DiagnosticArray`.

use std::time::Duration;

use navid_msgs::builtin_interfaces::Time;
use navid_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use navid_msgs::std_msgs::Header;
use ros2_client::Publisher;

use crate::logging::Throttle;
use crate::node::{RosNode, TopicError};
use crate::qos;

/// What a worker sends back to its node's DDS loop.
pub enum WorkerOutput<T> {
    /// Something to publish.
    Result(Box<T>),
    /// A frame that could not be used, and why.
    Problem(String),
    Status(DiagnosticStatus),
}

pub struct StatusPublisher {
    publisher: Publisher<DiagnosticArray>,
    latest: Option<DiagnosticStatus>,
    problems: Throttle,
}

impl StatusPublisher {
    pub fn new<P>(node: &mut RosNode<P>) -> Result<Self, TopicError> {
        Ok(StatusPublisher {
            publisher: node.publisher::<DiagnosticArray>("/diagnostics", &qos::reliable(10))?,
            latest: None,
            problems: Throttle::new(Duration::from_secs(1)),
        })
    }

    /// Take a worker output: a result is handed back, the rest is kept or logged.
    pub fn take<T>(&mut self, out: WorkerOutput<T>) -> Option<T> {
        match out {
            WorkerOutput::Result(r) => return Some(*r),
            WorkerOutput::Problem(why) => self.problems.warn(why),
            WorkerOutput::Status(s) => self.latest = Some(s),
        }
        None
    }

    /// Publish the latest status (best effort: diagnostics never stop a node).
    pub fn publish(&self, now: Time) {
        if let Some(s) = &self.latest {
            let msg = DiagnosticArray { header: Header::new(now, ""), status: vec![s.clone()] };
            let _ = self.publisher.publish(msg);
        }
    }
}
