//! The bundled depth model through ONNX Runtime loaded at run time (the PyPI wheel's
//! libonnxruntime.so, found automatically) equals the Python reference. Skips where no
//! onnxruntime is installed, unless NAVID_REQUIRE_ONNXRUNTIME=1 (CI sets it).

mod common;

use navid_depth::{backend::find_onnxruntime, Backend, RuntimeOptions};

#[test]
fn onnxruntime_matches_the_python_reference_on_the_bundled_model() {
    if let Err(why) = find_onnxruntime() {
        if std::env::var("NAVID_REQUIRE_ONNXRUNTIME").as_deref() == Ok("1") {
            panic!("{why}");
        }
        eprintln!("skipping: {why}");
        return;
    }
    let runtime = RuntimeOptions { backend: Backend::Onnxruntime, threads: 2, ..Default::default() };
    common::check_backend_matches_reference(runtime.clone());
    common::check_dav2_reduced_matches_pytorch(runtime);
}
