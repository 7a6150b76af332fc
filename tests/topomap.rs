//! A topological map built from the bundled episode (`navid topomap build`), then the same
//! episode's camera frames through topomap_node's logic: the localisation walks the route from
//! the first node to the last without jumping back, and the subgoal stays at or just ahead of it.

use std::path::{Path, PathBuf};

use navid_bag::Bag;
use navid_msgs::image::{PixelBuffer, PixelEncoding};
use navid_msgs::std_msgs::Header;
use navid_ros::ReceivedImage;
use navid_topomap_node::{TopoMap, TopomapCore, TopomapParams};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The bundled episode, its map (one node a second) in a temporary folder, and the params of a
/// topomap_node on that map with the bundled model, localising by its distance head.
fn bundled_map() -> (PathBuf, tempfile::TempDir, TopoMap, TopomapParams) {
    let root = repo();
    let bag = root.join("bags/sim_indoor_episode.mcap");
    let dir = tempfile::tempdir().unwrap();
    let opts = navid::topomap_tools::BuildOptions { camera_topic: "/camera/image_raw", odom_topic: "/odom", dt_s: 1.0 };
    let map = navid::topomap_tools::build_from_bag(&bag, dir.path(), &opts).unwrap();
    let params = TopomapParams {
        topomap: dir.path().display().to_string(),
        model: root.join("models/navid_default").display().to_string(),
        subgoal_source: navid_topomap_node::SubgoalSource::DistanceHead,
        ..Default::default()
    };
    (bag, dir, map, params)
}

#[test]
fn the_bundled_episode_localises_along_its_own_map() {
    let (bag, dir, map, params) = bundled_map();
    let (loaded, images) = TopoMap::load(dir.path()).unwrap();
    assert_eq!(loaded, map);
    assert!(map.nodes.len() >= 30, "{} nodes", map.nodes.len());
    assert!(map.nodes.iter().all(|n| n.odom.is_some() && n.map.is_some()));
    assert_eq!((images[0].width, images[0].height), (160, 120));
    // Node stamps are dt apart (the camera runs at 4 Hz: within one frame period), and the last
    // node is the log's last frame (the end of the drive), at most dt after the one before.
    let frames = navid::topomap_tools::camera_frames(&Bag::open(&bag).unwrap(), "/camera/image_raw").unwrap();
    let (ticks, last) = map.nodes.split_at(map.nodes.len() - 1);
    for w in ticks.windows(2) {
        assert!((w[1].stamp_s - w[0].stamp_s - 1.0).abs() < 0.26, "{} -> {}", w[0].stamp_s, w[1].stamp_s);
    }
    let end = frames.last().expect("frames").0;
    assert_eq!(last[0].stamp_s, end);
    assert!(end - ticks[ticks.len() - 1].stamp_s < 1.26);

    let mut core = TopomapCore::new(params).unwrap();
    let last_node = map.nodes.len() - 1;
    let mut trace = Vec::new();
    let mut declared_at = None;
    // The log ends the moment the expert comes within its tolerance, on the map's last node (the
    // goal image); a robot that arrives stands there, so its last view is seen for 2 s more.
    let (last_stamp, last_image) = frames.last().cloned().expect("frames");
    let standing = (1..=8).map(|k| (last_stamp + 0.25 * k as f64, last_image.clone()));
    for (stamp, img) in frames.iter().cloned().chain(standing) {
        let image = ReceivedImage {
            header: Header::new(navid_msgs::builtin_interfaces::Time::from_secs_f64(stamp), "camera_optical_frame"),
            pixels: PixelBuffer::new(img.width, img.height, PixelEncoding::Rgb8, img.rgb).unwrap(),
        };
        for out in core.on_image(&image).into_iter().flatten() {
            let l = out.localisation;
            assert!(l.subgoal >= l.closest && l.subgoal <= l.closest + 1, "{l:?}");
            if out.goal_just_reached {
                declared_at = Some(trace.len());
            }
            trace.push(l.closest);
        }
    }
    // Arrival (the goal node closest for `arrival_frames` frames under `arrival_threshold`) is
    // declared at the end of the drive, not before.
    let declared_at = declared_at.unwrap_or_else(|| panic!("arrival declared at the end of the route: {trace:?}"));
    assert!(declared_at + 12 >= trace.len(), "declared at frame {declared_at} of {}", trace.len());
    eprintln!("closest node per frame: {trace:?}");
    assert!(trace.len() + 10 >= frames.len(), "most frames localise");
    let backward_steps = trace.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(backward_steps <= 3, "the localisation flickers back {backward_steps} times: {trace:?}");
    let end = *trace.last().unwrap();
    assert!(end + 2 >= last_node, "ended at node {end} of {last_node}: {trace:?}");
}

/// The episode's camera frames with the true pose at each (the last /sim/pose at or before it).
fn frames_with_poses(bag: &Path) -> Vec<(ReceivedImage, navid_msgs::geometry_msgs::PoseStamped)> {
    use navid_msgs::geometry_msgs::PoseStamped;
    let opened = Bag::open(bag).unwrap();
    let mut poses: Vec<PoseStamped> = Vec::new();
    opened.scan(|channel, msg| {
        if channel.topic == "/sim/pose" {
            poses.push(navid_msgs::cdr::from_cdr(msg.data).unwrap());
        }
    });
    poses.sort_by(|a, b| a.header.stamp.to_secs_f64().total_cmp(&b.header.stamp.to_secs_f64()));
    let frames = navid::topomap_tools::camera_frames(&opened, "/camera/image_raw").unwrap();
    frames
        .into_iter()
        .map(|(stamp, img)| {
            let i = poses.partition_point(|p| p.header.stamp.to_secs_f64() <= stamp).saturating_sub(1);
            let image = ReceivedImage {
                header: Header::new(navid_msgs::builtin_interfaces::Time::from_secs_f64(stamp), "camera_optical_frame"),
                pixels: PixelBuffer::new(img.width, img.height, PixelEncoding::Rgb8, img.rgb).unwrap(),
            };
            (image, poses[i].clone())
        })
        .collect()
}

/// What a topomap_node receives from the episode: camera frames, the true pose and odometry.
#[derive(Clone)]
enum Input {
    Frame(ReceivedImage),
    TruePose(navid_msgs::geometry_msgs::PoseStamped),
    Odometry(Box<navid_msgs::nav_msgs::Odometry>),
}

impl Input {
    fn stamp(&self) -> f64 {
        match self {
            Input::Frame(i) => i.header.stamp.to_secs_f64(),
            Input::TruePose(p) => p.header.stamp.to_secs_f64(),
            Input::Odometry(o) => o.header.stamp.to_secs_f64(),
        }
    }
}

/// The episode's frames, true poses and odometry in stamp order, each pose before a frame of
/// the same stamp; poses arrive `pose_delay_s` late (after the frames of that time).
fn episode_inputs(bag: &Path, pose_delay_s: f64) -> Vec<Input> {
    let opened = Bag::open(bag).unwrap();
    let mut inputs: Vec<(f64, Input)> = Vec::new();
    opened.scan(|channel, msg| {
        let input = match channel.topic.as_str() {
            "/sim/pose" => Input::TruePose(navid_msgs::cdr::from_cdr(msg.data).unwrap()),
            "/odom" => Input::Odometry(Box::new(navid_msgs::cdr::from_cdr(msg.data).unwrap())),
            _ => return,
        };
        inputs.push((input.stamp() + pose_delay_s, input));
    });
    for (image, _) in frames_with_poses(bag) {
        // A frame sorts after a pose of its own time: the sort is stable and frames come last.
        inputs.push((image.header.stamp.to_secs_f64(), Input::Frame(image)));
    }
    inputs.sort_by(|a, b| a.0.total_cmp(&b.0));
    inputs.into_iter().map(|(_, i)| i).collect()
}

/// Feeds the inputs to a core; each result with the index of its frame (by stamp order).
fn localise_inputs(
    core: &mut TopomapCore,
    inputs: &[Input],
) -> Vec<(usize, Result<navid_topomap_node::TopomapOutput, navid_topomap_node::Skip>)> {
    let mut frame_stamps: Vec<i64> = inputs
        .iter()
        .filter_map(|i| match i {
            Input::Frame(image) => Some(image.header.stamp.to_nanos()),
            _ => None,
        })
        .collect();
    frame_stamps.sort_unstable();
    let mut results = Vec::new();
    let mut frames_in = 0;
    for input in inputs {
        let released = match input {
            Input::Frame(image) => {
                frames_in += 1;
                core.on_image(image)
            }
            Input::TruePose(p) => core.on_true_pose(p),
            Input::Odometry(o) => core.on_odom(o),
        };
        for r in released {
            // A result carries its frame's stamp; a skip belongs to the oldest frame not yet out.
            let index = match &r {
                Ok(out) => frame_stamps.binary_search(&out.stamp_ns).expect("a frame's stamp"),
                Err(_) => results.len(),
            };
            results.push((index, r));
        }
        assert!(results.len() <= frames_in, "a result without its frame");
    }
    results
}

#[test]
fn the_true_pose_oracle_walks_the_route_and_a_robot_started_far_off_relocalises() {
    let (bag, _dir, map, base) = bundled_map();
    let last_node = map.nodes.len() - 1;
    let frames = frames_with_poses(&bag);

    // The oracle: the node nearest the true pose, the next as subgoal; no frame before a pose.
    let oracle_params = TopomapParams { subgoal_source: navid_topomap_node::SubgoalSource::TruePose, ..base.clone() };
    // Frames wait for a pose at their stamp; with none at all, the oldest is skipped once three wait.
    let mut blind = TopomapCore::new(oracle_params.clone()).unwrap();
    assert!(blind.on_image(&frames[0].0).is_empty() && blind.on_image(&frames[1].0).is_empty());
    assert!(matches!(blind.on_image(&frames[2].0)[..], [Err(navid_topomap_node::Skip::NoTruePose)]));
    let mut oracle = TopomapCore::new(oracle_params).unwrap();
    let results = localise_inputs(&mut oracle, &episode_inputs(&bag, 0.0));
    assert_eq!(results.len(), frames.len(), "every frame localised once");
    let mut trace = Vec::new();
    for (i, (index, result)) in results.into_iter().enumerate() {
        assert_eq!(index, i, "in stamp order");
        let l = result.unwrap().localisation;
        assert_eq!(l.subgoal, (l.closest + 1).min(last_node), "{l:?}");
        trace.push(l.closest);
    }
    assert!(trace.windows(2).all(|w| w[1] + 1 >= w[0]), "the expert's drive does not go back: {trace:?}");
    assert_eq!(*trace.last().unwrap(), last_node, "{trace:?}");

    // The robot in the middle of its drive north; the localiser started at the node farthest
    // from it (by the map poses, at the drive's end, facing west). With lost_distance it gives up
    // on the window and finds the true node; without, it stays far off. (The episode's first
    // frames face the way its last nodes do, so a kidnap from the start is not a clean test.)
    let from = 40;
    let pose_at = |f: usize| {
        let p = &frames[f].1.pose;
        [p.position.x, p.position.y, p.orientation.yaw()]
    };
    let node_poses: Vec<[f64; 3]> = map.nodes.iter().map(|n| n.map.expect("map poses")).collect();
    // Node indices by their distance from a pose, nearest first (the drive does not pass a
    // place twice, so position alone tells the nodes apart).
    let by_distance = |p: [f64; 3]| {
        let mut order: Vec<usize> = (0..node_poses.len()).collect();
        order.sort_by(|&a, &b| {
            let d = |i: usize| (node_poses[i][0] - p[0]).hypot(node_poses[i][1] - p[1]);
            d(a).total_cmp(&d(b))
        });
        order
    };
    let far_node = *by_distance(pose_at(from)).last().unwrap();
    let kidnapped = |lost_distance: f64| {
        let params = TopomapParams { start_node: far_node as i64, lost_distance, lost_frames: 3, ..base.clone() };
        let mut core = TopomapCore::new(params).unwrap();
        let closest: Vec<usize> = frames[from..from + 16]
            .iter()
            .flat_map(|(image, _)| core.on_image(image))
            .filter_map(Result::ok)
            .map(|o| o.localisation.closest)
            .collect();
        (closest, core.status("test").values.iter().find(|v| v.key == "relocalisations").map(|v| v.value.clone()))
    };
    // The node nearest the robot at the last frame.
    let truth = by_distance(pose_at(from + 15))[0];
    assert!(far_node >= truth + 10, "the kidnap must be far: node {far_node}, truth {truth}");
    let (relocalised, count) = kidnapped(8.0);
    assert!(relocalised.last().unwrap().abs_diff(truth) <= 3, "relocalised near node {truth}: {relocalised:?}");
    assert_eq!(count.as_deref(), Some("1"), "{relocalised:?}");
    let (lost, count) = kidnapped(0.0);
    assert!(*lost.last().unwrap() + 4 >= far_node, "without relocalisation it stays lost: {lost:?}");
    assert_eq!(count.as_deref(), Some("0"));
}

/// Every topomap_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values:
/// each is refused by name, or the node's core loads the map and localises a few frames.
#[test]
fn every_bad_parameter_is_refused_by_name_or_the_node_still_localises() {
    let (bag, _dir, _map, base) = bundled_map();
    let images: Vec<ReceivedImage> = frames_with_poses(&bag).into_iter().take(4).map(|(image, _)| image).collect();
    let overrides = vec![("topomap".to_string(), base.topomap.clone()), ("model".to_string(), base.model.clone())];
    let localise = move |params: TopomapParams| -> Result<(), String> {
        let mut core = TopomapCore::new(params).map_err(|e| e.to_string())?;
        for image in &images {
            // A frame may be skipped with a reason (the oracle waits for a true pose); no panic.
            let _ = core.on_image(image);
        }
        Ok(())
    };
    let (problems, refused, ran) =
        navid_ros::param_fuzz::fuzz::<TopomapParams, _>(&overrides, std::time::Duration::from_secs(30), localise);
    eprintln!("{refused} refused by name, {ran} accepted and localised");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}

/// The bundled episode starts by turning in place (its first nodes share one position). Walked
/// by the oracle, topomap_node sends the route's bearing from each turning node as the closest
/// node changes (`navid_core::map_turn::map_turn_at` on the nodes' odometry poses), 0 once the
/// drive moves on, and nothing while the bearing stays the same; with `publish_every_frame`
/// every frame gets one, stamped like it, in base_link.
#[test]
fn turn_goals_give_the_routes_bearing_where_the_map_turns_in_place() {
    use navid_topomap_node::{map_turn_at, MapTurnConfig};
    let (bag, _dir, map, base) = bundled_map();
    let frames = frames_with_poses(&bag);
    let inputs = episode_inputs(&bag, 0.0);
    let odom: Vec<[f64; 3]> = map.nodes.iter().map(|n| n.odom.expect("odometry poses")).collect();
    let last = odom.len() - 1;
    let start_turn = map_turn_at(&odom, 0, last, &MapTurnConfig::default()).expect("the drive starts turning in place");
    assert!(start_turn.abs() > 1.0, "a large turn at the start: {start_turn}");

    let walk = |every_frame: bool| {
        let params = TopomapParams {
            subgoal_source: navid_topomap_node::SubgoalSource::TruePose,
            publish_every_frame: every_frame,
            ..base.clone()
        };
        let mut core = TopomapCore::new(params).unwrap();
        let mut sent = Vec::new();
        for (index, out) in localise_inputs(&mut core, &inputs) {
            let out = out.unwrap();
            if let Some(turn) = out.turn_goal {
                assert_eq!(turn.header.frame_id, "base_link");
                assert_eq!(turn.header.stamp, frames[index].0.header.stamp);
                sent.push((out.localisation.closest, turn.pose.orientation.yaw()));
            }
        }
        sent
    };
    let changes = walk(false);
    assert!((changes[0].1 - start_turn).abs() < 1e-6, "the first frame, at node 0: {changes:?}");
    for (closest, bearing) in &changes {
        let expected = map_turn_at(&odom, *closest, last, &MapTurnConfig::default()).unwrap_or(0.0);
        assert!((bearing - expected).abs() < 1e-6, "node {closest}: sent {bearing}, the map says {expected}");
    }
    assert!(changes.windows(2).all(|w| w[0].1 != w[1].1), "only changes are sent: {changes:?}");
    assert_eq!(changes.last().unwrap().1, 0.0, "the drive moves on: {changes:?}");
    assert!(changes.len() < 8, "{changes:?}");
    assert_eq!(walk(true).len(), frames.len(), "one per frame with publish_every_frame");
}

/// The odometry at each camera frame of the episode (the last /odom at or before it).
fn odometry_at_frames(
    bag: &Path,
    frames: &[(ReceivedImage, navid_msgs::geometry_msgs::PoseStamped)],
) -> Vec<navid_msgs::nav_msgs::Odometry> {
    let mut odom: Vec<navid_msgs::nav_msgs::Odometry> = Vec::new();
    Bag::open(bag).unwrap().scan(|channel, msg| {
        if channel.topic == "/odom" {
            odom.push(navid_msgs::cdr::from_cdr(msg.data).unwrap());
        }
    });
    odom.sort_by(|a, b| a.header.stamp.to_secs_f64().total_cmp(&b.header.stamp.to_secs_f64()));
    frames
        .iter()
        .map(|(image, _)| {
            let t = image.header.stamp.to_secs_f64();
            odom[odom.partition_point(|o| o.header.stamp.to_secs_f64() <= t).saturating_sub(1)].clone()
        })
        .collect()
}

/// `subgoal_source: odometry` on the bundled episode: no frame before odometry; then the closest
/// node is the true one (the oracle's, by the map poses) within one node on every frame,
/// arrival is declared on the drive's last frames, not before, and the goal node's odometry pose
/// goes to the planner as a point subgoal (`odometry.point_subgoals: final`) within the last
/// metre only.
#[test]
fn odometry_localisation_walks_the_route_with_the_true_pose_and_declares_arrival_at_its_end() {
    use navid_topomap_node::{Skip, SubgoalSource};
    let (bag, _dir, map, base) = bundled_map();
    let last_node = map.nodes.len() - 1;
    let frames = frames_with_poses(&bag);
    let odometry = odometry_at_frames(&bag, &frames);
    let mut oracle =
        TopomapCore::new(TopomapParams { subgoal_source: SubgoalSource::TruePose, ..base.clone() }).unwrap();
    // The distance head as a check (off by default): along a clean drive it never calls the robot lost.
    let odometry_config = navid_topomap_node::OdometryLocaliserConfig { lost_distance: 10.0, ..Default::default() };
    let params = TopomapParams { subgoal_source: SubgoalSource::Odometry, odometry: odometry_config, ..base };
    let mut blind = TopomapCore::new(params.clone()).unwrap();
    let _ = (blind.on_image(&frames[0].0), blind.on_image(&frames[1].0));
    assert!(matches!(blind.on_image(&frames[2].0)[..], [Err(Skip::NoOdometry)]), "no odometry, no localisation");
    let inputs = episode_inputs(&bag, 0.0);
    let truths: Vec<usize> =
        localise_inputs(&mut oracle, &inputs).into_iter().map(|(_, out)| out.unwrap().localisation.closest).collect();
    let mut core = TopomapCore::new(params).unwrap();
    let mut declared_at = None;
    let goal_odom = map.nodes[last_node].odom.expect("odometry poses");
    let mut sent: Vec<(usize, usize)> = Vec::new();
    let results = localise_inputs(&mut core, &inputs);
    assert_eq!(results.len(), frames.len(), "every frame localised once");
    for (i, out) in results {
        let (truth, odom) = (truths[i], &odometry[i]);
        let out = out.unwrap();
        let l = out.localisation;
        assert!(l.closest.abs_diff(truth) <= 1, "frame {i}: node {} against the true {truth}", l.closest);
        assert_eq!(l.subgoal, (l.closest + 1).min(last_node));
        if out.goal_just_reached {
            declared_at = Some(i);
        }
        if let Some(path) = &out.subgoal_path {
            assert_eq!(path.header.frame_id, "odom");
            for p in &path.poses {
                let (x, y) = (p.pose.position.x, p.pose.position.y);
                assert!(
                    (x - goal_odom[0]).hypot(y - goal_odom[1]) < 1e-6,
                    "frame {i}: ({x}, {y}) is not the goal node"
                );
                let here = &odom.pose.pose.position;
                // (`here` is the odometry at or before the frame, up to 0.1 s older than its own.)
                assert!((x - here.x).hypot(y - here.y) <= 1.05, "frame {i}: sent farther than 1 m out");
            }
            sent.push((i, path.poses.len()));
        }
    }
    assert_eq!(sent.first(), Some(&(0, 0)), "the first frame says: no point subgoal");
    let point_frames: Vec<usize> = sent.iter().filter(|s| s.1 == 1).map(|s| s.0).collect();
    assert!(!point_frames.is_empty() && point_frames[0] + 12 >= frames.len(), "sent on {point_frames:?}");
    let declared_at = declared_at.expect("arrival declared at the end of the drive");
    assert!(declared_at + 4 >= frames.len(), "declared at frame {declared_at} of {}", frames.len());
    let relocalisations =
        core.status("test").values.iter().find(|v| v.key == "relocalisations").map(|v| v.value.clone());
    assert_eq!(relocalisations.as_deref(), Some("0"), "the distance head agrees with odometry along the drive");
}

/// A map without odometry poses (built from a log without /odom) is refused by the default
/// odometry localisation with a message that names the way out, and loads with the distance head.
#[test]
fn a_map_without_odometry_needs_the_distance_head() {
    use navid_topomap_node::SubgoalSource;
    let (_bag, dir, mut map, base) = bundled_map();
    let (_, images) = TopoMap::load(dir.path()).unwrap();
    for node in &mut map.nodes {
        node.odom = None;
    }
    let bare = tempfile::tempdir().unwrap();
    map.save(bare.path(), &images).unwrap();
    let params = TopomapParams { topomap: bare.path().display().to_string(), ..base };
    let refused = TopomapCore::new(TopomapParams { subgoal_source: SubgoalSource::Odometry, ..params.clone() });
    let message = refused.err().expect("refused").to_string();
    assert!(message.contains("odometry pose") && message.contains("subgoal_source: distance_head"), "{message}");
    assert!(TopomapCore::new(TopomapParams { subgoal_source: SubgoalSource::DistanceHead, ..params }).is_ok());
}

/// Frames and odometry travel on separate topics, so which arrives first differs from run to
/// run: a frame is localised with the odometry at its own stamp, waiting for it, and the results
/// are the same whether odometry comes before its frames or 0.3 s after them. Odometry that
/// lags by more than two frames is used late (and counted) rather than holding frames forever.
#[test]
fn localisation_does_not_depend_on_whether_odometry_or_the_frame_arrives_first() {
    use navid_topomap_node::SubgoalSource;
    let (bag, _dir, _map, base) = bundled_map();
    let params = TopomapParams { subgoal_source: SubgoalSource::Odometry, ..base };
    let run = |delay: f64| {
        let mut core = TopomapCore::new(params.clone()).unwrap();
        let outputs: Vec<(usize, usize, usize, Vec<[f64; 2]>)> =
            localise_inputs(&mut core, &episode_inputs(&bag, delay))
                .into_iter()
                .filter_map(|(i, out)| {
                    // Odometry three frames behind: the first frames go out before any arrives.
                    let out = out.map_err(|e| assert!(delay > 0.5, "frame {i}: {e}")).ok()?;
                    let path = out
                        .subgoal_path
                        .map(|p| p.poses.iter().map(|q| [q.pose.position.x, q.pose.position.y]).collect());
                    Some((i, out.localisation.closest, out.localisation.subgoal, path.unwrap_or_default()))
                })
                .collect();
        let late =
            core.status("test").values.iter().find(|v| v.key == "frames_with_late_pose").map(|v| v.value.clone());
        (outputs, late)
    };
    let (first, late) = run(0.0);
    assert_eq!(late.as_deref(), Some("0"));
    let (after, late) = run(0.3);
    assert_eq!(late.as_deref(), Some("0"), "two frames may wait");
    assert_eq!(first.len(), after.len());
    assert!(first == after, "odometry 0.3 s late changed the localisation");
    let (_, late) = run(0.8);
    let late: usize = late.expect("counted").parse().unwrap();
    assert!(late > 100, "odometry three frames behind: frames go out with the newest pose ({late})");
}
