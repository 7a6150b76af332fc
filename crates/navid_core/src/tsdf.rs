//! A truncated signed distance field in the odometry frame, fused over time, in a window that
//! follows the robot. Each depth frame is integrated by casting its pixel rays: voxels within the
//! truncation distance of the measured surface get the signed distance along the ray (positive in
//! front of the surface), weighted running averages; optionally, voxels on the way to the surface
//! are carved free. Depth values that are NaN, infinite, zero, negative or out of range are
//! skipped and counted.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::camera::PinholeCamera;
use crate::checks::{check, count_within, memory_within, within, FieldError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TsdfConfig {
    pub voxel_m: f64,
    pub truncation_m: f64,
    /// Cap of the per-voxel weight: how many frames the average remembers.
    pub max_weight: f32,
    /// The window spans ±this around the robot in x and y.
    pub half_extent_m: f64,
    /// Heights kept (odom z).
    pub z_min_m: f64,
    pub z_max_m: f64,
    pub min_range_m: f64,
    pub max_range_m: f64,
    /// Carve free space along every n-th integrated pixel row and column (0: no carving).
    pub carve_stride: usize,
    /// Integrate every n-th pixel row and column. 0 (auto): the largest stride whose neighbouring
    /// rays are still less than a voxel apart at `max_range_m`, so nothing the voxels could hold
    /// is lost: 1 at 160x120, 2 at 640x480 and 4 at 1280x720 with a 90° camera and the defaults.
    pub pixel_stride: usize,
    /// The window moves when the robot is this far from its centre.
    pub recenter_distance_m: f64,
    /// A measurement at range r counts min(1, (this / r)²) of a full one: depth error grows with
    /// range (quadratically for stereo, about so for monocular networks), so near views of a
    /// surface outvote far ones. 0: every measurement counts fully.
    pub weight_falloff_m: f64,
}

impl Default for TsdfConfig {
    fn default() -> Self {
        TsdfConfig {
            voxel_m: 0.05,
            truncation_m: 0.15,
            max_weight: 20.0,
            half_extent_m: 8.0,
            z_min_m: -0.3,
            z_max_m: 1.2,
            min_range_m: 0.1,
            max_range_m: 8.0,
            carve_stride: 3,
            pixel_stride: 0,
            recenter_distance_m: 1.0,
            weight_falloff_m: 0.0,
        }
    }
}

/// The most memory a TSDF window may take (its two f32 arrays): 2 GiB.
pub const MAX_WINDOW_BYTES: f64 = 2.0 * 1_073_741_824.0;
/// The most pixel or carve stride: beyond it a frame would integrate nothing.
pub const MAX_STRIDE: usize = 1024;

impl TsdfConfig {
    /// Every field in its range, and the window within [`MAX_WINDOW_BYTES`].
    pub fn validate(&self) -> Result<(), FieldError> {
        within("voxel_m", self.voxel_m, 0.005, 1.0, "m")?;
        within("truncation_m", self.truncation_m, self.voxel_m, 2.0, "m (at least one voxel)")?;
        within("max_weight", self.max_weight as f64, 1.0, 1e6, "")?;
        within("half_extent_m", self.half_extent_m, self.voxel_m, 100.0, "m")?;
        within("z_min_m", self.z_min_m, -10.0, 10.0, "m")?;
        within("z_max_m", self.z_max_m, self.z_min_m + self.voxel_m, 10.0, "m (above z_min_m)")?;
        within("max_range_m", self.max_range_m, self.voxel_m, 100.0, "m")?;
        check(
            self.min_range_m >= 0.0 && self.min_range_m < self.max_range_m,
            "min_range_m",
            self.min_range_m,
            "must be at least 0 m and below max_range_m",
        )?;
        count_within("carve_stride", self.carve_stride, 0, MAX_STRIDE)?;
        count_within("pixel_stride", self.pixel_stride, 0, MAX_STRIDE)?;
        within("recenter_distance_m", self.recenter_distance_m, 0.0, self.half_extent_m, "m (within the window)")?;
        within("weight_falloff_m", self.weight_falloff_m, 0.0, 100.0, "m")?;
        let (n_xy, n_z) = self.window_dims();
        memory_within("half_extent_m", self.half_extent_m, n_xy * n_xy * n_z, 8.0, MAX_WINDOW_BYTES)
    }

    /// (columns per side, voxels per column) of the window, before any check of their size.
    fn window_dims(&self) -> (f64, f64) {
        ((2.0 * self.half_extent_m / self.voxel_m).ceil(), ((self.z_max_m - self.z_min_m) / self.voxel_m).ceil())
    }
}

/// What one integration did with the frame's pixels (those on the pixel stride).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IntegrationStats {
    pub used: usize,
    /// NaN, infinite, zero or negative depth.
    pub invalid: usize,
    /// Finite but outside [min_range_m, max_range_m].
    pub out_of_range: usize,
}

#[derive(Clone, Debug)]
pub struct Tsdf {
    config: TsdfConfig,
    /// Global voxel index of the window's (0, 0) corner column.
    corner: [i64; 2],
    n_xy: usize,
    n_z: usize,
    sdf: Vec<f32>,
    weight: Vec<f32>,
    /// Frames integrated: rotates which pixels carve, so sparse carving covers every voxel.
    frames: u64,
}

impl Tsdf {
    /// An empty window centred on (x, y) of odom.
    pub fn new(config: TsdfConfig, center: [f64; 2]) -> Result<Tsdf, String> {
        config.validate().map_err(|e| e.to_string())?;
        // Validated: both are small whole numbers.
        let (n_xy, n_z) = config.window_dims();
        let (n_xy, n_z) = (n_xy as usize, n_z as usize);
        let corner = Self::corner_for(&config, n_xy, center);
        let len = n_xy * n_xy * n_z;
        Ok(Tsdf { config, corner, n_xy, n_z, sdf: vec![0.0; len], weight: vec![0.0; len], frames: 0 })
    }

    fn corner_for(config: &TsdfConfig, n_xy: usize, center: [f64; 2]) -> [i64; 2] {
        center.map(|c| (c / config.voxel_m).floor() as i64 - (n_xy / 2) as i64)
    }

    pub fn config(&self) -> &TsdfConfig {
        &self.config
    }

    /// (columns per side, voxels per column).
    pub fn dims(&self) -> (usize, usize) {
        (self.n_xy, self.n_z)
    }

    /// Odom (x, y) of the window centre.
    pub fn center(&self) -> [f64; 2] {
        self.corner.map(|c| (c + (self.n_xy / 2) as i64) as f64 * self.config.voxel_m)
    }

    /// Odom (x, y) of the outer corner of column (0, 0).
    pub fn origin(&self) -> [f64; 2] {
        self.corner.map(|c| c as f64 * self.config.voxel_m)
    }

    /// Moves the window (keeping what overlaps) when `robot` is far enough from its centre.
    /// Returns whether it moved.
    pub fn follow(&mut self, robot: [f64; 2]) -> bool {
        let c = self.center();
        if ((robot[0] - c[0]).powi(2) + (robot[1] - c[1]).powi(2)).sqrt() < self.config.recenter_distance_m {
            return false;
        }
        let corner = Self::corner_for(&self.config, self.n_xy, robot);
        let (n, nz) = (self.n_xy as i64, self.n_z);
        let mut sdf = vec![0.0; self.sdf.len()];
        let mut weight = vec![0.0; self.weight.len()];
        for j in 0..n {
            let oj = j + corner[1] - self.corner[1];
            if !(0..n).contains(&oj) {
                continue;
            }
            for i in 0..n {
                let oi = i + corner[0] - self.corner[0];
                if !(0..n).contains(&oi) {
                    continue;
                }
                let (dst, src) = (((j * n + i) as usize) * nz, ((oj * n + oi) as usize) * nz);
                sdf[dst..dst + nz].copy_from_slice(&self.sdf[src..src + nz]);
                weight[dst..dst + nz].copy_from_slice(&self.weight[src..src + nz]);
            }
        }
        self.corner = corner;
        self.sdf = sdf;
        self.weight = weight;
        true
    }

    fn index(&self, p: &Point3<f64>) -> Option<usize> {
        let v = self.config.voxel_m;
        let i = (p.x / v).floor() as i64 - self.corner[0];
        let j = (p.y / v).floor() as i64 - self.corner[1];
        let k = ((p.z - self.config.z_min_m) / v).floor() as i64;
        let n = self.n_xy as i64;
        ((0..n).contains(&i) && (0..n).contains(&j) && (0..self.n_z as i64).contains(&k))
            .then(|| ((j * n + i) as usize) * self.n_z + k as usize)
    }

    fn update(&mut self, idx: usize, sdf: f64, weight: f32) {
        let t = self.config.truncation_m;
        let s = sdf.clamp(-t, t) as f32;
        let w = self.weight[idx];
        self.sdf[idx] = (self.sdf[idx] * w + s * weight) / (w + weight);
        self.weight[idx] = (w + weight).min(self.config.max_weight);
    }

    /// Fuse one depth image (optical-axis metres, row-major `cam.width` x `cam.height`) seen
    /// from `odom_from_optical`.
    pub fn integrate(
        &mut self,
        depth: &[f32],
        cam: &PinholeCamera,
        odom_from_optical: &Isometry3<f64>,
    ) -> Result<IntegrationStats, String> {
        let (w, h) = (cam.width as usize, cam.height as usize);
        if depth.len() != w * h {
            return Err(format!("depth has {} values; the camera is {w}x{h}", depth.len()));
        }
        let cfg = self.config.clone();
        let origin = Point3::from(odom_from_optical.translation.vector);
        let mut stats = IntegrationStats::default();
        let step = self.pixel_stride(cam);
        // Every `carve_stride`-th pixel carves, from an offset that moves each frame: at a few
        // metres the carving rays of one frame are farther apart than a voxel, and a fixed grid
        // of them would leave the voxels in between (a departed obstacle) uncarved for good.
        let stride = cfg.carve_stride.max(1);
        let phase = self.frames as usize % (stride * stride);
        let (du, dv) = (phase % stride, phase / stride);
        let carving = |u: usize, v: usize| cfg.carve_stride > 0 && u % stride == du && v % stride == dv;
        self.frames += 1;
        for (iv, v) in (0..h).step_by(step).enumerate() {
            for (iu, u) in (0..w).step_by(step).enumerate() {
                let d = depth[v * w + u] as f64;
                if !(d.is_finite() && d > 0.0) {
                    stats.invalid += 1;
                    continue;
                }
                let p_opt = cam.unproject(u as f64, v as f64, d);
                let range = p_opt.coords.norm();
                if range < cfg.min_range_m || range > cfg.max_range_m {
                    stats.out_of_range += 1;
                    continue;
                }
                stats.used += 1;
                let weight = if cfg.weight_falloff_m > 0.0 {
                    (cfg.weight_falloff_m / range).powi(2).min(1.0) as f32
                } else {
                    1.0
                };
                let dir = odom_from_optical.rotation * (p_opt.coords / range);
                let mut s = -cfg.truncation_m;
                while s <= cfg.truncation_m + 1e-9 {
                    if let Some(idx) = self.index(&(origin + dir * (range + s))) {
                        self.update(idx, -s, weight);
                    }
                    s += cfg.voxel_m;
                }
                if carving(iu, iv) {
                    let mut t = cfg.min_range_m;
                    while t < range - cfg.truncation_m {
                        if let Some(idx) = self.index(&(origin + dir * t)) {
                            self.update(idx, cfg.truncation_m, weight);
                        }
                        t += cfg.voxel_m;
                    }
                }
            }
        }
        Ok(stats)
    }

    /// The pixel stride `integrate` uses for `cam` (see [`TsdfConfig::pixel_stride`]).
    pub fn pixel_stride(&self, cam: &PinholeCamera) -> usize {
        match self.config.pixel_stride {
            0 => {
                // Neighbouring rays at range r are r / f apart; keep that under one voxel.
                let focal = cam.fx.min(cam.fy);
                ((self.config.voxel_m * focal / self.config.max_range_m).floor() as usize).max(1)
            }
            n => n,
        }
    }

    /// The (sdf, weight) slices of window column (i, j), bottom voxel first.
    pub fn column_slices(&self, i: usize, j: usize) -> (&[f32], &[f32]) {
        let base = (j * self.n_xy + i) * self.n_z;
        (&self.sdf[base..base + self.n_z], &self.weight[base..base + self.n_z])
    }

    /// Signed distance and weight of the voxel holding an odom point (None outside the window).
    pub fn at(&self, p: [f64; 3]) -> Option<(f32, f32)> {
        self.index(&Point3::from(p)).map(|i| (self.sdf[i], self.weight[i]))
    }
}
