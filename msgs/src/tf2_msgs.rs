//! tf2_msgs.
use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;

#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}
