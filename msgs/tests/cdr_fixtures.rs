//! Byte-exact CDR conformance against fixtures serialised by an independent implementation
//! (PyPI `rosbags`); regenerate them with `python3 msgs/tests/fixtures/generate_cdr_fixtures.py`.

use std::path::Path;

use navid_msgs::cdr::{from_cdr, to_cdr};
use navid_msgs::*;

fn check<T: RosMessage>(failures: &mut Vec<String>) {
    let stem = format!("{}__{}", T::PACKAGE, T::NAME);
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cdr");
    let cdr = std::fs::read(dir.join(format!("{stem}.cdr"))).unwrap_or_else(|e| panic!("{stem}.cdr: {e}"));
    let json = std::fs::read_to_string(dir.join(format!("{stem}.json"))).unwrap_or_else(|e| panic!("{stem}.json: {e}"));
    let expected: T = match serde_json::from_str(&json) {
        Ok(v) => v,
        Err(e) => return failures.push(format!("{stem}: JSON does not match the struct: {e}")),
    };
    match from_cdr::<T>(&cdr) {
        Ok(decoded) if decoded == expected => {}
        Ok(decoded) => failures.push(format!("{stem}: decoded {decoded:?}\n  expected {expected:?}")),
        Err(e) => failures.push(format!("{stem}: decode failed: {e}")),
    }
    match to_cdr(&expected) {
        // rosbags pads the end of a message to 4 bytes; DDS payloads may carry such padding.
        Ok(encoded) if encoded == cdr || padded_equal(&encoded, &cdr) => {}
        Ok(encoded) => failures.push(format!(
            "{stem}: encoded {} bytes {:02x?}\n  fixture {} bytes {:02x?}",
            encoded.len(),
            encoded,
            cdr.len(),
            cdr
        )),
        Err(e) => failures.push(format!("{stem}: encode failed: {e}")),
    }
}

/// True when `fixture` is `ours` followed only by zero padding up to a 4-byte boundary.
fn padded_equal(ours: &[u8], fixture: &[u8]) -> bool {
    fixture.len() > ours.len()
        && fixture.len() - ours.len() < 4
        && fixture.starts_with(ours)
        && fixture[ours.len()..].iter().all(|&b| b == 0)
}

macro_rules! check_all {
    ($failures:ident; $($ty:ty),* $(,)?) => {{
        let mut count = 0usize;
        $( check::<$ty>(&mut $failures); count += 1; )*
        count
    }};
}

#[test]
fn every_type_matches_rosbags_byte_for_byte() {
    let mut failures = Vec::new();
    let count = check_all!(failures;
        builtin_interfaces::Time, builtin_interfaces::Duration,
        std_msgs::Header, std_msgs::Bool, std_msgs::String, std_msgs::UInt32, std_msgs::ColorRGBA,
        std_msgs::MultiArrayDimension, std_msgs::MultiArrayLayout, std_msgs::Float32MultiArray,
        geometry_msgs::Point, geometry_msgs::Point32, geometry_msgs::Vector3, geometry_msgs::Quaternion,
        geometry_msgs::Pose, geometry_msgs::PoseStamped, geometry_msgs::PoseWithCovariance,
        geometry_msgs::Twist, geometry_msgs::TwistStamped, geometry_msgs::TwistWithCovariance,
        geometry_msgs::Transform, geometry_msgs::TransformStamped, geometry_msgs::PointStamped,
        sensor_msgs::Image, sensor_msgs::CompressedImage, sensor_msgs::CameraInfo, sensor_msgs::RegionOfInterest,
        nav_msgs::Odometry, nav_msgs::Path, nav_msgs::OccupancyGrid, nav_msgs::MapMetaData,
        tf2_msgs::TFMessage, rosgraph_msgs::Clock,
        visualization_msgs::Marker, visualization_msgs::MarkerArray,
        visualization_msgs::UVCoordinate, visualization_msgs::MeshFile,
        diagnostic_msgs::DiagnosticArray, diagnostic_msgs::DiagnosticStatus, diagnostic_msgs::KeyValue,
        navid::CostGrid,
    );
    assert_eq!(count, KNOWN_TYPES.len(), "every registered type has a fixture check");
    assert!(failures.is_empty(), "{} of {count} types differ:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn names_follow_ros2_conventions() {
    assert_eq!(sensor_msgs::Image::ros_name(), "sensor_msgs/msg/Image");
    assert_eq!(sensor_msgs::Image::dds_type_name(), "sensor_msgs::msg::dds_::Image_");
    assert_eq!(rosgraph_msgs::Clock::dds_type_name(), "rosgraph_msgs::msg::dds_::Clock_");
}

#[test]
fn odometry_full_definition_lists_each_dependency_once() {
    let text = nav_msgs::Odometry::full_definition().unwrap();
    for dep in [
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist",
        "geometry_msgs/Vector3",
    ] {
        assert_eq!(text.matches(&format!("\nMSG: {dep}\n")).count(), 1, "{dep} in\n{text}");
    }
}
