//! What every navid node shares, on top of ros2-client: the `--ros-args` command line, typed
//! parameters from ROS 2 params files, topic name resolution and remapping, QoS presets,
//! `use_sim_time`, logging to stderr and `/rosout`, ROS 2's domain and loopback environment
//! variables, and clean shutdown on SIGINT/SIGTERM.

pub mod args;
pub mod clock;
pub mod context;
pub mod cost_grid;
pub mod diagnostics;
pub mod frame_queue;
pub mod image_input;
pub mod logging;
pub mod names;
pub mod node;
pub mod param_fuzz;
pub mod params;
pub mod paths;
pub mod qos;
pub mod raw;
pub mod signals;
pub mod tf;

pub use clock::Clock;
pub use image_input::{ImageInput, ImageTransport, ReceivedImage};
pub use node::{run_node, RosNode, Shutdown, StartError, StartOptions, TopicError, EXIT_CONFIG};
pub use params::{require, NoParameters, NodeParameters, ParamError};

/// Re-exported so node crates need not depend on ros2-client directly.
pub use ros2_client;
pub use ros2_client::{Publisher, QosProfile, Subscription};
