//! Test-time augmentation: the network sees the frame a few ways (mirrored, shifted), each
//! output is mapped back onto the frame, and the maps are combined per pixel. Their median is a
//! little more accurate than one pass; their disagreement is a per-pixel confidence, since where
//! a monocular network is unsure its answer moves with the view. Pixels whose views disagree
//! by more than `max_disagreement` (standard deviation over mean) become unknown, so the cost
//! map is built from the depth the network is sure of.

use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum TestTimeAugmentation {
    /// One pass, nothing masked.
    None,
    /// The frame and its mirror image (two passes).
    #[default]
    Flip,
    /// The frame and its mirror, each also shifted sideways by 8 network pixels (four passes).
    FlipShift,
}

impl TestTimeAugmentation {
    pub fn as_str(self) -> &'static str {
        match self {
            TestTimeAugmentation::None => "none",
            TestTimeAugmentation::Flip => "flip",
            TestTimeAugmentation::FlipShift => "flip_shift",
        }
    }

    /// The views the network sees.
    pub fn views(self) -> &'static [View] {
        const IDENTITY: View = View { mirror: false, shift: 0 };
        match self {
            TestTimeAugmentation::None => &[IDENTITY],
            TestTimeAugmentation::Flip => &[IDENTITY, View { mirror: true, shift: 0 }],
            TestTimeAugmentation::FlipShift => &[
                IDENTITY,
                View { mirror: true, shift: 0 },
                View { mirror: false, shift: SHIFT_PX },
                View { mirror: true, shift: -SHIFT_PX },
            ],
        }
    }
}

impl std::str::FromStr for TestTimeAugmentation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(TestTimeAugmentation::None),
            "flip" => Ok(TestTimeAugmentation::Flip),
            "flip_shift" => Ok(TestTimeAugmentation::FlipShift),
            other => Err(format!("unknown test-time augmentation '{other}' (none, flip or flip_shift)")),
        }
    }
}

/// Sideways shift of the shifted views, in network input pixels: half a stride-16 cell, so the
/// network's downsampling grid lands elsewhere on the scene.
pub const SHIFT_PX: i32 = 8;

/// How the estimator runs the network on a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augmentation {
    pub mode: TestTimeAugmentation,
    /// Pixels whose views' standard deviation over mean exceeds this become unknown (NaN);
    /// 0 or less masks nothing. Only with more than one view.
    pub max_disagreement: f32,
    /// For a model with an error output (`output.uncertainty`): pixels whose predicted relative
    /// error (the views' median) exceeds this become unknown; 0 or less masks nothing.
    pub max_predicted_error: f32,
}

impl Default for Augmentation {
    fn default() -> Self {
        // Measured on the bundled episode (README, Perception): with the bundled model, the
        // share of obstacle cells in free space falls by a third at this threshold while the
        // mapped area stays.
        Augmentation { mode: TestTimeAugmentation::Flip, max_disagreement: 0.015, max_predicted_error: 0.1 }
    }
}

impl Augmentation {
    /// `mode`'s views with `max_disagreement`, and no predicted-error mask.
    pub fn without_error_mask(mode: TestTimeAugmentation, max_disagreement: f32) -> Self {
        Augmentation { mode, max_disagreement, max_predicted_error: 0.0 }
    }
}

/// Pixels of `depth` whose predicted relative `error` exceeds `max_error` set to NaN (none when
/// `max_error` is not positive); returns how many were known before.
pub fn mask_predicted_error(depth: &mut [f32], error: &[f32], max_error: f32) -> usize {
    if max_error <= 0.0 {
        return 0;
    }
    let mut masked = 0;
    for (z, e) in depth.iter_mut().zip(error) {
        // A NaN error is no confidence at all.
        if z.is_finite() && (e.is_nan() || *e > max_error) {
            *z = f32::NAN;
            masked += 1;
        }
    }
    masked
}

/// One way of showing the frame to the network: mirrored left-right first, then the content
/// moved `shift` pixels to the right (edge columns repeated).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct View {
    pub mirror: bool,
    pub shift: i32,
}

impl View {
    /// The input column a view's column `x` shows (0..width).
    fn source_column(self, x: usize, width: usize) -> usize {
        let moved = (x as i64 - self.shift as i64).clamp(0, width as i64 - 1) as usize;
        if self.mirror {
            width - 1 - moved
        } else {
            moved
        }
    }

    /// The view of planar (NCHW, any number of planes) network input `data`, `width` columns.
    pub fn apply(self, data: &[f32], width: usize) -> Vec<f32> {
        if !self.mirror && self.shift == 0 {
            return data.to_vec();
        }
        let columns: Vec<usize> = (0..width).map(|x| self.source_column(x, width)).collect();
        let mut out = Vec::with_capacity(data.len());
        for row in data.chunks_exact(width) {
            out.extend(columns.iter().map(|&c| row[c]));
        }
        out
    }

    /// Where frame column `x` lies in this view's output (`scale`: output over input width),
    /// or None when the view does not show it (shifted off the edge).
    fn output_column(self, x: usize, width: usize, scale: f64) -> Option<usize> {
        let mirrored = if self.mirror { width as i64 - 1 - x as i64 } else { x as i64 };
        let column = mirrored + (self.shift as f64 * scale).round() as i64;
        (0..width as i64).contains(&column).then_some(column as usize)
    }
}

/// The views' outputs (each `width` x `height`, in its view's layout) combined on the frame:
/// per pixel the median of the views that show it, NaN where they disagree by more than
/// `max_disagreement`. `scale` maps input pixels to output pixels (output width / input width).
/// Returns the combined map and how many pixels disagreement masked.
pub fn combine(
    outputs: &[(View, Vec<f32>)],
    width: usize,
    height: usize,
    scale: f64,
    max_disagreement: f32,
) -> (Vec<f32>, usize) {
    if let [(view, only)] = outputs {
        if !view.mirror && view.shift == 0 {
            return (only.clone(), 0);
        }
    }
    let mut combined = vec![f32::NAN; width * height];
    let mut masked = 0;
    let mut values = Vec::with_capacity(outputs.len());
    for x in 0..width {
        let columns: Vec<Option<usize>> = outputs.iter().map(|(v, _)| v.output_column(x, width, scale)).collect();
        for y in 0..height {
            values.clear();
            for ((_, out), column) in outputs.iter().zip(&columns) {
                if let Some(c) = column {
                    let v = out[y * width + c];
                    if v.is_finite() {
                        values.push(v);
                    }
                }
            }
            if values.is_empty() {
                continue;
            }
            values.sort_by(f32::total_cmp);
            let n = values.len();
            let median = if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) };
            if n > 1 && max_disagreement > 0.0 {
                let mean = values.iter().sum::<f32>() / n as f32;
                let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n as f32;
                if mean.abs() < f32::EPSILON || var.sqrt() / mean.abs() > max_disagreement {
                    masked += 1;
                    continue;
                }
            }
            combined[y * width + x] = median;
        }
    }
    (combined, masked)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A "network" that reads the scene: output = input plane 0 (so every view agrees).
    fn scene_reader(view_input: &[f32]) -> Vec<f32> {
        view_input.to_vec()
    }

    fn ramp(width: usize, height: usize) -> Vec<f32> {
        (0..width * height).map(|i| 1.0 + (i % width) as f32 * 0.1 + (i / width) as f32 * 0.01).collect()
    }

    #[test]
    fn views_of_a_scene_reading_network_combine_back_to_the_scene() {
        let (w, h) = (20, 3);
        let frame = ramp(w, h);
        for mode in [TestTimeAugmentation::Flip, TestTimeAugmentation::FlipShift] {
            let outputs: Vec<(View, Vec<f32>)> =
                mode.views().iter().map(|v| (*v, scene_reader(&v.apply(&frame, w)))).collect();
            let (combined, masked) = combine(&outputs, w, h, 1.0, 0.001);
            assert_eq!(masked, 0, "{mode:?}");
            for (a, b) in combined.iter().zip(&frame) {
                assert!((a - b).abs() < 1e-6, "{mode:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn disagreeing_views_are_masked_and_agreeing_ones_kept() {
        // A "network" biased by where a pixel sits in its input: the mirror sees it elsewhere,
        // so the two answers differ on the left and right, and agree in the middle.
        let (w, h) = (11, 2);
        let frame = vec![2.0f32; w * h];
        let biased = |input: &[f32]| -> Vec<f32> {
            input.iter().enumerate().map(|(i, v)| v * (1.0 + 0.02 * ((i % w) as f32 - 5.0))).collect()
        };
        let outputs: Vec<(View, Vec<f32>)> =
            TestTimeAugmentation::Flip.views().iter().map(|v| (*v, biased(&v.apply(&frame, w)))).collect();
        let (combined, masked) = combine(&outputs, w, h, 1.0, 0.05);
        // |x - 5| * 0.02 over the mean 2.0 exceeds 0.05 at |x - 5| >= 3.
        assert_eq!(masked, 6 * h);
        assert!(combined[0].is_nan() && combined[w - 1].is_nan());
        assert!((combined[5] - 2.0).abs() < 1e-6 && (combined[4] - 2.0).abs() < 1e-6, "{combined:?}");
        // With no threshold every pixel is the views' median (here their mean).
        let (all, none_masked) = combine(&outputs, w, h, 1.0, 0.0);
        assert_eq!(none_masked, 0);
        assert!(all.iter().all(|v| (v - 2.0).abs() < 1e-5), "{all:?}");
    }

    #[test]
    fn shifted_views_leave_out_the_columns_they_do_not_show() {
        let view = View { mirror: false, shift: 8 };
        assert_eq!(view.output_column(0, 20, 1.0), Some(8));
        assert_eq!(view.output_column(12, 20, 1.0), None, "shifted off the right edge");
        assert_eq!(view.output_column(6, 20, 0.5), Some(10), "at half the output size the shift halves");
        let mirrored = View { mirror: true, shift: 0 };
        assert_eq!(mirrored.output_column(0, 20, 1.0), Some(19));
        // The input side: column 0 of the shifted view repeats the frame's edge.
        let data: Vec<f32> = (0..20).map(|x| x as f32).collect();
        let shown = view.apply(&data, 20);
        assert_eq!(&shown[..9], &[0.0; 9]);
        assert_eq!(shown[19], 11.0);
    }

    #[test]
    fn pixels_with_a_large_predicted_error_are_masked() {
        let mut depth = vec![1.0, 2.0, f32::NAN, 4.0, 5.0];
        let error = [0.01, 0.06, 0.5, f32::NAN, 0.05];
        assert_eq!(mask_predicted_error(&mut depth.clone(), &error, 0.0), 0, "0 turns the mask off");
        assert_eq!(mask_predicted_error(&mut depth, &error, 0.05), 2);
        assert_eq!(depth[0], 1.0);
        assert!(depth[1].is_nan() && depth[2].is_nan() && depth[3].is_nan());
        assert_eq!(depth[4], 5.0, "at the threshold is kept");
    }

    #[test]
    fn one_identity_view_is_passed_through() {
        let out = vec![1.0, f32::NAN, 3.0];
        let (combined, masked) = combine(&[(View { mirror: false, shift: 0 }, out.clone())], 3, 1, 1.0, 0.01);
        assert_eq!(masked, 0);
        assert!(combined[0] == 1.0 && combined[1].is_nan() && combined[2] == 3.0);
        assert_eq!("flip_shift".parse::<TestTimeAugmentation>(), Ok(TestTimeAugmentation::FlipShift));
        assert!("rotate".parse::<TestTimeAugmentation>().is_err());
    }
}
