//! The "done when": the bundled sim log replayed over DDS through depth_node (the bundled
//! ONNX depth model, from the log's compressed camera images) and costmap_node puts obstacles
//! where the world has them. The replay runs in lockstep (each camera frame waits for the cost
//! grid stamped like it), so no frame is lost; record_node keeps the maps; the last one is scored
//! against the world's true geometry (only where the true camera saw space: see score_masks).

use std::time::Duration;

use navid::costmap_tools::score_masks;
use navid_bag::Bag;
use navid_e2e::{bin, repo_root, ros_command, start_node, stop_node};
use navid_msgs::cdr::from_cdr;
use navid_msgs::nav_msgs::OccupancyGrid;
use navid_msgs::navid::CostGrid;
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::tf::TfTree;

const DOMAIN: u16 = 40;

#[test]
fn bundled_log_through_depth_and_costmap_nodes_matches_the_world() {
    let root = repo_root();
    let bag = root.join("bags/sim_indoor_episode.mcap");
    let dir = tempfile::tempdir().unwrap();
    let recorded = dir.path().join("maps.mcap");
    let recorder = start_node(
        "record_node",
        DOMAIN,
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
    let costmap = start_node("costmap_node", DOMAIN, &costmap_params);
    let mut depth_params = vec![
        format!("model:={}", root.join("models/navid_depth").display()),
        "image_transport:=compressed".into(),
        "image_qos:=reliable".into(),
        "drop_frames:=false".into(),
    ];
    depth_params.extend(extra_depth.iter().cloned());
    let depth = start_node("depth_node", DOMAIN, &depth_params);
    std::thread::sleep(Duration::from_millis(1500));
    let replay = ros_command(&bin("replay_node"), DOMAIN)
        .args(["--ros-args", "-p", &format!("bag:={}", bag.display())])
        .args(["-p", "duration_s:=20.0", "-p", "wait_for_subscribers_s:=15.0", "-p", "lockstep_timeout_s:=15.0"])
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
    // Twenty seconds of a 4 Hz camera, every frame answered.
    assert!(grids.len() >= 75, "{} grids\n{costmap_log}", grids.len());
    assert_eq!(grids.len(), occupancy.len());
    let (last, viewer) = (grids.last().unwrap(), occupancy.last().unwrap());
    assert_eq!(last.header, viewer.header);
    assert_eq!(last.header.frame_id, "odom");
    let grid = navid_costmap_node::cost_grid_from_msg(last).unwrap();
    // High cost: at least 75 of 100 in the viewer grid; observed: not -1.
    let high: Vec<bool> = viewer.data.iter().map(|v| *v >= 75).collect();
    let observed: Vec<bool> = viewer.data.iter().map(|v| *v >= 0).collect();

    let mut tf = TfTree::default();
    Bag::open(&bag).unwrap().scan(|ch, m| {
        if ch.topic == "/tf_static" {
            tf.add(&from_cdr::<TFMessage>(m.data).unwrap().transforms);
        }
    });
    let map_from_odom = tf.lookup("map", "odom").unwrap();
    let world = navid_sim::World::load(root.join("worlds/train/indoor_01.yaml")).unwrap();
    let geometry = navid_sim::SceneGeometry::new(&world);
    // What the camera truly saw: the same log's ground-truth depth through the same map.
    let truth = navid::costmap_tools::replay(
        &bag,
        &navid::costmap_tools::ReplayOptions {
            depth_topic: "/sim/depth".into(),
            camera_info_topic: "/camera/camera_info".into(),
            tsdf: Default::default(),
            costmap: Default::default(),
            until_s: Some(20.0),
            single_frame: false,
        },
    )
    .unwrap();
    let all = score_masks(&grid, &high, &observed, &map_from_odom, &geometry, None);
    let seen = navid::costmap_tools::observed_on(&grid, &truth);
    let s = score_masks(&grid, &high, &observed, &map_from_odom, &geometry, Some(&seen));
    eprintln!("estimated depth through the nodes: {s:?}; counting high cells in unseen space too: {all:?}");
    assert!(s.true_obstacle_cells > 300, "{s:?}");
    assert!(s.detected_share >= 0.9, "{s:?}");
    // The target: at most 5 % of high-cost cells in truly free space (README "Perception": 3.9 %
    // with the defaults; 6.1 % without depth_node's mirror pass, 8.1 % with the obstacle rule at
    // half a voxel behind the surface, 12.8 % with the first depth model on that rule).
    let defaults = extra_depth.is_empty() && extra_costmap.is_empty();
    assert!(s.false_share <= 0.05 || !defaults, "{s:?}");
}
