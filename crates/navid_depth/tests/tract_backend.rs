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
