//! The whole default policy in candle equals the PyTorch model of `training/` on the same
//! weights and inputs: condition, one noise prediction and the distance (fixture from
//! `tests/fixtures/generate_policy_fixture.py`).

mod common;

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use common::{fixture, max_diff};
use navid_model::Policy;

#[test]
fn policy_matches_pytorch() {
    let dev = Device::Cpu;
    let tensors = fixture("policy_golden.safetensors");
    let get = |name: &str| common::get(&tensors, name);
    let config = common::small_policy_config();
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev).pp("weights");
    let policy = Policy::new(config, vb).unwrap();
    let condition = policy.encode(&get("input.obs"), &get("input.goal"), &[false, true]).unwrap();
    let noise = policy.noise_pred_net.forward(&get("input.sample"), &get("input.timestep"), &condition).unwrap();
    let distance = policy.dist_pred_net.forward(&condition).unwrap();
    let (dc, dn, dd) = (
        max_diff(&condition, &get("output.condition")),
        max_diff(&noise, &get("output.noise")),
        max_diff(&distance, &get("output.distance")),
    );
    eprintln!("max |candle - pytorch|: condition {dc:e}, noise {dn:e}, distance {dd:e}");
    assert!(dc < 1e-4 && dn < 1e-4 && dd < 1e-4, "condition {dc}, noise {dn}, distance {dd}");
}
