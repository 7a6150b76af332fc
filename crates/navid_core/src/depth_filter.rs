//! Depth clean-up before fusion. Monocular networks (and stereo or ToF sensors) blend depth
//! across object edges, putting "flying pixels" in the free space between a near surface and the
//! background; fused into a map they become phantom obstacles. A pixel whose depth differs from a
//! neighbour's by more than `max_relative_jump` of its own is marked unknown (NaN).

/// Mark edge pixels of `depth` (row-major `width` x `height`) unknown; returns how many.
pub fn remove_flying_pixels(depth: &mut [f32], width: usize, height: usize, max_relative_jump: f32) -> usize {
    if depth.len() != width * height || max_relative_jump <= 0.0 {
        return 0;
    }
    let source = depth.to_vec();
    let mut removed = 0;
    for y in 0..height {
        for x in 0..width {
            let z = source[y * width + x];
            if !z.is_finite() {
                continue;
            }
            let limit = max_relative_jump * z;
            let jumps = (y.saturating_sub(1)..(y + 2).min(height)).any(|ny| {
                (x.saturating_sub(1)..(x + 2).min(width)).any(|nx| {
                    let n = source[ny * width + nx];
                    n.is_finite() && (n - z).abs() > limit
                })
            });
            if jumps {
                depth[y * width + x] = f32::NAN;
                removed += 1;
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_loses_its_edge_pixels_and_flat_or_sloped_parts_stay() {
        // Left half at 1 m, right half at 3 m; a gentle slope would stay.
        let (w, h) = (8, 3);
        let mut d: Vec<f32> = (0..w * h).map(|i| if i % w < 4 { 1.0 } else { 3.0 }).collect();
        let removed = remove_flying_pixels(&mut d, w, h, 0.05);
        assert_eq!(removed, 2 * h, "the two columns at the step");
        assert!(d[3].is_nan() && d[4].is_nan() && d[2] == 1.0 && d[5] == 3.0);
        let mut slope: Vec<f32> = (0..w * h).map(|i| 2.0 + 0.01 * (i % w) as f32).collect();
        assert_eq!(remove_flying_pixels(&mut slope, w, h, 0.05), 0);
        assert_eq!(remove_flying_pixels(&mut slope, w, h, 0.0), 0, "0 turns the filter off");
    }
}
