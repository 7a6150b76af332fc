//! `navid launch`: nodes as processes with prefixed output, required nodes, respawn, and a
//! clean stop on SIGINT.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use navid_e2e::{bin, bin_dir, ros_command, signal, wait_with_timeout};

fn launch_command(config: &Path, domain: u16) -> Command {
    let mut cmd = ros_command(&bin("navid"), domain);
    cmd.arg("launch").arg(config).env("NAVID_BIN_DIR", bin_dir()).stdin(Stdio::null());
    cmd
}

fn write_config(dir: &Path, text: &str) -> std::path::PathBuf {
    let path = dir.join("launch.yaml");
    std::fs::write(&path, text).unwrap();
    path
}

fn combined(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

#[test]
fn publisher_and_required_receiver_run_to_completion() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(
        dir.path(),
        "nodes:\n\
         - kind: probe\n  name: cam\n  params: {mode: publish, width: 160, height: 120, rate_hz: 20.0, duration_s: 60.0}\n  \
           remap: {/probe/image: /camera/image_raw}\n\
         - kind: probe\n  name: checker\n  required: true\n  \
           params: {mode: receive, topic: /camera/image_raw, width: 160, height: 120, expected_count: 20, duration_s: 5.0}\n",
    );
    let start = Instant::now();
    let out = launch_command(&cfg, 16).output().unwrap();
    let log = combined(&out);
    assert_eq!(out.status.code(), Some(0), "{log}");
    assert!(log.contains("[checker] [INFO]"), "checker output is prefixed:\n{log}");
    assert!(log.contains("[cam] [INFO]"), "cam output is prefixed:\n{log}");
    assert!(log.contains("received 20 frames (0 corrupt, 0 out of order, 0 missing)"), "{log}");
    // The publisher, stopped by SIGINT in the middle of its loop, exits cleanly.
    assert!(log.contains("cam: exited (exit code 0)"), "{log}");
    // The 60 s publisher was stopped when the required receiver finished.
    assert!(start.elapsed() < Duration::from_secs(45), "took {:?}", start.elapsed());
}

#[test]
fn failing_required_node_stops_everything_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(
        dir.path(),
        "nodes:\n\
         - kind: probe\n  name: long_runner\n  params: {mode: receive, duration_s: 120.0}\n\
         - kind: probe\n  name: broken\n  required: true\n  params: {rate_hz: -5.0}\n",
    );
    let start = Instant::now();
    let out = launch_command(&cfg, 17).output().unwrap();
    let log = combined(&out);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(log.contains("[broken] [FATAL]"), "{log}");
    assert!(log.contains("broken: exited (exit code 2)"), "{log}");
    assert!(
        log.contains("[launch] finished: required node broken failed (exit code 2); the others were stopped"),
        "the last line names the node that ended the launch:\n{log}"
    );
    assert!(start.elapsed() < Duration::from_secs(20), "long_runner was not stopped: {:?}", start.elapsed());
}

#[test]
fn sigint_stops_all_nodes_and_respawn_restarts_an_exited_one() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(
        dir.path(),
        "nodes:\n\
         - kind: probe\n  name: flapping\n  respawn: true\n  respawn_delay_s: 0.2\n  params: {mode: receive, duration_s: 0.3}\n\
         - kind: probe\n  name: steady\n  params: {mode: receive, duration_s: 120.0}\n",
    );
    let mut child = launch_command(&cfg, 18).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    // The launcher's lines as they come, so the test signals once two respawns happened (how
    // long they take depends on the machine's load) rather than after a fixed sleep.
    let stderr = child.stderr.take().unwrap();
    let lines = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let reader = {
        let lines = std::sync::Arc::clone(&lines);
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                let mut all = lines.lock().unwrap();
                all.push_str(&line);
                all.push('\n');
            }
        })
    };
    let respawns = || lines.lock().unwrap().matches("flapping: respawned").count();
    let deadline = Instant::now() + Duration::from_secs(60);
    while respawns() < 2 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    signal(&child, libc::SIGINT);
    let status = wait_with_timeout(&mut child, Duration::from_secs(20), "navid launch after SIGINT");
    reader.join().unwrap();
    let log = lines.lock().unwrap().clone();
    assert_eq!(status.code(), Some(130), "{log}");
    assert!(log.matches("flapping: respawned").count() >= 2, "{log}");
    assert!(log.contains("SIGINT received, shutting down") || log.contains("steady: exited"), "{log}");
    assert!(log.contains("steady: exited (exit code 0)"), "steady stopped cleanly:\n{log}");
}

#[test]
fn invalid_config_fails_before_starting_anything() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(dir.path(), "nodes:\n  - kind: probe\n  - kind: warp_drive\n");
    let out = launch_command(&cfg, 19).output().unwrap();
    let log = combined(&out);
    assert_eq!(out.status.code(), Some(1), "{log}");
    assert!(
        log.contains("nodes[1] (warp_drive): unknown node kind (known: controller, costmap, depth, planner, probe"),
        "{log}"
    );
    assert!(!log.contains("started"), "nothing may start:\n{log}");
}
