//! ROS 2 interface types for navid.
//!
//! Every type is a plain serde struct whose field order matches its `.msg` definition, so the
//! CDR encoding of `cdr-encoding` (the one ros2-client uses) is byte-identical to rclcpp/rclpy.
//! Each type knows its ROS 2 name, its DDS type name and its full `ros2msg` definition text (the
//! schema form rosbag2 writes into MCAP files); see [`RosMessage`].

pub mod cdr;
pub mod definition;
pub mod dynamic;
mod fixed_array;
pub mod image;
mod registry;
mod time;

pub mod builtin_interfaces;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod nav_msgs;
/// navid's own package, `navid_msgs` on the wire.
pub mod navid;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod visualization_msgs;

pub use definition::DefinitionError;
pub use registry::{known_definition, KNOWN_TYPES};

use serde::{de::DeserializeOwned, Serialize};

/// A ROS 2 message type: its serde layout is its CDR layout.
pub trait RosMessage:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Send + Sync + 'static
{
    /// Package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name inside the package, e.g. `Image`.
    const NAME: &'static str;
    /// The type's own `.msg` text (without its dependencies).
    const DEFINITION: &'static str;

    /// `sensor_msgs/msg/Image`: the name ROS 2 tools, rosbag2 and MCAP schemas use.
    fn ros_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// `sensor_msgs::msg::dds_::Image_`: the type name on the DDS wire.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }

    /// The rosbag2 `ros2msg` schema text: this type's definition followed by every dependency.
    fn full_definition() -> Result<String, DefinitionError> {
        definition::full_definition(&format!("{}/{}", Self::PACKAGE, Self::NAME))
    }
}
