//! The bundled depth model through tract (the default backend) equals ONNX Runtime's output.
//! One backend per process, so each backend has its own test binary.

mod common;

use navid_depth::{Backend, DepthEstimator, RuntimeOptions};

/// Every test here asks for tract explicitly: the first load fixes the process's backend.
fn tract() -> RuntimeOptions {
    RuntimeOptions { backend: Backend::Tract, ..Default::default() }
}

#[test]
fn tract_matches_onnxruntime_on_the_bundled_model() {
    common::check_backend_matches_reference(tract());
}

#[test]
fn the_depth_anything_v2_architecture_runs_with_its_preprocessing() {
    common::check_dav2_reduced_matches_pytorch(tract());
}

#[test]
fn a_second_backend_in_the_same_process_is_refused() {
    common::check_backend_matches_reference(tract());
    let other = RuntimeOptions { backend: Backend::Onnxruntime, ..Default::default() };
    let err = DepthEstimator::load(&common::repo_root().join("models/navid_depth"), &other).err().unwrap();
    assert!(err.to_string().contains("one backend"), "{err}");
    // `auto` takes whatever this process already runs.
    let auto = RuntimeOptions { backend: Backend::Auto, ..Default::default() };
    let model = DepthEstimator::load(&common::repo_root().join("models/navid_depth"), &auto).unwrap();
    assert!(model.runtime().starts_with("tract"), "{}", model.runtime());
}

#[test]
fn missing_and_broken_models_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let err = DepthEstimator::load(dir.path(), &tract()).err().unwrap();
    assert!(err.to_string().contains("depth_model.yaml"), "{err}");
    let src = common::repo_root().join("models/navid_depth/depth_model.yaml");
    std::fs::copy(&src, dir.path().join("depth_model.yaml")).unwrap();
    let err = DepthEstimator::load(dir.path(), &tract()).err().unwrap();
    assert!(err.to_string().contains("model.onnx"), "{err}");
    std::fs::write(dir.path().join("model.onnx"), b"not a protobuf").unwrap();
    let err = DepthEstimator::load(dir.path(), &tract()).err().unwrap();
    assert!(err.to_string().contains("model.onnx"), "{err}");
    // A wrong input name in the config names what the graph has.
    let yaml = std::fs::read_to_string(&src).unwrap().replace("name: image", "name: rgb");
    std::fs::write(dir.path().join("depth_model.yaml"), yaml).unwrap();
    std::fs::copy(common::repo_root().join("models/navid_depth/model.onnx"), dir.path().join("model.onnx")).unwrap();
    let err = DepthEstimator::load(dir.path(), &tract()).err().unwrap();
    assert!(err.to_string().contains("'rgb'") && err.to_string().contains("image"), "{err}");
}

/// A relative-disparity model (fixtures/make_relative_floor_model.py: disparity 2 / z + 0.1 of a
/// floor and a wall 3 m ahead, seen by a level camera 0.5 m up) becomes metric depth through the
/// floor fit when the mounting is known, and falls back to the fixed scale, saying why, when not.
#[test]
fn relative_disparity_models_get_metric_scale_from_the_floor() {
    use nalgebra::{Isometry3, Translation3};
    use navid_core::camera::body_from_optical;
    use navid_core::depth_scale::GroundFitConfig;
    use navid_core::PinholeCamera;
    use navid_depth::estimator::Mounting;
    use navid_depth::ScaleReport;

    let dir = common::repo_root().join("crates/navid_depth/tests/fixtures/relative_floor");
    let mut model = DepthEstimator::load(&dir, &tract()).unwrap();
    let camera = PinholeCamera::from_k(&[80.0, 0.0, 80.0, 0.0, 80.0, 60.0, 0.0, 0.0, 1.0], 160, 120).unwrap();
    let base_from_optical =
        Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.5), Default::default()) * body_from_optical();
    let rgb = common::formula_image(160, 120);
    let fit = GroundFitConfig::default();
    let mounting = Mounting { camera: &camera, base_from_optical: &base_from_optical };
    let out = model.estimate(&rgb, 160, 120, Some(mounting), &fit).unwrap();
    match out.scale {
        ScaleReport::GroundFit { a, b, .. } => {
            assert!((a - 2.0).abs() < 0.02 && (b - 0.1).abs() < 0.01, "a {a}, b {b}");
        }
        other => panic!("expected a floor fit, got {other:?}"),
    }
    let at = |u: usize, v: usize| out.depth[v * 160 + u];
    assert!((at(80, 10) - 3.0).abs() < 0.05, "wall {}", at(80, 10));
    let floor = 0.5 * 80.0 / (110.0 - 60.0);
    assert!((at(40, 110) - floor).abs() < 0.01 * floor, "floor {} vs {floor}", at(40, 110));
    // Without a mounting: the fixed scale (depth = 1 / disparity here), and why.
    let out = model.estimate(&rgb, 160, 120, None, &fit).unwrap();
    match &out.scale {
        ScaleReport::Fixed { a, reason } => assert!(*a == 1.0 && reason.contains("mounting"), "{reason}"),
        other => panic!("expected the fixed scale, got {other:?}"),
    }
    assert!((at(80, 10) - 3.0).abs() < 0.05, "the first estimate is untouched");
}

#[test]
fn the_mirror_view_is_mapped_back_and_disagreement_masks_pixels() {
    use navid_depth::{Augmentation, TestTimeAugmentation};
    let mut model = DepthEstimator::load(&common::repo_root().join("models/navid_depth"), &tract()).unwrap();
    let (w, h) = (160usize, 120usize);
    let rgb = common::formula_image(w as u32, h as u32);
    let mirrored: Vec<u8> = (0..h)
        .flat_map(|y| (0..w).rev().flat_map(move |x| [0, 1, 2].map(|c| (y, x, c))))
        .map(|(y, x, c)| rgb[(y * w + x) * 3 + c])
        .collect();
    let plain = model.predict(&rgb, w as u32, h as u32).unwrap();
    let of_mirror = model.predict(&mirrored, w as u32, h as u32).unwrap();
    // Flip with no threshold: every pixel is the mean of the frame's pass and the mirror's pass
    // read back at the mirrored column.
    model.set_augmentation(Augmentation::without_error_mask(TestTimeAugmentation::Flip, 0.0)).unwrap();
    let out = model.predict_augmented(&rgb, w as u32, h as u32).unwrap();
    let (both, masked) = (out.raw, out.disagreeing);
    assert_eq!(masked, 0);
    for y in 0..h {
        for x in 0..w {
            let expected = 0.5 * (plain[y * w + x] + of_mirror[y * w + (w - 1 - x)]);
            assert!((both[y * w + x] - expected).abs() < 1e-4, "({x}, {y}): {} vs {expected}", both[y * w + x]);
        }
    }
    // A tight threshold masks where the two passes differ, and only there.
    model.set_augmentation(Augmentation::without_error_mask(TestTimeAugmentation::Flip, 0.01)).unwrap();
    let out = model.predict_augmented(&rgb, w as u32, h as u32).unwrap();
    let (kept, masked) = (out.raw, out.disagreeing);
    assert!(masked > 0 && masked < w * h, "{masked} of {} masked", w * h);
    assert_eq!(kept.iter().filter(|v| v.is_nan()).count(), masked);
    // None is one pass: what predict gives.
    model.set_augmentation(Augmentation::without_error_mask(TestTimeAugmentation::None, 0.01)).unwrap();
    let out = model.predict_augmented(&rgb, w as u32, h as u32).unwrap();
    assert_eq!((out.raw, out.disagreeing), (plain, 0));
}

/// The bundled model's error output: read, combined over the views, and used to mask pixels;
/// a config naming an error output the graph lacks is refused at load.
#[test]
fn the_predicted_error_masks_the_pixels_the_model_is_unsure_of() {
    use navid_core::depth_scale::GroundFitConfig;
    use navid_depth::{Augmentation, TestTimeAugmentation};
    let root = common::repo_root().join("models/navid_depth");
    let mut model = DepthEstimator::load(&root, &tract()).unwrap();
    assert!(model.predicts_error());
    let rgb = common::formula_image(160, 120);
    let out = model.predict_augmented(&rgb, 160, 120).unwrap();
    let error = out.error.expect("the bundled model has an error output");
    assert_eq!(error.len(), 160 * 120);
    assert!(error.iter().all(|e| e.is_finite() && *e > 0.0), "a positive relative error everywhere");
    let mut median = error.clone();
    median.sort_by(f32::total_cmp);
    let median = median[median.len() / 2];
    // Masking at the median error drops about half the pixels; 0 drops none of them.
    let fit = GroundFitConfig::default();
    let with_threshold = |model: &mut DepthEstimator, max_predicted_error: f32| {
        let aug =
            Augmentation { max_predicted_error, ..Augmentation::without_error_mask(TestTimeAugmentation::Flip, 0.0) };
        model.set_augmentation(aug).unwrap();
        model.estimate(&rgb, 160, 120, None, &fit).unwrap()
    };
    let all = with_threshold(&mut model, 0.0);
    let half = with_threshold(&mut model, median);
    assert_eq!(all.uncertain, 0);
    let share = half.uncertain as f64 / (160.0 * 120.0);
    assert!((0.3..0.7).contains(&share), "{share}");
    let nan = |d: &[f32]| d.iter().filter(|z| z.is_nan()).count();
    assert_eq!(nan(&half.depth), nan(&all.depth) + half.uncertain, "each masked pixel is NaN");

    let dir = tempfile::tempdir().unwrap();
    let yaml = std::fs::read_to_string(root.join("depth_model.yaml")).unwrap();
    assert!(yaml.contains("name: uncertainty"));
    std::fs::write(dir.path().join("depth_model.yaml"), yaml.replace("name: uncertainty", "name: sigma")).unwrap();
    std::fs::copy(root.join("model.onnx"), dir.path().join("model.onnx")).unwrap();
    let err = DepthEstimator::load(dir.path(), &tract()).err().unwrap();
    assert!(err.to_string().contains("'sigma'") && err.to_string().contains("uncertainty"), "{err}");
}
