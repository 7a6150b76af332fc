//! The bundled episode's ground-truth depth through the TSDF and cost grid puts obstacles where
//! the world has them: at least 90 % of the truly occupied cells next to observed space have an
//! obstacle cell within 2 cells, and at most 5 % of obstacle cells lie in truly free space.

use std::path::{Path, PathBuf};

use navid::costmap_tools::{replay, score, ReplayOptions};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn options(single_frame: bool) -> ReplayOptions {
    ReplayOptions {
        depth_topic: "/sim/depth".into(),
        camera_info_topic: "/camera/camera_info".into(),
        tsdf: Default::default(),
        costmap: Default::default(),
        until_s: Some(20.0),
        single_frame,
    }
}

#[test]
fn fused_ground_truth_depth_matches_the_world() {
    let root = repo();
    let world = navid_sim::World::load(root.join("worlds/train/indoor_01.yaml")).unwrap();
    let geometry = navid_sim::SceneGeometry::new(&world);
    let fused = replay(&root.join("bags/sim_indoor_episode.mcap"), &options(false)).unwrap();
    assert!(fused.frames >= 70, "{} frames", fused.frames);
    let s = score(&fused, &geometry);
    eprintln!("fused: {s:?}");
    assert!(s.true_obstacle_cells > 300, "{s:?}");
    assert!(s.detected_share >= 0.9 && s.false_share <= 0.05, "{s:?}");
    // One frame sees less of the world than twenty seconds of fusion.
    let single = replay(&root.join("bags/sim_indoor_episode.mcap"), &options(true)).unwrap();
    let s1 = score(&single, &geometry);
    eprintln!("single frame: {s1:?}");
    assert!(s1.true_obstacle_cells < s.true_obstacle_cells, "{s1:?} vs {s:?}");
    assert!(
        single.occupancy.observed.iter().filter(|o| **o).count()
            < fused.occupancy.observed.iter().filter(|o| **o).count()
    );
}

#[test]
fn a_log_without_the_depth_topic_is_a_clear_error() {
    let root = repo();
    let opts = ReplayOptions { depth_topic: "/depth/image".into(), ..options(false) };
    let e = replay(&root.join("bags/sim_indoor_episode.mcap"), &opts).err().unwrap().to_string();
    assert!(e.contains("no depth images on /depth/image"), "{e}");
}
