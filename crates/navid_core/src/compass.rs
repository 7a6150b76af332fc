//! A visual compass: how far the robot must turn to look the way a reference image (an image
//! goal's subgoal) looks, from the horizontal shift that best aligns the two views. A turn of
//! the camera shifts the whole image sideways by about `fx · tan(angle)`; sideways offsets shift
//! near structure more than far, so the estimate also leans toward the reference's position.
//! Route followers steer by such shifts (Zhang & Kleeman, "Robust appearance based visual route
//! following", 2009). The image-goal policy follows its subgoal image too weakly to correct a
//! heading that drifts off the route (see the README's image-goal evaluation); the compass
//! measures that heading error from the same two images.

use serde::{Deserialize, Serialize};

use crate::checks::{within, FieldError};

/// How the planner uses the compass (planner_node's `compass.*` parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompassConfig {
    /// Off: image goals reach the policy as images only.
    pub enabled: bool,
    /// The camera's horizontal field of view (deg); the planner's images are the camera's
    /// resized, so this fixes the pixels per radian.
    pub hfov_deg: f64,
    /// Shifts searched, each way (deg); a best match at the edge of the search is no estimate.
    pub max_shift_deg: f64,
    /// An estimate counts only when its match error is at most this share of the median error
    /// over all shifts searched (lower: a sharper match).
    pub max_match_ratio: f64,
    /// The point goal the compass gives: this far (m) along its bearing.
    pub distance_m: f64,
}

impl Default for CompassConfig {
    fn default() -> Self {
        CompassConfig { enabled: true, hfov_deg: 90.0, max_shift_deg: 22.0, max_match_ratio: 0.9, distance_m: 1.0 }
    }
}

impl CompassConfig {
    pub fn validate(&self) -> Result<(), FieldError> {
        within("hfov_deg", self.hfov_deg, 10.0, 170.0, "deg")?;
        within("max_shift_deg", self.max_shift_deg, 1.0, 80.0, "deg")?;
        within("max_match_ratio", self.max_match_ratio, 0.0, 1.0, "")?;
        within("distance_m", self.distance_m, 0.1, 10.0, "m")
    }

    /// The largest shift searched at an image `width` px wide.
    fn max_shift_px(&self, width: usize) -> usize {
        let px = focal_px(width, self.hfov_deg) * self.max_shift_deg.to_radians().tan();
        (px.round() as usize).clamp(1, width.saturating_sub(1) / 2)
    }
}

/// One compass reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassEstimate {
    /// The turn (rad, + left) after which the current view would look the way the reference
    /// does.
    pub yaw_rad: f64,
    /// The best shift's mean absolute difference over the median over all shifts searched.
    pub match_ratio: f64,
}

impl CompassEstimate {
    /// Whether the estimate is sharp enough to use under `config`.
    pub fn usable(&self, config: &CompassConfig) -> bool {
        self.yaw_rad.is_finite() && self.match_ratio <= config.max_match_ratio
    }
}

/// Pixels per unit of `tan(angle)` across an image `width` px wide with that field of view.
fn focal_px(width: usize, hfov_deg: f64) -> f64 {
    0.5 * width as f64 / (0.5 * hfov_deg.to_radians()).tan()
}

/// Grey levels of packed RGB8, normalised to zero mean and unit spread (so exposure and
/// contrast do not decide the match); None for a flat image, which has no shift to find.
fn normalised_grey(rgb: &[u8]) -> Option<Vec<f32>> {
    let grey: Vec<f32> =
        rgb.chunks_exact(3).map(|p| (f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2])) / 3.0).collect();
    let n = grey.len() as f32;
    let mean = grey.iter().sum::<f32>() / n;
    let spread = (grey.iter().map(|g| (g - mean).powi(2)).sum::<f32>() / n).sqrt();
    (spread > 1.0).then(|| grey.iter().map(|g| (g - mean) / spread).collect())
}

/// The compass reading of `current` against `reference`, both packed RGB8 of `width` x
/// `height`. None when the sizes disagree, either image is flat, or the best shift lies at the
/// edge of the search (the turn is larger than the search).
pub fn relative_yaw(
    current: &[u8],
    reference: &[u8],
    width: usize,
    height: usize,
    config: &CompassConfig,
) -> Option<CompassEstimate> {
    if width < 3 || height == 0 || current.len() != width * height * 3 || reference.len() != current.len() {
        return None;
    }
    let (cur, refr) = (normalised_grey(current)?, normalised_grey(reference)?);
    let max_shift = config.max_shift_px(width) as isize;
    // errors[k]: mean |cur(x + s) − ref(x)| over the overlap, s = k − max_shift.
    let errors: Vec<f64> = (-max_shift..=max_shift)
        .map(|s| {
            let (lo, hi) = ((-s).max(0) as usize, (width as isize - s.max(0)) as usize);
            let mut sum = 0.0f64;
            for y in 0..height {
                let row = y * width;
                for x in lo..hi {
                    sum += f64::from((cur[row + (x as isize + s) as usize] - refr[row + x]).abs());
                }
            }
            sum / ((hi - lo) * height) as f64
        })
        .collect();
    let best = errors.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|(k, _)| k)?;
    if best == 0 || best == errors.len() - 1 {
        return None;
    }
    // Sub-pixel: the vertex of the parabola through the best error and its neighbours.
    let (a, b, c) = (errors[best - 1], errors[best], errors[best + 1]);
    let curvature = a - 2.0 * b + c;
    let offset = if curvature > 0.0 { 0.5 * (a - c) / curvature } else { 0.0 };
    let shift = best as f64 - max_shift as f64 + offset;
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let match_ratio = if median > 0.0 { b / median } else { 1.0 };
    // Content the reference shows at column x appears at x + shift now: a view turned left of
    // the reference's moves it right (shift > 0), and the turn back is to the right (< 0).
    let yaw_rad = -(shift / focal_px(width, config.hfov_deg)).atan();
    Some(CompassEstimate { yaw_rad, match_ratio })
}

/// The point goal (base_link, m) a compass reading gives: `distance_m` along its bearing.
pub fn compass_point(estimate: &CompassEstimate, config: &CompassConfig) -> [f64; 2] {
    [config.distance_m * estimate.yaw_rad.cos(), config.distance_m * estimate.yaw_rad.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 96;
    const H: usize = 32;

    /// A scene as seen from yaw 0 (columns are bearings), rendered for a camera turned by
    /// `yaw` (+ left): a pinhole camera of 90° across `W` px, each column looking at bearing
    /// `yaw − atan((x − centre) / f)`.
    fn render(yaw: f64) -> Vec<u8> {
        let f = focal_px(W, 90.0);
        let mut out = Vec::with_capacity(W * H * 3);
        for y in 0..H {
            for x in 0..W {
                let bearing = yaw - ((x as f64 + 0.5 - 0.5 * W as f64) / f).atan();
                let v = 128.0 + 60.0 * (7.0 * bearing).sin() + 40.0 * (17.0 * bearing + 0.3 * y as f64).cos();
                let g = v.clamp(0.0, 255.0) as u8;
                out.extend_from_slice(&[g, g, g]);
            }
        }
        out
    }

    #[test]
    fn a_turned_view_reads_the_turn_back_to_the_reference() {
        let config = CompassConfig::default();
        let reference = render(0.0);
        for turn in [-0.3f64, -0.1, 0.0, 0.05, 0.2, 0.3] {
            // The robot looks `turn` left of the reference, so it must turn right by as much.
            let current = render(turn);
            let estimate = relative_yaw(&current, &reference, W, H, &config).expect("an estimate");
            // A pinhole's edges move more than its centre in a turn: the reading is exact at the
            // centre and up to about 10 % long for large turns.
            assert!(
                (estimate.yaw_rad + turn).abs() <= 0.01 + 0.12 * turn.abs(),
                "turned {turn}: read {}",
                estimate.yaw_rad
            );
            assert!(estimate.usable(&config), "turned {turn}: ratio {}", estimate.match_ratio);
        }
    }

    #[test]
    fn no_estimate_beyond_the_search_for_flat_images_or_mismatched_sizes() {
        let config = CompassConfig { max_shift_deg: 10.0, ..CompassConfig::default() };
        let reference = render(0.0);
        assert_eq!(relative_yaw(&render(0.6), &reference, W, H, &config), None);
        let flat = vec![90u8; W * H * 3];
        assert_eq!(relative_yaw(&flat, &reference, W, H, &config), None);
        assert_eq!(relative_yaw(&reference[3..], &reference, W, H, &config), None);
    }

    #[test]
    fn the_point_lies_along_the_bearing() {
        let config = CompassConfig { distance_m: 2.0, ..CompassConfig::default() };
        let p = compass_point(&CompassEstimate { yaw_rad: std::f64::consts::FRAC_PI_2, match_ratio: 0.1 }, &config);
        assert!(p[0].abs() < 1e-9 && (p[1] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn config_ranges_are_checked_by_name() {
        assert!(CompassConfig::default().validate().is_ok());
        let bad = CompassConfig { hfov_deg: f64::NAN, ..CompassConfig::default() };
        assert_eq!(bad.validate().map_err(|e| e.field), Err("hfov_deg".to_string()));
    }
}
