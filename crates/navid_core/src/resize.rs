//! Image resizing shared by the networks' input paths and the depth node: Pillow's antialiased
//! bilinear resize of 8-bit RGB (a triangle filter widened by the scale factor, 22-bit fixed-point
//! coefficients, horizontal pass rounded to 8 bits, then vertical — bit-exact with Pillow, which
//! `training/` uses), and a float bilinear resize with half-pixel centres (PyTorch's
//! `interpolate(mode="bilinear", align_corners=False)`) for network outputs.

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("image of {values} values is not {width}x{height}x{channels} (or a size is zero)")]
pub struct ResizeError {
    pub values: usize,
    pub width: usize,
    pub height: usize,
    pub channels: usize,
}

fn check(
    values: usize,
    channels: usize,
    width: usize,
    height: usize,
    out_w: usize,
    out_h: usize,
) -> Result<(), ResizeError> {
    if values != width * height * channels || width == 0 || height == 0 || out_w == 0 || out_h == 0 {
        return Err(ResizeError { values, width, height, channels });
    }
    Ok(())
}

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
pub fn resize_rgb(rgb: &[u8], width: usize, height: usize, out_w: usize, out_h: usize) -> Result<Vec<u8>, ResizeError> {
    check(rgb.len(), 3, width, height, out_w, out_h)?;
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

/// Resize a single-channel float image with half-pixel centres and edge clamping (no
/// antialiasing: for upsampling network outputs). A non-finite input stays local: it only
/// reaches the output pixels that interpolate from it.
pub fn resize_f32_bilinear(
    values: &[f32],
    width: usize,
    height: usize,
    out_w: usize,
    out_h: usize,
) -> Result<Vec<f32>, ResizeError> {
    check(values.len(), 1, width, height, out_w, out_h)?;
    if (width, height) == (out_w, out_h) {
        return Ok(values.to_vec());
    }
    let axis = |input: usize, output: usize| -> Vec<(usize, usize, f32)> {
        let scale = input as f64 / output as f64;
        (0..output)
            .map(|x| {
                let c = ((x as f64 + 0.5) * scale - 0.5).max(0.0);
                let lo = (c.floor() as usize).min(input - 1);
                let hi = (lo + 1).min(input - 1);
                (lo, hi, (c - lo as f64) as f32)
            })
            .collect()
    };
    let (xs, ys) = (axis(width, out_w), axis(height, out_h));
    let mut out = Vec::with_capacity(out_w * out_h);
    for &(y0, y1, fy) in &ys {
        for &(x0, x1, fx) in &xs {
            let at = |x: usize, y: usize| values[y * width + x];
            let top = if fx == 0.0 { at(x0, y0) } else { at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx };
            let bottom = if fx == 0.0 { at(x0, y1) } else { at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx };
            out.push(if fy == 0.0 { top } else { top * (1.0 - fy) + bottom * fy });
        }
    }
    Ok(out)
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

    #[test]
    fn float_resize_matches_half_pixel_bilinear() {
        // 2x1 → 4x1: centres at -0.25, 0.25, 0.75, 1.25 of the input → clamp, 0.25, 0.75, clamp.
        let out = resize_f32_bilinear(&[0.0, 4.0], 2, 1, 4, 1).unwrap();
        assert_eq!(out, vec![0.0, 1.0, 3.0, 4.0]);
        let same = resize_f32_bilinear(&[1.0, f32::NAN, 3.0], 3, 1, 3, 1).unwrap();
        assert!(same[1].is_nan() && same[0] == 1.0);
        // A NaN reaches only its neighbours.
        let up = resize_f32_bilinear(&[1.0, 1.0, 1.0, f32::NAN], 4, 1, 8, 1).unwrap();
        assert!(up[..5].iter().all(|v| *v == 1.0), "{up:?}");
        assert!(resize_f32_bilinear(&[1.0; 3], 2, 2, 4, 4).is_err());
    }
}
