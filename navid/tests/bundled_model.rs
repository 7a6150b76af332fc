//! The bundled default model loads, stays within its size budget, and has learnt the task: on
//! the bundled episode its unguided samples end near where the expert went and rarely touch
//! the true geometry (after 30 training steps the same network ended 1.3 m off and collided in
//! 28 % of its samples on the evaluation worlds).

use std::path::{Path, PathBuf};

use navid::model_eval::{evaluate, EvalOptions};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

#[test]
fn bundled_model_is_small_and_documented() {
    let dir = repo().join("models/navid_default");
    let weights = std::fs::metadata(dir.join("model.safetensors")).unwrap().len();
    assert!(weights <= 10_000_000, "model.safetensors is {weights} bytes");
    let card = std::fs::read_to_string(dir.join("MODEL_CARD.md")).unwrap();
    for needle in ["## Training", "## Offline score on the evaluation worlds", "steps at batch"] {
        assert!(card.contains(needle), "MODEL_CARD.md lacks {needle:?}");
    }
    navid_model::ModelConfig::load(&dir.join("model.yaml")).unwrap();
}

#[test]
fn bundled_model_follows_the_expert_on_the_bundled_episode() {
    let root = repo();
    let opts = EvalOptions {
        every: 8,
        samples: 4,
        goal_offset: 8,
        seed: 0,
        robot_radius_m: 0.2,
        max_episodes: None,
        node_spacing_s: 1.0,
        cfg_scale: 1.0,
    };
    let r = evaluate(
        &root.join("models/navid_default"),
        &[root.join("bags/sim_indoor_episode.mcap")],
        &root.join("worlds/train"),
        &opts,
    )
    .unwrap();
    eprintln!("{}", navid::model_eval::markdown(&r));
    assert!(r.cycles >= 15, "{} cycles", r.cycles);
    assert_eq!(r.expert.collision_share, 0.0, "the expert's own path is free");
    assert!(r.goal.endpoint_error_m < 0.6, "goal-seen endpoint error {}", r.goal.endpoint_error_m);
    assert!(r.explore.endpoint_error_m < 0.6, "explore endpoint error {}", r.explore.endpoint_error_m);
    assert!(r.goal.collision_share < 0.1, "goal-seen collision share {}", r.goal.collision_share);
    assert!(r.distance_mae_steps < 5.0, "distance head error {}", r.distance_mae_steps);
    // The bundled model takes point goals: given the expert's position 8 frames ahead it follows
    // the expert at least as closely as with the goal hidden.
    let near = r.point_near.as_ref().expect("the bundled model takes point goals");
    assert!(near.endpoint_error_m < r.explore.endpoint_error_m, "point goal {near:?} against {:?}", r.explore);
    assert!(near.collision_share < 0.1, "point-goal collision share {}", near.collision_share);
    // The bundled episode starts with the expert turning in place: those frames are scored apart.
    assert!(r.turn_in_place.samples > 0, "no turn-in-place frames found: {:?}", r.turn_in_place);
    assert!(r.turn_in_place.endpoint_error_m.is_finite());
    // Along its own drive the distance head ranks the node nearest the robot first or next to it.
    let loc = &r.localisation;
    assert_eq!(loc.cycles, r.cycles);
    assert!(loc.within_one_share >= 0.8, "localisation ranking {loc:?}");
}
