//! candle's ConditionalUnet1D equals the PyTorch module of `training/` on the same weights and
//! inputs (fixture from `tests/fixtures/generate_unet_fixture.py`).

mod common;

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use common::{fixture, get, max_diff};
use navid_model::{ConditionalUnet1D, UnetConfig};

/// The fixture's reduced-width layout.
fn config() -> UnetConfig {
    UnetConfig { global_cond_dim: 32, diffusion_step_embed_dim: 64, down_dims: vec![16, 32, 64], ..UnetConfig::nomad() }
}

#[test]
fn unet_matches_pytorch() {
    let t = fixture("unet1d_golden.safetensors");
    let vb = VarBuilder::from_tensors(t.clone(), DType::F32, &Device::Cpu);
    let net = ConditionalUnet1D::new(config(), vb.pp("weights")).unwrap();
    let out = net.forward(&get(&t, "input.sample"), &get(&t, "input.timestep"), &get(&t, "input.cond")).unwrap();
    let expected = get(&t, "output.noise");
    assert_eq!(out.dims(), expected.dims());
    let diff = max_diff(&out, &expected);
    eprintln!("max |candle - pytorch| = {diff:e}");
    assert!(diff < 1e-4, "max |candle - pytorch| = {diff}");
}

#[test]
fn a_missing_or_misshaped_tensor_is_named() {
    let dev = Device::Cpu;
    let mut tensors = fixture("unet1d_golden.safetensors");
    tensors.remove("weights.mid_modules.1.cond_encoder.1.weight");
    let vb = VarBuilder::from_tensors(tensors, DType::F32, &dev);
    let err = ConditionalUnet1D::new(config(), vb.pp("weights")).err().unwrap().to_string();
    assert!(err.contains("mid_modules.1.cond_encoder.1.weight"), "{err}");
    // The NoMaD-size config on these reduced-width weights: a shape error naming the tensor.
    let vb = VarBuilder::from_tensors(fixture("unet1d_golden.safetensors"), DType::F32, &dev);
    let err = ConditionalUnet1D::new(UnetConfig::nomad(), vb.pp("weights")).err().unwrap().to_string();
    assert!(err.contains("shape") && err.contains("weights."), "{err}");
}
