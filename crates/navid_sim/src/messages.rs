//! ROS 2 messages describing the simulated robot, shared by `sim_node` and the dataset writer.
//! Frames (REP-105): `map` (ground truth), `odom`, `base_link`, `camera_link` (x forward, pitched
//! with the camera) and `camera_optical_frame` (z forward, x right, y down), in which images and
//! CameraInfo are stamped.

use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::{
    Point, PointStamped, Pose, PoseStamped, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3,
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

/// A bumper contact: the touched point of a solid (world frame) in `base_link` of the robot at
/// `pose`, at floor height.
pub fn bumper_contact(stamp: Time, pose: Pose2, contact_world: [f64; 2]) -> PointStamped {
    let local = pose.inverse_compose(Pose2::new(contact_world[0], contact_world[1], pose.yaw));
    PointStamped { header: Header::new(stamp, BASE_FRAME), point: Point { x: local.x, y: local.y, z: 0.0 } }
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

/// map -> odom: odometry starts at the robot's start pose in the world (drift aside).
pub fn map_to_odom(stamp: Time, start: Pose2) -> TransformStamped {
    TransformStamped {
        header: Header::new(stamp, MAP_FRAME),
        child_frame_id: ODOM_FRAME.into(),
        transform: Transform {
            translation: Vector3 { x: start.x, y: start.y, z: 0.0 },
            rotation: Quaternion::from_yaw(start.yaw),
        },
    }
}

/// The world's solids as rviz2 / Foxglove markers in `map`: wall segments as boxes, blocks as
/// triangle-list prisms, cylinders as cylinders, each in its material's mean colour (injected
/// obstacles red).
pub fn world_markers(stamp: Time, world: &crate::world::World) -> navid_msgs::visualization_msgs::MarkerArray {
    use navid_msgs::std_msgs::ColorRGBA;
    use navid_msgs::visualization_msgs::{Marker, MarkerArray};
    let colour = |material: &str, injected: bool| {
        if injected {
            return ColorRGBA::new(0.86, 0.16, 0.16, 1.0);
        }
        let c = world.materials.get(material).map_or([0.5; 3], |m| m.albedo(0.37, 0.61));
        ColorRGBA::new(c[0].clamp(0.0, 1.0), c[1].clamp(0.0, 1.0), c[2].clamp(0.0, 1.0), 1.0)
    };
    let base = |ns: &str, id: i32, type_: i32| Marker {
        header: Header::new(stamp, MAP_FRAME),
        ns: ns.into(),
        id,
        type_,
        action: Marker::ADD,
        pose: Pose::planar(0.0, 0.0, 0.0),
        scale: Vector3 { x: 1.0, y: 1.0, z: 1.0 },
        ..Marker::default()
    };
    let mut markers = Vec::new();
    for w in &world.walls {
        for seg in w.points.windows(2) {
            let (a, b) = (seg[0], seg[1]);
            let len = crate::world::dist(a, b) as f64 + w.thickness as f64;
            let mut m = base("walls", markers.len() as i32, Marker::CUBE);
            let yaw = ((b[1] - a[1]) as f64).atan2((b[0] - a[0]) as f64);
            m.pose = Pose::planar(((a[0] + b[0]) * 0.5) as f64, ((a[1] + b[1]) * 0.5) as f64, yaw);
            m.pose.position.z = ((w.bottom + w.height) * 0.5) as f64;
            m.scale = Vector3 { x: len, y: w.thickness as f64, z: (w.height - w.bottom) as f64 };
            m.color = colour(&w.material, false);
            markers.push(m);
        }
    }
    for b in &world.blocks {
        let mut m = base("blocks", markers.len() as i32, Marker::TRIANGLE_LIST);
        let p = crate::world::ccw(&b.polygon);
        let (z0, z1) = (b.bottom as f64, b.height as f64);
        let pt = |q: [f32; 2], z: f64| Point { x: q[0] as f64, y: q[1] as f64, z };
        for i in 1..p.len().saturating_sub(1) {
            m.points.extend([pt(p[0], z1), pt(p[i], z1), pt(p[i + 1], z1)]);
        }
        for i in 0..p.len() {
            let (a, c) = (p[i], p[(i + 1) % p.len()]);
            m.points.extend([pt(a, z0), pt(c, z0), pt(c, z1), pt(a, z0), pt(c, z1), pt(a, z1)]);
        }
        m.color = colour(&b.material, b.injected);
        markers.push(m);
    }
    for c in &world.cylinders {
        let mut m = base("cylinders", markers.len() as i32, Marker::CYLINDER);
        m.pose = Pose::planar(c.center[0] as f64, c.center[1] as f64, 0.0);
        m.pose.position.z = ((c.bottom + c.height) * 0.5) as f64;
        let d = (c.radius * 2.0) as f64;
        m.scale = Vector3 { x: d, y: d, z: (c.height - c.bottom) as f64 };
        m.color = colour(&c.material, c.injected);
        markers.push(m);
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_markers_cover_every_solid_and_encode() {
        let world = crate::generate::generate(crate::world::WorldKind::Outdoor, 3, "o");
        let array = world_markers(Time::from_nanos(1), &world);
        let segments: usize = world.walls.iter().map(|w| w.points.len() - 1).sum();
        assert_eq!(array.markers.len(), segments + world.blocks.len() + world.cylinders.len());
        let ids: std::collections::BTreeSet<i32> = array.markers.iter().map(|m| m.id).collect();
        assert_eq!(ids.len(), array.markers.len(), "unique ids");
        for m in &array.markers {
            assert!(m.scale.z > 0.0 && m.color.a == 1.0);
            if m.type_ == navid_msgs::visualization_msgs::Marker::TRIANGLE_LIST {
                assert_eq!(m.points.len() % 3, 0);
            }
        }
        let cdr = navid_msgs::cdr::to_cdr(&array).unwrap();
        let back: navid_msgs::visualization_msgs::MarkerArray = navid_msgs::cdr::from_cdr(&cdr).unwrap();
        assert_eq!(back, array);
    }
}
