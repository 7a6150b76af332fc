//! MCAP interoperability: a bag written by PyPI `rosbags` reads in navid (`navid bag info`
//! prints its topics and counts), and bags navid writes decode in `rosbags` and in the PyPI
//! `mcap` reader with `mcap-ros2-support`.
//!
//! Skipped when the Python packages are missing, except in CI (`CI=true`).

use std::path::{Path, PathBuf};
use std::process::Command;

use navid_bag::{Bag, BagWriter, OfferedQos, WriterOptions};
use navid_e2e::bin;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::Header;

fn tools() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("interop/rosbag_tools.py")
}

fn python_ready() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import rosbags.highlevel, mcap.reader, mcap_ros2.decoder"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var("CI").is_err(),
            "CI=true requires rosbags, mcap and mcap-ros2-support (tests/requirements.txt)"
        );
        eprintln!("Python bag tools missing: skipping");
    }
    ok
}

fn run_tool(mode: &str, arg: &Path) -> String {
    let out = Command::new("python3").arg(tools()).arg(mode).arg(arg).output().unwrap();
    assert!(out.status.success(), "{mode}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn rosbags_written_bag_reads_in_navid() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = PathBuf::from(run_tool("write-rosbags", dir.path()).trim());

    let info = Command::new(bin("navid")).args(["bag", "info"]).arg(&file).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{text}{}", String::from_utf8_lossy(&info.stderr));
    assert!(text.contains("Messages:          45"), "{text}");
    for line in [
        "Topic: /blob             | Type: navid_test_msgs/msg/Blob | Count: 5 |",
        "Topic: /camera/image_raw | Type: sensor_msgs/msg/Image | Count: 10 |",
        "Topic: /odom             | Type: nav_msgs/msg/Odometry | Count: 30 | Frequency: 10.00 Hz",
    ] {
        assert!(text.contains(line), "{line} in\n{text}");
    }

    let (report, messages) = Bag::open(&file).unwrap().read_messages();
    assert!(report.damage.is_empty(), "{:?}", report.damage);
    let channel = |topic: &str| report.channels.values().find(|c| c.topic == topic).unwrap().id;
    let images: Vec<Image> = messages
        .iter()
        .filter(|m| m.channel_id == channel("/camera/image_raw"))
        .map(|m| navid_msgs::cdr::from_cdr(&m.data).unwrap())
        .collect();
    assert_eq!(images.len(), 10);
    for (k, img) in images.iter().enumerate() {
        let pixels = img.to_pixel_buffer().unwrap();
        assert_eq!((pixels.width, pixels.height), (4, 3));
        assert_eq!(pixels.data, (0..36).map(|j| ((k + j) % 256) as u8).collect::<Vec<_>>());
    }
    let xs: Vec<f64> = messages
        .iter()
        .filter(|m| m.channel_id == channel("/odom"))
        .map(|m| navid_msgs::cdr::from_cdr::<Odometry>(&m.data).unwrap().pose.pose.position.x)
        .collect();
    assert_eq!(xs, (0..30).map(f64::from).collect::<Vec<_>>());
}

#[test]
fn navid_written_bag_decodes_in_rosbags_and_mcap_ros2() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("navid.mcap");
    let mut w = BagWriter::create(&file, &WriterOptions::default()).unwrap();
    let cam = w.add_channel_for::<Image>("/camera/image_raw", &[OfferedQos::default()]).unwrap();
    let odom = w.add_channel_for::<Odometry>("/odom", &[]).unwrap();
    for i in 0..30u64 {
        let t = 1_700_000_000_000_000_000 + i * 100_000_000;
        let header = Header::new(Time::from_nanos(t as i64), "camera_link");
        if i % 3 == 0 {
            let k = (i / 3) as u8;
            let img = Image {
                header: header.clone(),
                height: 3,
                width: 4,
                encoding: "rgb8".into(),
                step: 12,
                data: (0..36).map(|j| k + j).collect(),
                ..Image::default()
            };
            w.write(cam, t, t, &img).unwrap();
        }
        let mut o = Odometry { header, child_frame_id: "base_link".into(), ..Odometry::default() };
        o.pose.pose.position.x = i as f64;
        w.write(odom, t, t, &o).unwrap();
    }
    w.finish().unwrap();

    for mode in ["read-rosbags", "read-mcap"] {
        let result: serde_json::Value = serde_json::from_str(&run_tool(mode, &file)).unwrap();
        assert_eq!(result["counts"], serde_json::json!({"/camera/image_raw": 10, "/odom": 30}), "{mode}");
        assert_eq!(result["types"]["/odom"], "nav_msgs/msg/Odometry", "{mode}");
        let checks = &result["checks"];
        if mode == "read-rosbags" {
            assert_eq!(checks[2], serde_json::json!({"width": 4, "height": 3, "first": 2}));
        } else {
            assert_eq!(checks[1], serde_json::json!({"x": 1.0, "child": "base_link"}));
        }
    }
}

#[test]
fn bundled_sim_bag_decodes_in_rosbags_and_mcap_ros2() {
    if !python_ready() {
        return;
    }
    let bag = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../bags/sim_indoor_episode.mcap");
    for mode in ["read-rosbags", "read-mcap"] {
        let result: serde_json::Value = serde_json::from_str(&run_tool(mode, &bag)).unwrap();
        let counts = &result["counts"];
        assert_eq!(counts["/camera/image_raw/compressed"], counts["/sim/depth"], "{mode}");
        assert!(counts["/odom"].as_u64().unwrap_or(0) > 300, "{mode}: {counts}");
        assert_eq!(result["types"]["/sim/depth"], "sensor_msgs/msg/Image", "{mode}");
        assert_eq!(result["types"]["/tf_static"], "tf2_msgs/msg/TFMessage", "{mode}");
    }
}
