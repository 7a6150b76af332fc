//! Decoding by type name, for tools that meet messages whose type is known only at run time
//! (`navid bag cat`).

use crate::cdr::{from_cdr, CdrError};
use crate::*;

/// Decode CDR of the type `type_name` (`pkg/msg/Name` or `pkg/Name`) to JSON with ROS field
/// names; `None` when navid_msgs does not define that type.
pub fn decode_to_json(type_name: &str, cdr: &[u8]) -> Option<Result<serde_json::Value, CdrError>> {
    fn go<T: RosMessage>(cdr: &[u8]) -> Result<serde_json::Value, CdrError> {
        let msg: T = from_cdr(cdr)?;
        serde_json::to_value(&msg).map_err(|e| CdrError::Decode(e.to_string()))
    }
    macro_rules! dispatch {
        ($($ty:ty),* $(,)?) => {{
            let short = type_name.replacen("/msg/", "/", 1);
            $(
                if short == format!("{}/{}", <$ty as RosMessage>::PACKAGE, <$ty as RosMessage>::NAME) {
                    return Some(go::<$ty>(cdr));
                }
            )*
            None
        }};
    }
    dispatch!(
        builtin_interfaces::Time,
        builtin_interfaces::Duration,
        std_msgs::Header,
        std_msgs::Bool,
        std_msgs::String,
        std_msgs::UInt32,
        std_msgs::ColorRGBA,
        std_msgs::MultiArrayDimension,
        std_msgs::MultiArrayLayout,
        std_msgs::Float32MultiArray,
        geometry_msgs::Point,
        geometry_msgs::Point32,
        geometry_msgs::Vector3,
        geometry_msgs::Quaternion,
        geometry_msgs::Pose,
        geometry_msgs::PoseStamped,
        geometry_msgs::PoseWithCovariance,
        geometry_msgs::Twist,
        geometry_msgs::TwistStamped,
        geometry_msgs::TwistWithCovariance,
        geometry_msgs::Transform,
        geometry_msgs::TransformStamped,
        geometry_msgs::PointStamped,
        sensor_msgs::Image,
        sensor_msgs::CompressedImage,
        sensor_msgs::CameraInfo,
        sensor_msgs::RegionOfInterest,
        nav_msgs::Odometry,
        nav_msgs::Path,
        nav_msgs::OccupancyGrid,
        nav_msgs::MapMetaData,
        tf2_msgs::TFMessage,
        rosgraph_msgs::Clock,
        visualization_msgs::Marker,
        visualization_msgs::MarkerArray,
        visualization_msgs::UVCoordinate,
        visualization_msgs::MeshFile,
        diagnostic_msgs::DiagnosticArray,
        diagnostic_msgs::DiagnosticStatus,
        diagnostic_msgs::KeyValue,
        navid::CostGrid,
    )
}

/// Replace every array of more than `max` numbers by a short description, so that an image
/// prints as one line instead of a million numbers.
pub fn abbreviate_arrays(value: &mut serde_json::Value, max: usize) {
    match value {
        serde_json::Value::Array(items) if items.len() > max && items.iter().all(serde_json::Value::is_number) => {
            *value = serde_json::Value::String(format!("<{} values>", items.len()));
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(|v| abbreviate_arrays(v, max)),
        serde_json::Value::Object(map) => map.values_mut().for_each(|v| abbreviate_arrays(v, max)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_known_types_by_name_and_declines_unknown_ones() {
        let bytes = cdr::to_cdr(&std_msgs::String { data: "hi".into() }).unwrap();
        let json = decode_to_json("std_msgs/msg/String", &bytes).unwrap().unwrap();
        assert_eq!(json, serde_json::json!({"data": "hi"}));
        assert!(decode_to_json("std_msgs/String", &bytes).is_some());
        assert!(decode_to_json("my_msgs/msg/Thing", &bytes).is_none());
        assert!(decode_to_json("sensor_msgs/msg/Image", &bytes).unwrap().is_err());
    }

    #[test]
    fn every_registered_type_is_decodable_by_name() {
        for (name, _) in KNOWN_TYPES {
            assert!(decode_to_json(name, &[0, 1, 0, 0]).is_some(), "{name} missing from the dispatch table");
        }
    }

    #[test]
    fn long_numeric_arrays_are_abbreviated() {
        let mut v = serde_json::json!({"data": [1, 2, 3, 4], "k": [1.0, 2.0], "names": ["a", "b", "c", "d"]});
        abbreviate_arrays(&mut v, 3);
        assert_eq!(v, serde_json::json!({"data": "<4 values>", "k": [1.0, 2.0], "names": ["a", "b", "c", "d"]}));
    }
}
