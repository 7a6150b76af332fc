//! Full-size networks in candle equal PyTorch on the same weights and inputs: navid's bundled
//! architecture and NoMaD's (EfficientNet-B0 with GroupNorm), both at 96x96. Weights and inputs
//! come from a closed formula computed on both sides, so the fixture
//! (`tests/fixtures/generate_formula_fixture.py`) holds only the outputs.

mod common;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use common::{fixture, get, max_diff, wave, FormulaWeights};
use navid_model::{ContextConfig, EncoderConfig, Policy, PolicyConfig, UnetConfig};

fn check(key: &str, config: PolicyConfig) {
    let dev = Device::Cpu;
    let expected = fixture("formula_golden.safetensors");
    let vb = VarBuilder::from_backend(Box::new(FormulaWeights), DType::F32, dev.clone());
    let policy = Policy::new(config, vb).unwrap();
    let obs = wave(&[2, 12, 96, 96], 0.0137, 0.5, 1.5);
    let goal = wave(&[2, 3, 96, 96], 0.0091, 0.2, 1.5);
    let sample = wave(&[2, 8, 2], 0.77, 0.0, 0.9);
    let timestep = Tensor::new(&[7f32, 2.0], &dev).unwrap();

    let frames: Vec<Tensor> = (0..4).map(|i| obs.narrow(1, 3 * i, 3).unwrap()).collect();
    let obs_features = policy.encode_images(&Tensor::cat(&frames, 0).unwrap(), false).unwrap();
    let newest_and_goal = Tensor::cat(&[&obs.narrow(1, 9, 3).unwrap(), &goal], 1).unwrap();
    let goal_features = policy.encode_images(&newest_and_goal, true).unwrap();
    let condition = policy.encode(&obs, &goal, &[false, true]).unwrap();
    let noise = policy.noise_pred_net.forward(&sample, &timestep, &condition).unwrap();
    let distance = policy.dist_pred_net.forward(&condition).unwrap();
    for (name, ours) in [
        ("obs_features", &obs_features),
        ("goal_features", &goal_features),
        ("condition", &condition),
        ("noise", &noise),
        ("distance", &distance),
    ] {
        let d = max_diff(ours, &get(&expected, &format!("{key}.{name}")));
        eprintln!("{key}.{name}: max |candle - pytorch| = {d:e}");
        assert!(d < 1e-4, "{key}.{name}: {d}");
    }
}

#[test]
fn bundled_architecture_matches_pytorch_at_full_size() {
    check(
        "default",
        PolicyConfig {
            context: ContextConfig { d_model: 128, heads: 4, layers: 3, ff_dim: 512, context_size: 3 },
            unet: UnetConfig {
                global_cond_dim: 128,
                diffusion_step_embed_dim: 128,
                down_dims: vec![32, 64, 128],
                ..UnetConfig::nomad()
            },
            encoder: EncoderConfig::SmallCnn { widths: vec![16, 32, 64, 128] },
            groups: 8,
            point_goal: None,
        },
    );
}

#[test]
fn nomad_with_efficientnet_b0_matches_pytorch() {
    check(
        "nomad",
        PolicyConfig {
            context: ContextConfig::nomad(),
            unet: UnetConfig::nomad(),
            encoder: EncoderConfig::EfficientnetB0,
            groups: 8,
            point_goal: None,
        },
    );
}
