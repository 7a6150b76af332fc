//! The point-goal input in candle equals the PyTorch model of `training/`: the features and the
//! condition of one context against three point goals (fixture from
//! `tests/fixtures/generate_point_goal_fixture.py`), through the planner's per-frame path.

mod common;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use common::{fixture, max_diff};
use navid_model::policy::point_goal_features;
use navid_model::{GoalInput, ObsTokenCache, PointGoalConfig, Policy, PolicyConfig};

fn policy() -> (Policy, std::collections::HashMap<String, Tensor>) {
    let tensors = fixture("point_goal_golden.safetensors");
    let config = PolicyConfig {
        point_goal: Some(PointGoalConfig { hidden: 16, range_m: 10.0 }),
        ..common::small_policy_config()
    };
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &Device::Cpu).pp("weights");
    (Policy::new(config, vb).expect("policy with a point-goal encoder"), tensors)
}

#[test]
fn point_goal_conditions_match_pytorch() {
    let (policy, tensors) = policy();
    let get = |name: &str| common::get(&tensors, name);
    let goals: Vec<[f64; 2]> =
        get("input.point_goal").to_vec2::<f32>().unwrap().iter().map(|g| [f64::from(g[0]), f64::from(g[1])]).collect();
    let features: Vec<f32> = goals.iter().flat_map(|g| point_goal_features(*g, 10.0)).collect();
    let want: Vec<f32> = get("output.features").flatten_all().unwrap().to_vec1().unwrap();
    for (a, b) in features.iter().zip(&want) {
        assert!((a - b).abs() < 1e-6, "features {features:?} against {want:?}");
    }
    let obs = get("input.obs");
    let frame = |i: usize| Ok(obs.narrow(1, 3 * i, 3).unwrap());
    let mut cache = ObsTokenCache::new(8);
    for (k, goal) in goals.iter().enumerate() {
        let condition = policy.encode_frames(&[0, 1, 2, 3], frame, GoalInput::Point(*goal), &mut cache).unwrap();
        let d = max_diff(&condition, &get("output.condition").narrow(0, k, 1).unwrap());
        assert!(d < 1e-4, "goal {goal:?}: condition differs from PyTorch by {d}");
    }
}

#[test]
fn point_goals_change_the_condition_and_a_model_without_the_encoder_refuses_them() {
    let (policy, tensors) = policy();
    let obs = common::get(&tensors, "input.obs");
    let frame = |i: usize| Ok(obs.narrow(1, 3 * i, 3).unwrap());
    let mut cache = ObsTokenCache::new(8);
    let mut encode = |goal| policy.encode_frames(&[0, 1, 2, 3], frame, goal, &mut cache).unwrap();
    let (ahead, left) = (encode(GoalInput::Point([3.0, 0.0])), encode(GoalInput::Point([0.0, 3.0])));
    assert!(max_diff(&ahead, &left) > 1e-3, "the goal's direction must reach the condition");
    assert!(max_diff(&ahead, &encode(GoalInput::Masked)) > 1e-3);

    let vb = VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu).pp("weights");
    let plain = Policy::new(common::small_policy_config(), vb).unwrap();
    assert!(!plain.takes_point_goals());
    let refused = plain.encode_frames(&[0, 1, 2, 3], frame, GoalInput::Point([3.0, 0.0]), &mut ObsTokenCache::new(8));
    assert!(refused.is_err(), "a point goal given to a model without the encoder is an error");
}
