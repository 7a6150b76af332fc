//! `navid launch FILE`: start a set of nodes described by a YAML launch config.

pub mod config;
pub mod supervisor;

pub use config::{load, LaunchConfig, LaunchNode};
pub use supervisor::{run, run_with_output, Outcome, Output};

pub(crate) use navid_ros::signals::shutdown_signal;
