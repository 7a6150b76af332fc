//! The topological localiser's distances: `Planner::goal_distances` encodes the observation
//! context once for all goals of the window, and must give exactly what the batch encoder gives
//! for the context repeated once per goal (so switching to it changes no localisation).

mod common;

use candle_core::{Device, Tensor};
use navid_model::planner::{Planner, PlannerConfig};
use navid_model::preprocess::frames_to_tensor;

fn bundled_planner() -> Planner {
    common::bundled_planner(PlannerConfig::default())
}

/// Deterministic pseudo-random RGB8 bytes (a 64-bit LCG), different for each `seed`.
fn noise_frame(len: usize, seed: u64) -> Vec<u8> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..len)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 56) as u8
        })
        .collect()
}

/// The reference: the context repeated once per goal through `Policy::encode`, then the head.
fn distances_by_repeated_context(planner: &Planner, observations: &[&[u8]], goals: &[&[u8]]) -> Vec<f32> {
    let size = planner.model.image_size;
    let norm = &planner.model.normalisation;
    let obs = frames_to_tensor(observations, size, norm, &Device::Cpu).expect("obs");
    let obs = obs
        .broadcast_as((goals.len(), obs.dim(1).expect("dim"), size[1], size[0]))
        .expect("b")
        .contiguous()
        .expect("c");
    let goal: Vec<Tensor> =
        goals.iter().map(|g| frames_to_tensor(&[*g], size, norm, &Device::Cpu).expect("goal")).collect();
    let goal = Tensor::cat(&goal, 0).expect("cat");
    let condition = planner.policy.encode(&obs, &goal, &vec![false; goals.len()]).expect("encode");
    planner.policy.dist_pred_net.forward(&condition).expect("head").flatten_all().expect("flat").to_vec1().expect("vec")
}

#[test]
fn one_context_against_a_window_of_goals_matches_the_repeated_context_bit_for_bit() {
    let planner = bundled_planner();
    let [w, h] = planner.model.image_size;
    let frames: Vec<Vec<u8>> = (0..=planner.model.context_size as u64).map(|k| noise_frame(w * h * 3, k)).collect();
    let observations: Vec<&[u8]> = frames.iter().map(|f| f.as_slice()).collect();
    let nodes: Vec<Vec<u8>> = (0..9u64).map(|k| noise_frame(w * h * 3, 100 + k)).collect();
    // Every window size the default localiser (radius 4) can produce.
    for b in 1..=nodes.len() {
        let goals: Vec<&[u8]> = nodes[..b].iter().map(|f| f.as_slice()).collect();
        let fast = planner.goal_distances(&observations, &goals).expect("distances");
        let reference = distances_by_repeated_context(&planner, &observations, &goals);
        assert_eq!(fast.len(), b);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&reference), "window of {b} goals: {fast:?} vs {reference:?}");
        // Different goals must give different distances, or the comparison proves little.
        if b > 1 {
            assert_ne!(fast[0].to_bits(), fast[1].to_bits());
        }
    }
}

#[test]
fn a_context_of_the_wrong_length_is_refused() {
    let planner = bundled_planner();
    let [w, h] = planner.model.image_size;
    let frame = noise_frame(w * h * 3, 1);
    let err = planner.goal_distances(&[frame.as_slice()], &[frame.as_slice()]).expect_err("one frame is too few");
    assert!(err.to_string().contains("frames") || err.to_string().contains("context"), "{err}");
}
