//! Shared by the backend tests: the fixture's input formula and reference output.

use std::path::PathBuf;

use navid_depth::{DepthEstimator, RuntimeOptions};

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The formula of fixtures/generate_depth_fixture.py.
pub fn formula_image(width: u32, height: u32) -> Vec<u8> {
    let mut rgb = Vec::with_capacity((width * height * 3) as usize);
    for y in 0..height {
        for x in 0..width {
            rgb.push(((x * 7 + y * 3) % 256) as u8);
            rgb.push(((x * 2 + y * 5 + 40) % 256) as u8);
            rgb.push((((x / 8 + y / 8) % 2) * 160 + 40) as u8);
        }
    }
    rgb
}

/// ONNX Runtime's (Python) output for the formula image.
pub fn reference() -> Vec<f32> {
    let bytes = std::fs::read(repo_root().join("crates/navid_depth/tests/fixtures/bundled_depth_onnxruntime.f32"))
        .expect("fixture (generate_depth_fixture.py)");
    bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

/// Run the bundled model on the formula image and compare with the reference.
pub fn check_backend_matches_reference(runtime: RuntimeOptions) {
    let mut model = DepthEstimator::load(&repo_root().join("models/navid_depth"), &runtime).unwrap();
    let rgb = formula_image(160, 120);
    let out = model.predict(&rgb, 160, 120).unwrap();
    let reference = reference();
    assert_eq!(out.len(), reference.len());
    let max = out.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    eprintln!("{}: max difference from ONNX Runtime (Python) {max:.2e} m", model.runtime());
    assert!(max < 1e-3, "{}: differs by {max} m", model.runtime());
    // The same input twice gives the same output (no state between frames).
    assert_eq!(model.predict(&rgb, 160, 120).unwrap(), out);
}

/// The committed Depth-Anything-V2-shaped fixture (tools/make_dav2_onnx.py --encoder reduced
/// --camera 160x120 --size 70 --reference): the real architecture, narrow and shallow, random
/// weights. Its input is sized by Depth Anything's rule (short side at least 70, multiples of
/// 14: 98x70 for a 160x120 camera), normalised with ImageNet's mean and std, and its output,
/// resized back to the camera, equals PyTorch's on the formula image.
pub fn check_dav2_reduced_matches_pytorch(runtime: RuntimeOptions) {
    let dir = repo_root().join("crates/navid_depth/tests/fixtures/dav2_reduced");
    let mut model = DepthEstimator::load(&dir, &runtime).unwrap();
    let rgb = formula_image(160, 120);
    let (iw, ih, input) = model.prepare(&rgb, 160, 120).unwrap();
    assert_eq!((iw, ih), (98, 70));
    assert_eq!(input.len(), 3 * 98 * 70);
    let out = model.predict(&rgb, 160, 120).unwrap();
    let bytes = std::fs::read(dir.join("reference_disparity.f32")).unwrap();
    let reference: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    assert_eq!(out.len(), reference.len());
    let peak = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
    let max = out.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
    eprintln!("{}: Depth Anything V2 (reduced) differs from PyTorch by {max:.2e} (peak {peak:.2e})", model.runtime());
    assert!(peak > 0.0, "a fixture whose output is all zero tests nothing");
    assert!(max <= 1e-3 * peak.max(1e-3), "{}: differs by {max} (peak {peak})", model.runtime());
}
