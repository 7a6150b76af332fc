//! Pinhole camera from a CameraInfo K matrix, in the ROS optical frame (z forward, x right,
//! y down; pixel (u, v) integers at pixel centres, as K maps them).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    #[error("camera intrinsics fx {fx}, fy {fy} must be positive and finite")]
    Focal { fx: f64, fy: f64 },
    #[error("camera image size {width}x{height} must be non-zero")]
    Size { width: u32, height: u32 },
    #[error("principal point ({cx}, {cy}) must be finite")]
    Principal { cx: f64, cy: f64 },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl PinholeCamera {
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32) -> Result<PinholeCamera, CameraError> {
        if !(fx > 0.0 && fy > 0.0 && fx.is_finite() && fy.is_finite()) {
            return Err(CameraError::Focal { fx, fy });
        }
        if width == 0 || height == 0 {
            return Err(CameraError::Size { width, height });
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(CameraError::Principal { cx, cy });
        }
        Ok(PinholeCamera { fx, fy, cx, cy, width, height })
    }

    /// From sensor_msgs/CameraInfo's row-major K and image size.
    pub fn from_k(k: &[f64; 9], width: u32, height: u32) -> Result<PinholeCamera, CameraError> {
        PinholeCamera::new(k[0], k[4], k[2], k[5], width, height)
    }

    /// The same camera for an image resized to `width` x `height` (pixel centres kept).
    pub fn scaled_to(&self, width: u32, height: u32) -> PinholeCamera {
        let (sx, sy) = (width as f64 / self.width as f64, height as f64 / self.height as f64);
        PinholeCamera {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        }
    }

    /// The optical-frame point at pixel (u, v) whose depth (optical z) is `depth`.
    pub fn unproject(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        Point3::new((u - self.cx) / self.fx * depth, (v - self.cy) / self.fy * depth, depth)
    }

    /// Pixel coordinates of an optical-frame point in front of the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<[f64; 2]> {
        (p.z > 1e-9).then(|| [self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy])
    }
}

/// The fixed rotation from a camera's body frame (REP-103: x forward, y left, z up) to its
/// optical frame (z forward, x right, y down), as `camera_link -> camera_optical_frame`.
pub fn body_from_optical() -> Isometry3<f64> {
    // Columns: optical x (right) = -y body, optical y (down) = -z body, optical z (fwd) = x body.
    let m = nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    let r = UnitQuaternion::from_matrix(&m);
    Isometry3::from_parts(Translation3::identity(), r)
}

/// A pose in the plane (x, y, yaw) as a 3-D isometry.
/// base_link ← optical frame for a camera body (x forward, z up) at [x, y, z, roll, pitch, yaw]
/// (metres, radians) in base_link: the form of navid's `base_from_camera` parameters. None
/// unless exactly six finite values.
pub fn optical_mount(base_from_camera: &[f64]) -> Option<Isometry3<f64>> {
    let [x, y, z, roll, pitch, yaw] = <[f64; 6]>::try_from(base_from_camera).ok()?;
    if base_from_camera.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let body = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(roll, pitch, yaw));
    Some(body * body_from_optical())
}

pub fn planar(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_unproject_and_k_is_read_row_major() {
        let k = [100.0, 0.0, 79.5, 0.0, 110.0, 59.5, 0.0, 0.0, 1.0];
        let cam = PinholeCamera::from_k(&k, 160, 120).unwrap();
        assert_eq!((cam.fx, cam.fy, cam.cx, cam.cy), (100.0, 110.0, 79.5, 59.5));
        let p = cam.unproject(12.0, 100.0, 3.0);
        let uv = cam.project(&p).unwrap();
        assert!((uv[0] - 12.0).abs() < 1e-12 && (uv[1] - 100.0).abs() < 1e-12);
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(PinholeCamera::from_k(&[0.0; 9], 160, 120).is_err());
    }

    #[test]
    fn scaling_keeps_pixel_centres() {
        let cam = PinholeCamera::new(100.0, 100.0, 79.5, 59.5, 160, 120).unwrap();
        let half = cam.scaled_to(80, 60);
        assert_eq!((half.cx, half.cy, half.fx), (39.5, 29.5, 50.0));
    }

    #[test]
    fn optical_axes_map_to_body_axes() {
        let t = body_from_optical();
        let fwd = t * Point3::new(0.0, 0.0, 1.0);
        let right = t * Point3::new(1.0, 0.0, 0.0);
        let down = t * Point3::new(0.0, 1.0, 0.0);
        for (got, want) in [(fwd, [1.0, 0.0, 0.0]), (right, [0.0, -1.0, 0.0]), (down, [0.0, 0.0, -1.0])] {
            assert!((got - Point3::from(want)).norm() < 1e-12, "{got:?} vs {want:?}");
        }
    }
}
