//! The whole default policy in candle equals the PyTorch model of `training/` on the same
//! weights and inputs: condition, one noise prediction and the distance (fixture from
//! `tests/fixtures/generate_policy_fixture.py`).

mod common;

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use common::{fixture, max_diff};
use navid_model::{GoalInput, ObsTokenCache, Policy};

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

/// The planner's path: each context frame encoded alone, tokens kept in a cache between cycles.
#[test]
fn per_frame_encoding_matches_pytorch_and_its_cache_changes_nothing() {
    let dev = Device::Cpu;
    let tensors = fixture("policy_golden.safetensors");
    let get = |name: &str| common::get(&tensors, name);
    let vb = VarBuilder::from_tensors(tensors.clone(), DType::F32, &dev).pp("weights");
    let policy = Policy::new(common::small_policy_config(), vb).unwrap();
    let (obs, goal) = (get("input.obs"), get("input.goal"));
    // Sample 0's four frames (sample 1's goal is masked in the fixture).
    let frame = |sample: usize, i: usize| obs.narrow(0, sample, 1).unwrap().narrow(1, 3 * i, 3).unwrap();
    let frames: Vec<(u64, candle_core::Tensor)> = (0..4).map(|i| (i as u64, frame(0, i))).collect();
    let keys = |f: &[(u64, candle_core::Tensor)]| f.iter().map(|(k, _)| *k).collect::<Vec<u64>>();
    let images = |f: &[(u64, candle_core::Tensor)]| {
        let f = f.to_vec();
        move |i: usize| Ok(f[i].1.clone())
    };
    let goal0 = goal.narrow(0, 0, 1).unwrap();
    let mut cache = ObsTokenCache::new(8);
    let condition =
        policy.encode_frames(&keys(&frames), images(&frames), GoalInput::Image(&goal0), &mut cache).unwrap();
    let want = get("output.condition").narrow(0, 0, 1).unwrap();
    let d = max_diff(&condition, &want);
    assert!(d < 1e-4, "per-frame condition differs from PyTorch by {d}");
    assert_eq!(cache.len(), 4);

    // The next cycle: three frames from the cache, one new. The same as with an empty cache.
    let next: Vec<(u64, candle_core::Tensor)> = frames[1..].iter().cloned().chain([(99, frame(1, 3))]).collect();
    let warm = policy.encode_frames(&keys(&next), images(&next), GoalInput::Image(&goal0), &mut cache).unwrap();
    let cold = policy
        .encode_frames(&keys(&next), images(&next), GoalInput::Image(&goal0), &mut ObsTokenCache::new(8))
        .unwrap();
    let bits = |t: &candle_core::Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(bits(&warm), bits(&cold), "a cached token changed the condition");
    assert_eq!(cache.len(), 5);
    // A wrong number of frames is an error, not a panic.
    assert!(policy.encode_frames(&keys(&next[..3]), images(&next[..3]), GoalInput::Image(&goal0), &mut cache).is_err());
}
