//! Metric depth from a relative-disparity model (Depth Anything V2's relative models output
//! disparity up to an unknown scale and shift) using the ground plane: with the camera's known
//! mounting, every pixel whose ray meets the floor has a predicted metric depth z_g, and on the
//! floor the model's output should be disparity = a / z + b. The lower image region is fitted
//! robustly for (a, b) — iteratively reweighted least squares with Tukey's biweight, so obstacles
//! standing on the floor are outliers — and the whole image converts as z = a / (disparity - b).
//! When too little floor is visible the caller's fixed scale is used instead.

use nalgebra::Isometry3;

use crate::camera::PinholeCamera;

#[derive(Clone, Debug, PartialEq)]
pub struct GroundFitConfig {
    /// Rows below this fraction of the image height are candidates (0.6: the lowest 40 %).
    pub lower_region_start: f64,
    /// Floor points farther than this are not used (their depth is too uncertain).
    pub max_ground_depth_m: f64,
    /// Minimum share of candidate pixels that must end as inliers.
    pub min_inlier_share: f64,
    pub min_points: usize,
    /// Fallback: depth = fixed_scale / disparity.
    pub fixed_scale: f64,
    /// Use every n-th candidate pixel in each direction (speed).
    pub stride: usize,
    /// Weighted correlation of disparity with 1 / floor depth the inliers must reach (a wall
    /// across the lower image has constant disparity and no correlation).
    pub min_correlation: f64,
}

impl Default for GroundFitConfig {
    fn default() -> Self {
        GroundFitConfig {
            lower_region_start: 0.6,
            max_ground_depth_m: 6.0,
            min_inlier_share: 0.3,
            min_points: 50,
            fixed_scale: 1.0,
            stride: 2,
            min_correlation: 0.9,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScaleSource {
    GroundFit {
        inlier_share: f64,
        points: usize,
    },
    /// The fit failed (the reason is in the string of `fit_ground_scale`'s error).
    Fixed,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisparityScale {
    /// disparity = a / z + b
    pub a: f64,
    pub b: f64,
    pub source: ScaleSource,
}

impl DisparityScale {
    /// Metric depth of one disparity value (NaN where it maps behind the camera or is invalid).
    pub fn depth(&self, disparity: f32) -> f32 {
        let d = disparity as f64 - self.b;
        if disparity.is_finite() && d > 1e-9 {
            (self.a / d) as f32
        } else {
            f32::NAN
        }
    }
}

/// Predicted floor depth (optical z) of pixel (u, v) for a camera at `base_from_optical` above
/// the floor z = 0 of base_link; None when the ray does not go down to it.
pub fn ground_depth(cam: &PinholeCamera, base_from_optical: &Isometry3<f64>, u: f64, v: f64) -> Option<f64> {
    let ray = base_from_optical.rotation * cam.unproject(u, v, 1.0).coords; // per unit of depth
    let height = base_from_optical.translation.vector.z;
    (ray.z < -1e-9 && height > 0.0).then(|| -height / ray.z)
}

/// Weighted Pearson correlation of x and y.
fn weighted_correlation(points: &[(f64, f64)], weights: &[f64]) -> f64 {
    let sw: f64 = weights.iter().sum();
    if sw <= 0.0 {
        return 0.0;
    }
    let mx = points.iter().zip(weights).map(|(p, w)| w * p.0).sum::<f64>() / sw;
    let my = points.iter().zip(weights).map(|(p, w)| w * p.1).sum::<f64>() / sw;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (&(x, y), &w) in points.iter().zip(weights) {
        sxy += w * (x - mx) * (y - my);
        sxx += w * (x - mx) * (x - mx);
        syy += w * (y - my) * (y - my);
    }
    if sxx <= 0.0 || syy <= 0.0 {
        0.0
    } else {
        sxy / (sxx * syy).sqrt()
    }
}

/// Weighted least squares of y = a x + b.
fn weighted_line(points: &[(f64, f64)], weights: &[f64]) -> Option<(f64, f64)> {
    let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (&(x, y), &w) in points.iter().zip(weights) {
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        sxy += w * x * y;
    }
    let det = sw * sxx - sx * sx;
    (det.abs() > 1e-12 && sw > 0.0).then(|| {
        let a = (sw * sxy - sx * sy) / det;
        (a, (sy - a * sx) / sw)
    })
}

/// Fit (a, b) on the floor. Errors say why (the caller then falls back to the fixed scale).
pub fn fit_ground_scale(
    disparity: &[f32],
    cam: &PinholeCamera,
    base_from_optical: &Isometry3<f64>,
    config: &GroundFitConfig,
) -> Result<DisparityScale, String> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    if disparity.len() != w * h {
        return Err(format!("disparity has {} values; the camera is {w}x{h}", disparity.len()));
    }
    let first_row = ((h as f64) * config.lower_region_start).floor() as usize;
    let step = config.stride.max(1);
    let mut points = Vec::new();
    for v in (first_row..h).step_by(step) {
        for u in (0..w).step_by(step) {
            let d = disparity[v * w + u];
            if !(d.is_finite()) {
                continue;
            }
            if let Some(z) = ground_depth(cam, base_from_optical, u as f64, v as f64) {
                if z <= config.max_ground_depth_m {
                    points.push((1.0 / z, d as f64));
                }
            }
        }
    }
    if points.len() < config.min_points {
        return Err(format!("{} floor pixels in the lower image, need {}", points.len(), config.min_points));
    }
    let mut weights = vec![1.0; points.len()];
    let mut fit = weighted_line(&points, &weights).ok_or("degenerate floor (all at one distance)")?;
    let mut inliers = points.len();
    for _ in 0..10 {
        let residuals: Vec<f64> = points.iter().map(|&(x, y)| y - (fit.0 * x + fit.1)).collect();
        let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let mad = abs[abs.len() / 2].max(1e-6);
        let c = 4.685 * 1.4826 * mad; // Tukey's constant on a robust sigma
        inliers = 0;
        for (wt, r) in weights.iter_mut().zip(&residuals) {
            let u = r / c;
            *wt = if u.abs() < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
            inliers += usize::from(u.abs() < 1.0);
        }
        fit = weighted_line(&points, &weights).ok_or("the robust fit lost its floor")?;
    }
    let share = inliers as f64 / points.len() as f64;
    if share < config.min_inlier_share {
        return Err(format!("only {:.0} % of the lower image fits a floor", 100.0 * share));
    }
    if fit.0 <= 0.0 {
        return Err(format!("the floor fit has a non-positive scale {:.4}", fit.0));
    }
    let r = weighted_correlation(&points, &weights);
    if r < config.min_correlation {
        return Err(format!("the lower image does not vary like a floor (correlation {r:.2})"));
    }
    Ok(DisparityScale {
        a: fit.0,
        b: fit.1,
        source: ScaleSource::GroundFit { inlier_share: share, points: points.len() },
    })
}

/// The ground fit, or the fixed scale when it fails; with the failure's reason.
pub fn disparity_scale(
    disparity: &[f32],
    cam: &PinholeCamera,
    base_from_optical: &Isometry3<f64>,
    config: &GroundFitConfig,
) -> (DisparityScale, Option<String>) {
    match fit_ground_scale(disparity, cam, base_from_optical, config) {
        Ok(s) => (s, None),
        Err(why) => (DisparityScale { a: config.fixed_scale, b: 0.0, source: ScaleSource::Fixed }, Some(why)),
    }
}
