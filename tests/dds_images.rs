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
