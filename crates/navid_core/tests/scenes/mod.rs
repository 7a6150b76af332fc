//! Analytic scenes for perception tests: axis-aligned boxes and a floor, rendered to exact depth
//! images for a level camera at a planar pose.
#![allow(dead_code)]

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use navid_core::camera::{body_from_optical, planar};
use navid_core::PinholeCamera;

pub const CAMERA_HEIGHT_M: f64 = 0.5;

pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

pub fn camera() -> PinholeCamera {
    // 160x120, 90 degrees horizontal, as the simulator's default camera.
    PinholeCamera::new(80.0, 80.0, 79.5, 59.5, 160, 120).unwrap()
}

/// odom_from_optical for a camera CAMERA_HEIGHT_M above a robot at (x, y, yaw).
pub fn camera_pose(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
    planar(x, y, yaw)
        * Isometry3::from_parts(Translation3::new(0.0, 0.0, CAMERA_HEIGHT_M), Default::default())
        * body_from_optical()
}

fn hit_box(o: &Point3<f64>, d: &Vector3<f64>, b: &Aabb) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if d[a].abs() < 1e-12 {
            if o[a] < b.min[a] || o[a] > b.max[a] {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((b.min[a] - o[a]) / d[a], (b.max[a] - o[a]) / d[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

/// Depth (optical z, metres; +inf where nothing is hit) of boxes and, optionally, the floor z = 0.
pub fn render(cam: &PinholeCamera, pose: &Isometry3<f64>, boxes: &[Aabb], floor: bool) -> Vec<f32> {
    let origin = Point3::from(pose.translation.vector);
    let mut out = Vec::with_capacity((cam.width * cam.height) as usize);
    for v in 0..cam.height {
        for u in 0..cam.width {
            let p = cam.unproject(u as f64, v as f64, 1.0); // optical z = 1
            let d = pose.rotation * p.coords; // per unit of depth
            let mut t = f64::INFINITY;
            for b in boxes {
                if let Some(tb) = hit_box(&origin, &d, b) {
                    t = t.min(tb);
                }
            }
            if floor && d.z < -1e-9 {
                t = t.min(-origin.z / d.z);
            }
            out.push(t as f32); // t is the optical depth, since d has optical z = 1
        }
    }
    out
}
