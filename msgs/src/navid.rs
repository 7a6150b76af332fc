//! navid's own interface types: ROS package `navid_msgs`, definitions in msg/navid_msgs.
use serde::{Deserialize, Serialize};

use crate::geometry_msgs::Pose;
use crate::std_msgs::Header;

/// See msg/navid_msgs/CostGrid.msg.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct CostGrid {
    pub header: Header,
    pub resolution: f32,
    pub width: u32,
    pub height: u32,
    pub origin: Pose,
    pub outside_cost: f32,
    pub data: Vec<f32>,
}
