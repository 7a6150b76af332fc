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

#[test]
fn the_bundled_episode_localises_along_its_own_map() {
    let root = repo();
    let bag = root.join("bags/sim_indoor_episode.mcap");
    let dir = tempfile::tempdir().unwrap();
    let opts = navid::topomap_tools::BuildOptions { camera_topic: "/camera/image_raw", odom_topic: "/odom", dt_s: 1.0 };
    let map = navid::topomap_tools::build_from_bag(&bag, dir.path(), &opts).unwrap();
    let (loaded, images) = TopoMap::load(dir.path()).unwrap();
    assert_eq!(loaded, map);
    assert!(map.nodes.len() >= 30, "{} nodes", map.nodes.len());
    assert!(map.nodes.iter().all(|n| n.odom.is_some() && n.map.is_some()));
    assert_eq!((images[0].width, images[0].height), (160, 120));
    // Node stamps are dt apart (the camera runs at 4 Hz: within one frame period).
    for w in map.nodes.windows(2) {
        assert!((w[1].stamp_s - w[0].stamp_s - 1.0).abs() < 0.26, "{} -> {}", w[0].stamp_s, w[1].stamp_s);
    }

    let params = TopomapParams {
        topomap: dir.path().display().to_string(),
        model: root.join("models/navid_default").display().to_string(),
        ..Default::default()
    };
    let mut core = TopomapCore::new(params).unwrap();
    let frames = navid::topomap_tools::camera_frames(&Bag::open(&bag).unwrap(), "/camera/image_raw").unwrap();
    let last_node = map.nodes.len() - 1;
    let mut trace = Vec::new();
    for (stamp, img) in &frames {
        let image = ReceivedImage {
            header: Header::new(navid_msgs::builtin_interfaces::Time::from_secs_f64(*stamp), "camera_optical_frame"),
            pixels: PixelBuffer::new(img.width, img.height, PixelEncoding::Rgb8, img.rgb.clone()).unwrap(),
        };
        if let Ok(out) = core.on_image(&image) {
            let l = out.localisation;
            assert!(l.subgoal >= l.closest && l.subgoal <= l.closest + 1, "{l:?}");
            trace.push(l.closest);
        }
    }
    eprintln!("closest node per frame: {trace:?}");
    assert!(trace.len() + 10 >= frames.len(), "most frames localise");
    let backward_steps = trace.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(backward_steps <= 3, "the localisation flickers back {backward_steps} times: {trace:?}");
    let end = *trace.last().unwrap();
    assert!(end + 2 >= last_node, "ended at node {end} of {last_node}: {trace:?}");
}
