//! The simulated pinhole camera: intrinsics, mounting on the robot and image effects.

use navid_core::PinholeCamera;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    pub width: u32,
    pub height: u32,
    /// Horizontal field of view; square pixels, so the vertical one follows from the size.
    pub hfov_deg: f32,
    /// Optical centre above the ground.
    pub height_m: f32,
    /// Forward offset of the optical centre from base_link.
    pub forward_m: f32,
    /// Tilt about base_link's y axis (REP-103: positive looks down).
    pub pitch_deg: f32,
    /// Standard deviation of per-pixel noise, in 0..255 grey levels.
    pub noise_std: f32,
    /// 3x3 blur weight, 0 (sharp) .. 1 (box blur).
    pub blur: f32,
    /// Relative spread of per-frame exposure.
    pub exposure_jitter: f32,
    /// Rays stop here; farther surfaces read as sky / +inf depth.
    pub max_range_m: f32,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: 160,
            height: 120,
            hfov_deg: 90.0,
            height_m: 0.5,
            forward_m: 0.1,
            pitch_deg: 0.0,
            noise_std: 0.0,
            blur: 0.0,
            exposure_jitter: 0.0,
            max_range_m: 60.0,
        }
    }
}

/// Image width and height in pixels.
pub const SIZE_PX: std::ops::RangeInclusive<u32> = 8..=4096;
pub const HFOV_DEG: std::ops::RangeInclusive<f32> = 10.0..=150.0;
/// Height of the optical centre above the ground (metres).
pub const HEIGHT_M: std::ops::RangeInclusive<f32> = 0.05..=10.0;
/// Pixel noise standard deviation (0–255 levels).
pub const NOISE_STD: std::ops::RangeInclusive<f32> = 0.0..=64.0;
pub const BLUR: std::ops::RangeInclusive<f32> = 0.0..=1.0;
pub const EXPOSURE_JITTER: std::ops::RangeInclusive<f32> = 0.0..=0.9;

impl CameraConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !SIZE_PX.contains(&self.width) || !SIZE_PX.contains(&self.height) {
            return Err(format!("image size {}x{} must be within 8..4096", self.width, self.height));
        }
        if !HFOV_DEG.contains(&self.hfov_deg) {
            return Err(format!("hfov_deg {} must be within 10..150", self.hfov_deg));
        }
        if !HEIGHT_M.contains(&self.height_m) {
            return Err(format!("height_m {} must be within 0.05..10", self.height_m));
        }
        let vfov = self.vfov_deg();
        if self.pitch_deg.abs() + vfov * 0.5 >= 85.0 {
            return Err(format!(
                "pitch_deg {} with a vertical field of view of {vfov:.1} deg would look straight up or down",
                self.pitch_deg
            ));
        }
        if !(NOISE_STD.contains(&self.noise_std) && BLUR.contains(&self.blur)) {
            return Err("noise_std must be within 0..64 and blur within 0..1".into());
        }
        if !(EXPOSURE_JITTER.contains(&self.exposure_jitter) && self.max_range_m > 1.0 && self.max_range_m.is_finite())
        {
            return Err("exposure_jitter must be within 0..0.9 and max_range_m above 1".into());
        }
        Ok(())
    }

    /// Pinhole intrinsics in the ROS / OpenCV convention: pixel (u, v) has its centre at integer
    /// coordinates, so a symmetric image has cx = (width - 1) / 2.
    pub fn intrinsics(&self) -> PinholeCamera {
        let f = (self.width as f64 * 0.5) / (self.hfov_deg as f64 * 0.5).to_radians().tan();
        PinholeCamera {
            fx: f,
            fy: f,
            cx: (self.width as f64 - 1.0) * 0.5,
            cy: (self.height as f64 - 1.0) * 0.5,
            width: self.width,
            height: self.height,
        }
    }

    pub fn vfov_deg(&self) -> f32 {
        let i = self.intrinsics();
        (2.0 * ((self.height as f64 * 0.5) / i.fy).atan()).to_degrees() as f32
    }
}

/// sensor_msgs/CameraInfo for a pinhole camera (no distortion).
pub fn camera_info(cam: &PinholeCamera, header: navid_msgs::std_msgs::Header) -> navid_msgs::sensor_msgs::CameraInfo {
    navid_msgs::sensor_msgs::CameraInfo {
        header,
        height: cam.height,
        width: cam.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [cam.fx, 0.0, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..Default::default()
    }
}
