//! candle's ConditionalUnet1D equals the PyTorch module of `training/` on the same weights and
//! inputs (fixture from `tests/fixtures/generate_unet_fixture.py`).

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use navid_model::{ConditionalUnet1D, UnetConfig};

#[test]
fn unet_matches_pytorch() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/unet1d_golden.safetensors");
    let dev = Device::Cpu;
    let tensors = candle_core::safetensors::load(path, &dev).unwrap();
    let get = |name: &str| -> Tensor { tensors.get(name).unwrap_or_else(|| panic!("{name}")).clone() };
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev);
    let config = UnetConfig {
        global_cond_dim: 32,
        diffusion_step_embed_dim: 64,
        down_dims: vec![16, 32, 64],
        ..UnetConfig::nomad()
    };
    let net = ConditionalUnet1D::new(config, vb.pp("weights")).unwrap();
    let out = net.forward(&get("input.sample"), &get("input.timestep"), &get("input.cond")).unwrap();
    let expected = get("output.noise");
    assert_eq!(out.dims(), expected.dims());
    let diff =
        (out - expected).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap();
    eprintln!("max |candle - pytorch| = {diff:e}");
    assert!(diff < 1e-4, "max |candle - pytorch| = {diff}");
}

#[test]
fn a_missing_or_misshaped_tensor_is_named() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/unet1d_golden.safetensors");
    let dev = Device::Cpu;
    let mut tensors = candle_core::safetensors::load(path, &dev).unwrap();
    tensors.remove("weights.mid_modules.1.cond_encoder.1.weight");
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev);
    let config = UnetConfig {
        global_cond_dim: 32,
        diffusion_step_embed_dim: 64,
        down_dims: vec![16, 32, 64],
        ..UnetConfig::nomad()
    };
    let err = ConditionalUnet1D::new(config.clone(), vb.pp("weights")).err().unwrap().to_string();
    assert!(err.contains("mid_modules.1.cond_encoder.1.weight"), "{err}");
    // The NoMaD-size config on these reduced-width weights: a shape error naming the tensor.
    let vb = VarBuilder::from_tensors(candle_core::safetensors::load(path, &dev).unwrap(), DType::F32, &dev);
    let err = ConditionalUnet1D::new(UnetConfig::nomad(), vb.pp("weights")).err().unwrap().to_string();
    assert!(err.contains("shape") && err.contains("weights."), "{err}");
}
