//! A sim log replayed over DDS through depth_node (the bundled ONNX depth model, from the log's
//! compressed camera images) and costmap_node puts obstacles where the world has them. The
//! replay runs in lockstep (each camera frame waits for the cost grid stamped like it), so no
//! frame is lost; record_node keeps the maps; the last one is scored against the world's true
//! geometry (only where the true camera saw space: see score_masks). Two logs: a drive in the
//! evaluation world indoor_07, held out from every model's training (the figure that counts),
//! and the bundled episode from the training world indoor_01 (in-distribution).

use std::time::Duration;

use navid::costmap_tools::{score_masks, GeometryScore};
use navid_bag::Bag;
use navid_e2e::{bin, repo_root, ros_command, start_node, stop_node};
use navid_msgs::cdr::from_cdr;
use navid_msgs::nav_msgs::OccupancyGrid;
use navid_msgs::navid::CostGrid;
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::tf::TfTree;

/// Replays `duration_s` of `bag` (relative to the repository) through depth_node and
/// costmap_node on ROS domain `domain` and scores the last map against `world`; also returns
/// whether the nodes ran with the default parameters (no NAVID_PERCEPTION_* variables).
fn score_through_the_nodes(bag: &str, world: &str, duration_s: f64, domain: u16) -> (GeometryScore, bool) {
    let root = repo_root();
    let bag = root.join(bag);
    let dir = tempfile::tempdir().unwrap();
    let recorded = dir.path().join("maps.mcap");
    let recorder = start_node(
        "record_node",
        domain,
        &[format!("output:={}", recorded.display()), "topics:=[/costmap, /costmap/grid]".into()],
    );
    // NAVID_PERCEPTION_DEPTH_PARAMS / NAVID_PERCEPTION_COSTMAP_PARAMS="name:=value ..." add node
    // parameters, to score other settings the same way (README "Perception"); the false-share
    // bound below holds for the defaults only.
    let extra_params = |var: &str| -> Vec<String> {
        std::env::var(var).unwrap_or_default().split_whitespace().map(String::from).collect()
    };
    let (extra_depth, extra_costmap) =
        (extra_params("NAVID_PERCEPTION_DEPTH_PARAMS"), extra_params("NAVID_PERCEPTION_COSTMAP_PARAMS"));
    // pose_tolerance_s 0: each depth frame waits for its own odometry, so the map is exact.
    let mut costmap_params: Vec<String> =
        vec!["depth_qos:=reliable".into(), "drop_frames:=false".into(), "pose_tolerance_s:=0.0".into()];
    costmap_params.extend(extra_costmap.iter().cloned());
    let costmap = start_node("costmap_node", domain, &costmap_params);
    let mut depth_params = vec![
        format!("model:={}", root.join("models/navid_depth").display()),
        "image_transport:=compressed".into(),
        "image_qos:=reliable".into(),
        "drop_frames:=false".into(),
    ];
    depth_params.extend(extra_depth.iter().cloned());
    let depth = start_node("depth_node", domain, &depth_params);
    std::thread::sleep(Duration::from_millis(1500));
    let replay = ros_command(&bin("replay_node"), domain)
        .args(["--ros-args", "-p", &format!("bag:={}", bag.display())])
        .args(["-p", &format!("duration_s:={duration_s}"), "-p", "wait_for_subscribers_s:=15.0"])
        .args(["-p", "lockstep_timeout_s:=15.0"])
        .args(["-p", "topics:=[/camera/image_raw/compressed, /camera/camera_info, /odom, /tf, /tf_static]"])
        .args(["-p", "lockstep_inputs:=[/camera/image_raw/compressed]", "-p", "lockstep_outputs:=[/costmap/grid]"])
        .output()
        .unwrap();
    let replay_log = String::from_utf8_lossy(&replay.stderr).to_string();
    std::thread::sleep(Duration::from_millis(500));
    let depth_log = stop_node(depth, "depth_node");
    let costmap_log = stop_node(costmap, "costmap_node");
    stop_node(recorder, "record_node");
    assert!(replay.status.success(), "replay:\n{replay_log}\ndepth_node:\n{depth_log}\ncostmap_node:\n{costmap_log}");

    let mut grids: Vec<CostGrid> = Vec::new();
    let mut occupancy: Vec<OccupancyGrid> = Vec::new();
    Bag::open(&recorded).unwrap().scan(|ch, m| match ch.topic.as_str() {
        "/costmap/grid" => grids.push(from_cdr(m.data).unwrap()),
        "/costmap" => occupancy.push(from_cdr(m.data).unwrap()),
        _ => {}
    });
    // The log's static TF and its camera frames in the replayed span, in one pass.
    let mut tf = TfTree::default();
    let mut camera_stamps = Vec::new();
    Bag::open(&bag).unwrap().scan(|ch, m| match ch.topic.as_str() {
        "/tf_static" => tf.add(&from_cdr::<TFMessage>(m.data).unwrap().transforms),
        "/camera/image_raw/compressed" => camera_stamps.push(m.log_time),
        _ => {}
    });
    let first = camera_stamps.first().copied().unwrap_or(0);
    let frames = camera_stamps.iter().filter(|t| (**t - first) as f64 * 1e-9 < duration_s - 0.25).count();
    // Every frame of a 4 Hz camera answered.
    assert!(frames >= 40 && grids.len() >= frames, "{} grids for {frames} frames\n{costmap_log}", grids.len());
    assert_eq!(grids.len(), occupancy.len());
    let (last, viewer) = (grids.last().unwrap(), occupancy.last().unwrap());
    assert_eq!(last.header, viewer.header);
    assert_eq!(last.header.frame_id, "odom");
    let grid = navid_costmap_node::cost_grid_from_msg(last).unwrap();
    // High cost: at least 75 of 100 in the viewer grid; observed: not -1.
    let high: Vec<bool> = viewer.data.iter().map(|v| *v >= 75).collect();
    let observed: Vec<bool> = viewer.data.iter().map(|v| *v >= 0).collect();

    let map_from_odom = tf.lookup("map", "odom").unwrap();
    let world = navid_sim::World::load(root.join(world)).unwrap();
    let geometry = navid_sim::SceneGeometry::new(&world);
    // What the camera truly saw: the same log's ground-truth depth through the same map.
    let truth = navid::costmap_tools::replay(
        &bag,
        &navid::costmap_tools::ReplayOptions {
            depth_topic: "/sim/depth".into(),
            camera_info_topic: "/camera/camera_info".into(),
            tsdf: Default::default(),
            costmap: Default::default(),
            until_s: Some(duration_s),
            single_frame: false,
        },
    )
    .unwrap();
    let all = score_masks(&grid, &high, &observed, &map_from_odom, &geometry, None);
    let seen = navid::costmap_tools::observed_on(&grid, &truth);
    let s = score_masks(&grid, &high, &observed, &map_from_odom, &geometry, Some(&seen));
    eprintln!("estimated depth through the nodes: {s:?}; counting high cells in unseen space too: {all:?}");
    (s, extra_depth.is_empty() && extra_costmap.is_empty())
}

#[test]
fn a_held_out_log_through_depth_and_costmap_nodes_matches_the_world() {
    // The drive in indoor_07 (bags/README.md) but its last 0.8 s: the last frame has no odometry
    // after it, which the lockstepped cost map would wait for.
    let (s, defaults) =
        score_through_the_nodes("bags/sim_heldout_indoor_episode.mcap", "worlds/eval/indoor_07.yaml", 16.0, 41);
    assert!(s.true_obstacle_cells > 300, "{s:?}");
    // README "Perception": with the defaults this log scores 61.8 % detected and 7.9 % of
    // high-cost cells in truly free space, within the 10 % target; depth run 4 scored 59.9 %
    // and 14.0 %.
    assert!(s.detected_share >= 0.55 || !defaults, "{s:?}");
    assert!(s.false_share <= 0.10 || !defaults, "{s:?}");
}

#[test]
fn the_bundled_training_world_log_through_depth_and_costmap_nodes_matches_the_world() {
    let (s, defaults) =
        score_through_the_nodes("bags/sim_indoor_episode.mcap", "worlds/train/indoor_01.yaml", 20.0, 40);
    assert!(s.true_obstacle_cells > 300, "{s:?}");
    assert!(s.detected_share >= 0.9, "{s:?}");
    // In-distribution (the depth model was trained in this world): 92.5 % detected and 5.3 % of
    // high-cost cells in truly free space with the defaults (README "Perception"; depth run 4,
    // worse on the held-out log above, 93.1 % and 4.3 %).
    assert!(s.false_share <= 0.07 || !defaults, "{s:?}");
}
