//! Interoperability with Cyclone DDS, the middleware of rmw_cyclonedds (rclcpp/rclpy): a Python
//! peer on PyPI `cyclonedds` receives navid's sensor_msgs/Image and verifies every byte, then
//! publishes images that navid's probe verifies. Both stay on loopback with multicast off.
//!
//! Skipped when `python3 -c "import cyclonedds"` fails, except in CI (`CI=true`).

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use navid_e2e::{bin, ros_command, wait_with_timeout};

fn peer_script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("interop/cyclone_image_peer.py")
}

fn cyclone_available() -> bool {
    let ok =
        Command::new("python3").args(["-c", "import cyclonedds.domain"]).output().is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var("CI").is_err(),
            "CI=true requires the cyclonedds Python package (pip install cyclonedds)"
        );
        eprintln!("python3 cyclonedds not available: skipping");
    }
    ok
}

fn peer(mode: &str, domain: u16) -> Command {
    let mut cmd = Command::new("python3");
    cmd.arg(peer_script())
        .args([mode, "30", "/probe/image"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

const SMALL_IMAGE: [&str; 4] = ["-p", "width:=160", "-p", "height:=120"];

#[test]
fn navid_images_reach_a_cyclone_dds_peer_intact() {
    if !cyclone_available() {
        return;
    }
    let mut receiver = peer("receive", 21).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let publisher = ros_command(&bin("image_probe"), 21)
        .args(["--ros-args", "-p", "mode:=publish", "-p", "rate_hz:=10.0", "-p", "duration_s:=3.0"])
        .args(SMALL_IMAGE)
        .output()
        .unwrap();
    assert!(publisher.status.success(), "{}", String::from_utf8_lossy(&publisher.stderr));
    let status = wait_with_timeout(&mut receiver, Duration::from_secs(90), "cyclone receiver");
    let said = std::io::read_to_string(receiver.stdout.take().unwrap()).unwrap();
    assert!(status.success(), "cyclone peer: {said}");
    assert!(said.contains("received 30/30 frames, 0 corrupt, in order: True"), "{said}");
}

#[test]
fn cyclone_dds_images_reach_navid_intact() {
    if !cyclone_available() {
        return;
    }
    let mut receiver = ros_command(&bin("image_probe"), 22)
        .args(["--ros-args", "-p", "mode:=receive", "-p", "expected_count:=30", "-p", "duration_s:=3.0"])
        .args(SMALL_IMAGE)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let publisher = peer("publish", 22).output().unwrap();
    assert!(publisher.status.success(), "{}", String::from_utf8_lossy(&publisher.stderr));
    let status = wait_with_timeout(&mut receiver, Duration::from_secs(90), "navid receiver");
    let log = std::io::read_to_string(receiver.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{log}");
    assert!(log.contains("received 30 frames (0 corrupt, 0 out of order, 0 missing)"), "{log}");
}
