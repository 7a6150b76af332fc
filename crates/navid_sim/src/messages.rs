//! ROS 2 messages describing the simulated robot, shared by `sim_node` and the dataset writer.
//! Frames (REP-105): `map` (ground truth), `odom`, `base_link`, `camera_link` (x forward, pitched
//! with the camera) and `camera_optical_frame` (z forward, x right, y down), in which images and
//! CameraInfo are stamped.

use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::{
    Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist, TwistWithCovariance,
    Vector3,
};
use navid_msgs::image::PixelBuffer;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::{CompressedImage, Image};
use navid_msgs::std_msgs::Header;

use crate::camera::CameraConfig;
use crate::pose::Pose2;
use crate::render::Frame;

pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const CAMERA_FRAME: &str = "camera_link";
pub const OPTICAL_FRAME: &str = "camera_optical_frame";

pub fn odometry(stamp: Time, odom: Pose2, v: f64, w: f64) -> Odometry {
    let mut pose = PoseWithCovariance { pose: Pose::planar(odom.x, odom.y, odom.yaw), ..Default::default() };
    // Planar robot: x, y, yaw carry information; z, roll, pitch are fixed (tiny variance).
    for (i, var) in [1e-3, 1e-3, 1e-9, 1e-9, 1e-9, 1e-3].iter().enumerate() {
        pose.covariance[i * 7] = *var;
    }
    let mut twist = TwistWithCovariance { twist: Twist::planar(v, w), ..Default::default() };
    for (i, var) in [1e-3, 1e-9, 1e-9, 1e-9, 1e-9, 1e-3].iter().enumerate() {
        twist.covariance[i * 7] = *var;
    }
    Odometry { header: Header::new(stamp, ODOM_FRAME), child_frame_id: BASE_FRAME.into(), pose, twist }
}

pub fn ground_truth(stamp: Time, pose: Pose2) -> PoseStamped {
    PoseStamped { header: Header::new(stamp, MAP_FRAME), pose: Pose::planar(pose.x, pose.y, pose.yaw) }
}

pub fn odom_transform(stamp: Time, odom: Pose2) -> TransformStamped {
    TransformStamped {
        header: Header::new(stamp, ODOM_FRAME),
        child_frame_id: BASE_FRAME.into(),
        transform: Transform {
            translation: Vector3 { x: odom.x, y: odom.y, z: 0.0 },
            rotation: Quaternion::from_yaw(odom.yaw),
        },
    }
}

/// base_link -> camera_link and camera_link -> camera_optical_frame (latched on /tf_static).
pub fn camera_transforms(stamp: Time, camera: &CameraConfig) -> Vec<TransformStamped> {
    let half = (camera.pitch_deg as f64).to_radians() * 0.5;
    vec![
        TransformStamped {
            header: Header::new(stamp, BASE_FRAME),
            child_frame_id: CAMERA_FRAME.into(),
            transform: Transform {
                translation: Vector3 { x: camera.forward_m as f64, y: 0.0, z: camera.height_m as f64 },
                rotation: Quaternion { x: 0.0, y: half.sin(), z: 0.0, w: half.cos() },
            },
        },
        TransformStamped {
            header: Header::new(stamp, CAMERA_FRAME),
            child_frame_id: OPTICAL_FRAME.into(),
            transform: Transform {
                translation: Vector3::default(),
                rotation: Quaternion { x: -0.5, y: 0.5, z: -0.5, w: 0.5 },
            },
        },
    ]
}

pub fn rgb_image(stamp: Time, frame: &Frame) -> Image {
    Image {
        header: Header::new(stamp, OPTICAL_FRAME),
        height: frame.height,
        width: frame.width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: frame.width * 3,
        data: frame.rgb.clone(),
    }
}

pub fn jpeg_image(stamp: Time, frame: &Frame, quality: u8) -> Result<CompressedImage, navid_msgs::image::ImageError> {
    let buffer =
        PixelBuffer::new(frame.width, frame.height, navid_msgs::image::PixelEncoding::Rgb8, frame.rgb.clone())?;
    navid_msgs::image::compress(&buffer, Header::new(stamp, OPTICAL_FRAME), "jpeg", quality)
}

pub fn depth_image(stamp: Time, frame: &Frame) -> Image {
    let data: Vec<u8> = frame.depth.iter().flat_map(|v| v.to_le_bytes()).collect();
    Image {
        header: Header::new(stamp, OPTICAL_FRAME),
        height: frame.height,
        width: frame.width,
        encoding: "32FC1".into(),
        is_bigendian: 0,
        step: frame.width * 4,
        data,
    }
}

pub fn point(x: f64, y: f64) -> Point {
    Point { x, y, z: 0.0 }
}
