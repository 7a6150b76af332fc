//! replay_node and record_node over DDS: a rosbags-written bag replayed and recorded back keeps
//! its topics, types, counts, per-topic order and payload bytes (a type navid does not know
//! included); a recorder killed hard leaves a readable file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use navid_bag::Bag;
use navid_e2e::{bin, ros_command, signal, wait_with_timeout};

fn python_ready() -> bool {
    let ok = Command::new("python3").args(["-c", "import rosbags.rosbag2"]).output().is_ok_and(|o| o.status.success());
    if !ok {
        assert!(std::env::var("CI").is_err(), "CI=true requires rosbags (tests/requirements.txt)");
    }
    ok
}

fn rosbags_bag(dir: &Path) -> PathBuf {
    let tools = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("interop/rosbag_tools.py");
    let out = Command::new("python3").arg(tools).arg("write-rosbags").arg(dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    PathBuf::from(String::from_utf8(out.stdout).unwrap().trim())
}

/// Per topic: type and payloads in order.
fn contents(path: &Path) -> BTreeMap<String, (String, Vec<Vec<u8>>)> {
    let bag = Bag::open(path).unwrap();
    let mut out: BTreeMap<String, (String, Vec<Vec<u8>>)> = BTreeMap::new();
    let report = bag.scan(|ch, m| {
        out.entry(ch.topic.clone()).or_insert_with(|| (ch.type_name().to_string(), Vec::new())).1.push(m.data.to_vec());
    });
    assert!(report.damage.is_empty(), "{}: {:?}", path.display(), report.damage);
    out
}

fn recorder(output: &Path, domain: u16, topics: &str) -> Child {
    ros_command(&bin("record_node"), domain)
        .args(["--ros-args", "-p", &format!("output:={}", output.display()), "-p", &format!("topics:={topics}")])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn replayed_and_recorded_bag_keeps_every_payload_byte() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let source = rosbags_bag(dir.path());
    let output = dir.path().join("recorded.mcap");
    let mut rec = recorder(&output, 31, "[/camera/image_raw, /odom, /blob]");
    std::thread::sleep(Duration::from_millis(500));
    let replay = ros_command(&bin("replay_node"), 31)
        .args(["--ros-args", "-p", &format!("bag:={}", source.display()), "-p", "wait_for_subscribers_s:=5.0"])
        .output()
        .unwrap();
    assert!(replay.status.success(), "{}", String::from_utf8_lossy(&replay.stderr));
    std::thread::sleep(Duration::from_millis(800));
    signal(&rec, libc::SIGINT);
    let status = wait_with_timeout(&mut rec, Duration::from_secs(20), "record_node");
    let log = std::io::read_to_string(rec.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{log}");

    let (expected, got) = (contents(&source), contents(&output));
    assert_eq!(got.keys().collect::<Vec<_>>(), expected.keys().collect::<Vec<_>>());
    for (topic, (ros_type, payloads)) in &expected {
        let (got_type, got_payloads) = &got[topic];
        assert_eq!(got_type, ros_type, "{topic}");
        assert_eq!(got_payloads.len(), payloads.len(), "{topic}");
        // Byte for byte, in order; CDR may end in up to 3 bytes of alignment padding.
        for (i, (a, b)) in payloads.iter().zip(got_payloads).enumerate() {
            let trimmed = |v: &Vec<u8>| v.len() - v.iter().rev().take(3).take_while(|&&x| x == 0).count();
            assert_eq!(&a[..trimmed(a)], &b[..trimmed(b)], "{topic} message {i}");
        }
    }
}

#[test]
fn recorder_killed_hard_leaves_every_flushed_message_readable() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("killed.mcap");
    let mut rec = recorder(&output, 32, "[/probe/image]");
    let mut camera = ros_command(&bin("image_probe"), 32)
        .args(["--ros-args", "-p", "width:=160", "-p", "height:=120", "-p", "rate_hz:=20.0", "-p", "duration_s:=30.0"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(5));
    signal(&rec, libc::SIGKILL);
    wait_with_timeout(&mut rec, Duration::from_secs(5), "killed recorder");
    signal(&camera, libc::SIGINT);
    wait_with_timeout(&mut camera, Duration::from_secs(15), "camera");

    let bag = Bag::open(&output).unwrap();
    let (report, messages) = bag.read_messages();
    // Flushed every second: several seconds of 20 Hz frames survive; only the file's end is missing.
    assert!(messages.len() >= 30, "only {} messages survived", messages.len());
    assert!(!report.has_footer);
    assert!(
        report.damage.iter().all(|d| d.what.contains("without a footer") || d.what.contains("truncated")),
        "{:?}",
        report.damage
    );
    let recovered = dir.path().join("recovered.mcap");
    let out = Command::new(bin("navid")).args(["bag", "recover"]).arg(&output).arg(&recovered).output().unwrap();
    // 3: a complete log written, the unfinished end skipped.
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let (report, again) = Bag::open(&recovered).unwrap().read_messages();
    assert!(report.damage.is_empty() && report.has_summary);
    assert_eq!(again.len(), messages.len());
}

#[test]
fn a_bag_cut_mid_chunk_replays_every_complete_message_and_fails_loudly() {
    use navid_bag::{BagWriter, WriterOptions};
    use navid_msgs::nav_msgs::Odometry;

    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let mut w = BagWriter::create(&full, &WriterOptions { chunk_size: 4096, ..WriterOptions::default() }).unwrap();
    let odom = w.add_channel_for::<Odometry>("/odom", &[]).unwrap();
    for i in 0..200u64 {
        let mut o = Odometry::default();
        o.header.stamp = navid_msgs::builtin_interfaces::Time::from_nanos(i as i64 * 10_000_000);
        o.pose.pose.position.x = i as f64;
        w.write(odom, i * 10_000_000, i * 10_000_000, &o).unwrap();
    }
    w.finish().unwrap();
    // Cut in the middle of the file: in the middle of some chunk.
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let intact = Bag::open(&cut).unwrap().read_messages().1.len();
    assert!(intact > 0 && intact < 200);

    let output = dir.path().join("recorded.mcap");
    let mut rec = recorder(&output, 36, "[/odom]");
    std::thread::sleep(Duration::from_millis(500));
    let replay = ros_command(&bin("replay_node"), 36)
        .args([
            "--ros-args",
            "-p",
            &format!("bag:={}", cut.display()),
            "-p",
            "as_fast_as_possible:=true",
            "-p",
            "wait_for_subscribers_s:=5.0",
        ])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&replay.stderr);
    assert_eq!(replay.status.code(), Some(1), "damage makes the replay fail: {log}");
    assert!(log.contains("runs past the end of the file"), "{log}");
    assert!(log.contains(&format!("replayed {intact} messages")), "{log}");
    std::thread::sleep(Duration::from_millis(800));
    signal(&rec, libc::SIGINT);
    wait_with_timeout(&mut rec, Duration::from_secs(20), "record_node");
    assert_eq!(Bag::open(&output).unwrap().read_messages().1.len(), intact);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn publish_clock_drives_a_sim_time_node_to_bag_time() {
    use navid_ros::context::DdsEnvironment;
    use navid_ros::{NoParameters, RosNode, StartOptions};

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clocked.mcap");
    let mut w = navid_bag::BagWriter::create(&path, &navid_bag::WriterOptions::default()).unwrap();
    let ch = w.add_channel_for::<navid_msgs::std_msgs::String>("/chatter", &[]).unwrap();
    // Bag time runs from 1000 s to 1003 s.
    for i in 0..31u64 {
        let t = 1_000_000_000_000 + i * 100_000_000;
        w.write(ch, t, t, &navid_msgs::std_msgs::String { data: i.to_string() }).unwrap();
    }
    w.finish().unwrap();

    let node = RosNode::<NoParameters>::start(
        vec!["--ros-args".into(), "-p".into(), "use_sim_time:=true".into()],
        StartOptions::in_process("sim_timed", DdsEnvironment { domain_id: 37, localhost_only: true }),
    )
    .unwrap();
    let mut replay = ros_command(&bin("replay_node"), 37)
        .args([
            "--ros-args",
            "-p",
            &format!("bag:={}", path.display()),
            "-p",
            "publish_clock:=true",
            "-p",
            "wait_for_subscribers_s:=2.0",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let reached = tokio::time::timeout(Duration::from_secs(30), async {
        while node.now().sec < 1002 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    let now = node.now();
    let status =
        tokio::task::spawn_blocking(move || wait_with_timeout(&mut replay, Duration::from_secs(30), "replay_node"))
            .await
            .unwrap();
    assert!(status.success());
    assert!(reached.is_ok(), "sim time stayed at {now:?}");
    assert!(now.sec >= 1002 && now.sec <= 1004, "{now:?}");
}
