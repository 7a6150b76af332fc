//! Camera frames → network input, exactly as `training/` prepares them: PIL's antialiased
//! bilinear resize of 8-bit RGB (a triangle filter widened by the scale factor, 22-bit fixed-point
//! coefficients, horizontal pass rounded to 8 bits, then vertical — bit-exact with Pillow), then
//! /255 and the model's mean/std, channels first.

use candle_core::{Device, Tensor};

use crate::config::ImageNormalisation;
use crate::ModelError;

const PRECISION_BITS: u32 = 22;

/// Per output pixel: the first input index and the normalised weights of the inputs from there.
fn filter_taps(input: usize, output: usize) -> Vec<(usize, Vec<f64>)> {
    let scale = input as f64 / output as f64;
    let filter_scale = scale.max(1.0);
    let support = filter_scale; // the triangle's support is 1 input pixel, widened when shrinking
    (0..output)
        .map(|x| {
            let center = (x as f64 + 0.5) * scale;
            let lo = ((center - support + 0.5).floor().max(0.0)) as usize;
            let hi = ((center + support + 0.5).floor() as usize).min(input);
            let mut w: Vec<f64> = (lo..hi)
                .map(|i| {
                    let d = ((i as f64 - center + 0.5) / filter_scale).abs();
                    (1.0 - d).max(0.0)
                })
                .collect();
            let sum: f64 = w.iter().sum();
            if sum > 0.0 {
                w.iter_mut().for_each(|v| *v /= sum);
            }
            (lo, w)
        })
        .collect()
}

/// Pillow's fixed-point coefficients: each weight times 2^22, rounded half away from zero.
fn fixed_point(taps: Vec<(usize, Vec<f64>)>) -> Vec<(usize, Vec<i64>)> {
    let one = (1i64 << PRECISION_BITS) as f64;
    taps.into_iter()
        .map(|(lo, w)| {
            (lo, w.iter().map(|k| if *k < 0.0 { (k * one - 0.5) as i64 } else { (k * one + 0.5) as i64 }).collect())
        })
        .collect()
}

/// Σ k·v with Pillow's rounding, clipped to 8 bits.
fn convolve(weights: &[i64], values: impl Iterator<Item = u8>) -> u8 {
    let acc = weights.iter().zip(values).fold(1i64 << (PRECISION_BITS - 1), |s, (k, v)| s + k * v as i64);
    (acc >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Resize packed RGB8 (`width` x `height`) to `out_w` x `out_h`.
pub fn resize_rgb(rgb: &[u8], width: usize, height: usize, out_w: usize, out_h: usize) -> Result<Vec<u8>, ModelError> {
    if rgb.len() != width * height * 3 || width == 0 || height == 0 || out_w == 0 || out_h == 0 {
        return Err(ModelError::Config(format!(
            "image of {} bytes is not {width}x{height} RGB8 (or a size is zero)",
            rgb.len()
        )));
    }
    let (tx, ty) = (fixed_point(filter_taps(width, out_w)), fixed_point(filter_taps(height, out_h)));
    let mut horizontal = rgb.to_vec();
    if out_w != width {
        horizontal = vec![0u8; out_w * height * 3];
        for y in 0..height {
            for (x, (lo, w)) in tx.iter().enumerate() {
                for c in 0..3 {
                    let values = (0..w.len()).map(|k| rgb[(y * width + lo + k) * 3 + c]);
                    horizontal[(y * out_w + x) * 3 + c] = convolve(w, values);
                }
            }
        }
    }
    if out_h == height {
        return Ok(horizontal);
    }
    let mut out = vec![0u8; out_w * out_h * 3];
    for (y, (lo, w)) in ty.iter().enumerate() {
        for x in 0..out_w {
            for c in 0..3 {
                let values = (0..w.len()).map(|k| horizontal[((lo + k) * out_w + x) * 3 + c]);
                out[(y * out_w + x) * 3 + c] = convolve(w, values);
            }
        }
    }
    Ok(out)
}

/// Frames already at the model's size (packed RGB8, `size` = (width, height)) → (1, 3k, H, W),
/// frames stacked on channels in the order given, normalised.
pub fn frames_to_tensor(
    frames: &[&[u8]],
    size: [usize; 2],
    norm: &ImageNormalisation,
    device: &Device,
) -> Result<Tensor, ModelError> {
    let [w, h] = size;
    let mut data = Vec::with_capacity(frames.len() * 3 * w * h);
    for frame in frames {
        if frame.len() != w * h * 3 {
            return Err(ModelError::Config(format!("frame of {} bytes is not {w}x{h} RGB8", frame.len())));
        }
        for c in 0..3 {
            let (m, s) = (norm.mean[c], norm.std[c]);
            data.extend(frame.chunks_exact(3).map(|p| (p[c] as f32 / 255.0 - m) / s));
        }
    }
    Ok(Tensor::from_vec(data, (1, 3 * frames.len(), h, w), device)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_sum_to_one_and_stay_inside() {
        for (i, o) in [(160, 96), (120, 96), (96, 96), (50, 96), (640, 96)] {
            for (lo, w) in filter_taps(i, o) {
                assert!(lo + w.len() <= i);
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn same_size_is_identity_and_bad_sizes_are_errors() {
        let img: Vec<u8> = (0..5 * 4 * 3).map(|i| (i * 7 % 256) as u8).collect();
        assert_eq!(resize_rgb(&img, 5, 4, 5, 4).unwrap(), img);
        assert!(resize_rgb(&img, 5, 5, 2, 2).is_err());
    }
}
