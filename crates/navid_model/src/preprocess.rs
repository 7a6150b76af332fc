//! Camera frames → network input, exactly as `training/` prepares them: Pillow's bilinear resize
//! ([`navid_core::resize::resize_rgb`]), then /255 and the model's mean/std, channels first.

use candle_core::{Device, Tensor};

use crate::config::ImageNormalisation;
use crate::ModelError;

/// Resize packed RGB8 (`width` x `height`) to `out_w` x `out_h` with Pillow's bilinear filter.
pub fn resize_rgb(rgb: &[u8], width: usize, height: usize, out_w: usize, out_h: usize) -> Result<Vec<u8>, ModelError> {
    navid_core::resize::resize_rgb(rgb, width, height, out_w, out_h).map_err(|e| ModelError::Config(e.to_string()))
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
