//! Two node processes over real DDS: 640x480 rgb8 images at 30 Hz for 10 s, reliable QoS,
//! every frame must arrive byte-identical and in order.

use std::process::Stdio;
use std::time::Duration;

use navid_e2e::{bin, ros_command, wait_with_timeout};
use navid_probe::ReceiveReport;

#[test]
fn vga_images_at_30_hz_arrive_complete_identical_and_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let report_path = dir.path().join("report.json");
    let probe = bin("image_probe");
    let domain = 11;
    let mut receiver = ros_command(&probe, domain)
        .args(["--ros-args", "-r", "__node:=receiver", "-p", "mode:=receive", "-p", "expected_count:=300"])
        .args(["-p", &format!("report_path:={}", report_path.display())])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let mut publisher = ros_command(&probe, domain)
        .args(["--ros-args", "-r", "__node:=camera", "-p", "mode:=publish"])
        .args(["-p", "width:=640", "-p", "height:=480", "-p", "rate_hz:=30.0", "-p", "duration_s:=10.0"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pub_status = wait_with_timeout(&mut publisher, Duration::from_secs(60), "publisher");
    let rx_status = wait_with_timeout(&mut receiver, Duration::from_secs(60), "receiver");
    let rx_log = std::io::read_to_string(receiver.stderr.take().unwrap()).unwrap();
    assert!(pub_status.success(), "publisher failed");
    let report: ReceiveReport = serde_json::from_str(
        &std::fs::read_to_string(&report_path).unwrap_or_else(|e| panic!("no report ({e}); receiver said:\n{rx_log}")),
    )
    .unwrap();
    assert_eq!(report.frame_bytes, 640 * 480 * 3);
    assert_eq!(report.received, 300, "{report:?}");
    assert_eq!((report.corrupt, report.out_of_order, report.missing), (0, 0, 0), "{report:?}");
    assert_eq!((report.first_seq, report.last_seq), (Some(0), Some(299)));
    assert!(rx_status.success(), "receiver judged the stream broken:\n{rx_log}");
}

#[test]
fn png_compressed_images_arrive_on_the_compressed_topic_intact() {
    let probe = bin("image_probe");
    let domain = 23;
    let small =
        ["-p", "width:=160", "-p", "height:=120", "-p", "transport:=compressed", "-p", "topic:=/camera/image_raw"];
    let mut receiver = ros_command(&probe, domain)
        .args(["--ros-args", "-p", "mode:=receive", "-p", "expected_count:=30"])
        .args(small)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let publisher = ros_command(&probe, domain)
        .args(["--ros-args", "-p", "mode:=publish", "-p", "duration_s:=1.0"])
        .args(small)
        .output()
        .unwrap();
    assert!(publisher.status.success(), "{}", String::from_utf8_lossy(&publisher.stderr));
    let status = wait_with_timeout(&mut receiver, Duration::from_secs(60), "receiver");
    let log = std::io::read_to_string(receiver.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{log}");
    assert!(log.contains("receiving on /camera/image_raw/compressed"), "{log}");
    assert!(log.contains("received 30 frames (0 corrupt, 0 out of order, 0 missing)"), "{log}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn undecodable_compressed_images_are_reported_not_fatal() {
    use navid_msgs::sensor_msgs::CompressedImage;
    use navid_ros::context::DdsEnvironment;
    use navid_ros::{qos, NoParameters, RosNode, StartOptions};

    let domain = 24;
    let mut receiver = ros_command(&bin("image_probe"), domain)
        .args(["--ros-args", "-p", "mode:=receive", "-p", "transport:=compressed", "-p", "expected_count:=5"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut sender = RosNode::<NoParameters>::start(
        vec![],
        StartOptions::in_process("garbage_camera", DdsEnvironment { domain_id: domain, localhost_only: true }),
    )
    .unwrap();
    let publisher = sender.publisher::<CompressedImage>("/probe/image/compressed", &qos::reliable(10)).unwrap();
    tokio::time::timeout(Duration::from_secs(30), publisher.wait_for_subscription(sender.inner())).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    for i in 0..5u8 {
        let bad = CompressedImage { format: "jpeg".into(), data: vec![0xFF, 0xD8, i, 0x13], ..Default::default() };
        publisher.publish(bad).unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let status = tokio::task::spawn_blocking(move || {
        let status = wait_with_timeout(&mut receiver, Duration::from_secs(60), "receiver");
        (status, std::io::read_to_string(receiver.stderr.take().unwrap()).unwrap())
    })
    .await
    .unwrap();
    let (status, log) = status;
    assert_eq!(status.code(), Some(1), "the stream was broken, so the probe fails:\n{log}");
    assert_eq!(
        log.matches("bad image on /probe/image/compressed: could not decode jpeg").count(),
        1,
        "warned once:\n{log}"
    );
    assert!(log.contains("received 5 frames (5 corrupt"), "{log}");
    assert!(!log.contains("panicked"), "{log}");
}
