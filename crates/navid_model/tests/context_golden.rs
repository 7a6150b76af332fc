//! candle's context transformer and distance head equal the PyTorch modules of `training/` on
//! the same weights and tokens, with the goal seen and hidden (fixture from
//! `tests/fixtures/generate_context_fixture.py`).

mod common;

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use common::{fixture, max_diff};
use navid_model::{ContextConfig, ContextTransformer, DistanceHead};

#[test]
fn context_and_distance_match_pytorch() {
    let dev = Device::Cpu;
    let tensors = fixture("context_golden.safetensors");
    let get = |name: &str| common::get(&tensors, name);
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev).pp("weights");
    let config = ContextConfig { d_model: 64, heads: 4, layers: 2, ff_dim: 256, context_size: 3 };
    let ctx = ContextTransformer::new(config, vb.pp("vision_encoder")).unwrap();
    let dist = DistanceHead::new(64, vb.pp("dist_pred_net")).unwrap();
    let masks: Vec<bool> = get("input.goal_mask").to_vec1::<f32>().unwrap().iter().map(|&m| m > 0.5).collect();
    assert_eq!(masks, [false, true, false, true]);
    let condition = ctx.forward(&get("input.tokens"), &masks).unwrap();
    let dc = max_diff(&condition, &get("output.condition"));
    let distance = dist.forward(&condition).unwrap();
    let dd = max_diff(&distance, &get("output.distance"));
    eprintln!("max |candle - pytorch|: condition {dc:e}, distance {dd:e}");
    assert!(dc < 1e-4 && dd < 1e-4, "condition {dc}, distance {dd}");
    // The stored positional encoding (NoMaD keeps it as a buffer) equals the computed one.
    let stored = get("weights.vision_encoder.positional_encoding.pos_enc");
    assert!(max_diff(ctx.positional_encoding(), &stored) < 1e-6);
}
