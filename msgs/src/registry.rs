//! The table of every type navid_msgs defines, and the trait impls generated from it.

/// Declares each type's ROS identity and adds its definition to [`KNOWN_TYPES`].
macro_rules! register {
    ($($ty:path => $pkg:literal / $name:literal;)*) => {
        $(
            impl $crate::RosMessage for $ty {
                const PACKAGE: &'static str = $pkg;
                const NAME: &'static str = $name;
                const DEFINITION: &'static str =
                    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/", $pkg, "/", $name, ".msg"));
            }
        )*

        /// `(pkg/Name, .msg text)` for every type this crate defines, sorted by name.
        pub const KNOWN_TYPES: &[(&str, &str)] = &[
            $(
                (concat!($pkg, "/", $name),
                 include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/", $pkg, "/", $name, ".msg"))),
            )*
        ];
    };
}

register! {
    crate::builtin_interfaces::Duration => "builtin_interfaces" / "Duration";
    crate::builtin_interfaces::Time => "builtin_interfaces" / "Time";
    crate::diagnostic_msgs::DiagnosticArray => "diagnostic_msgs" / "DiagnosticArray";
    crate::diagnostic_msgs::DiagnosticStatus => "diagnostic_msgs" / "DiagnosticStatus";
    crate::diagnostic_msgs::KeyValue => "diagnostic_msgs" / "KeyValue";
    crate::geometry_msgs::Point => "geometry_msgs" / "Point";
    crate::geometry_msgs::Point32 => "geometry_msgs" / "Point32";
    crate::geometry_msgs::PointStamped => "geometry_msgs" / "PointStamped";
    crate::geometry_msgs::Pose => "geometry_msgs" / "Pose";
    crate::geometry_msgs::PoseStamped => "geometry_msgs" / "PoseStamped";
    crate::geometry_msgs::PoseWithCovariance => "geometry_msgs" / "PoseWithCovariance";
    crate::geometry_msgs::Quaternion => "geometry_msgs" / "Quaternion";
    crate::geometry_msgs::Transform => "geometry_msgs" / "Transform";
    crate::geometry_msgs::TransformStamped => "geometry_msgs" / "TransformStamped";
    crate::geometry_msgs::Twist => "geometry_msgs" / "Twist";
    crate::geometry_msgs::TwistStamped => "geometry_msgs" / "TwistStamped";
    crate::geometry_msgs::TwistWithCovariance => "geometry_msgs" / "TwistWithCovariance";
    crate::geometry_msgs::Vector3 => "geometry_msgs" / "Vector3";
    crate::nav_msgs::MapMetaData => "nav_msgs" / "MapMetaData";
    crate::nav_msgs::OccupancyGrid => "nav_msgs" / "OccupancyGrid";
    crate::nav_msgs::Odometry => "nav_msgs" / "Odometry";
    crate::nav_msgs::Path => "nav_msgs" / "Path";
    crate::navid::CostGrid => "navid_msgs" / "CostGrid";
    crate::rosgraph_msgs::Clock => "rosgraph_msgs" / "Clock";
    crate::sensor_msgs::CameraInfo => "sensor_msgs" / "CameraInfo";
    crate::sensor_msgs::CompressedImage => "sensor_msgs" / "CompressedImage";
    crate::sensor_msgs::Image => "sensor_msgs" / "Image";
    crate::sensor_msgs::RegionOfInterest => "sensor_msgs" / "RegionOfInterest";
    crate::std_msgs::Bool => "std_msgs" / "Bool";
    crate::std_msgs::ColorRGBA => "std_msgs" / "ColorRGBA";
    crate::std_msgs::Float32MultiArray => "std_msgs" / "Float32MultiArray";
    crate::std_msgs::Header => "std_msgs" / "Header";
    crate::std_msgs::MultiArrayDimension => "std_msgs" / "MultiArrayDimension";
    crate::std_msgs::MultiArrayLayout => "std_msgs" / "MultiArrayLayout";
    crate::std_msgs::String => "std_msgs" / "String";
    crate::std_msgs::UInt32 => "std_msgs" / "UInt32";
    crate::tf2_msgs::TFMessage => "tf2_msgs" / "TFMessage";
    crate::visualization_msgs::Marker => "visualization_msgs" / "Marker";
    crate::visualization_msgs::MarkerArray => "visualization_msgs" / "MarkerArray";
    crate::visualization_msgs::MeshFile => "visualization_msgs" / "MeshFile";
    crate::visualization_msgs::UVCoordinate => "visualization_msgs" / "UVCoordinate";
}

/// The `.msg` text of a known type, by `pkg/Name` or `pkg/msg/Name`.
pub fn known_definition(type_name: &str) -> Option<&'static str> {
    let short = type_name.replacen("/msg/", "/", 1);
    KNOWN_TYPES.binary_search_by(|(name, _)| (*name).cmp(short.as_str())).ok().map(|i| KNOWN_TYPES[i].1)
}
