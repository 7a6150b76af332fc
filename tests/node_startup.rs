//! A node gets what `--ros-args` says: `-r __node:=`, `-p`, `--params-file`; and a bad
//! configuration exits with code 2 and a one-line reason, before any DDS traffic.

use std::process::{Output, Stdio};

use navid_e2e::{bin, ros_command};

fn run_probe(args: &[&str], domain: u16) -> Output {
    ros_command(&bin("image_probe"), domain).args(args).stdin(Stdio::null()).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn node_name_params_and_params_file_all_apply() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("probe.yaml");
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    width: 320\n    rate_hz: 5.0\n/x:\n  ros__parameters:\n    height: 240\n    encoding: rgb8\n\
         /someone_else:\n  ros__parameters:\n    width: 1\n",
    )
    .unwrap();
    let out = run_probe(
        &[
            "--ros-args",
            "-r",
            "__node:=x",
            "-p",
            "encoding:=mono8",
            "-p",
            "mode:=receive",
            "-p",
            "duration_s:=0.2",
            "--params-file",
            file.to_str().unwrap(),
        ],
        12,
    );
    let log = stderr(&out);
    assert!(out.status.success(), "{log}");
    let line = log.lines().find(|l| l.contains("parameters:")).unwrap_or_else(|| panic!("no parameter line in\n{log}"));
    assert!(line.contains("[x]: parameters:"), "node name not applied: {line}");
    // -p wins over the params file, the file's node section wins over its /** section.
    for expected in ["encoding=mono8", "width=320", "height=240", "rate_hz=5.0", "mode=receive"] {
        assert!(line.split_whitespace().any(|w| w == expected), "{expected} missing in {line}");
    }
}

fn assert_config_error(args: &[&str], needle: &str) {
    let out = run_probe(args, 12);
    let log = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "exit code for {args:?}: {log}");
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 1, "one line expected, got:\n{log}");
    assert!(lines[0].contains(needle), "'{needle}' not in: {}", lines[0]);
}

#[test]
fn bad_configuration_exits_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.yaml");
    std::fs::write(&broken, "/**:\n  ros__parameters: {width: [1,\n").unwrap();
    assert_config_error(&["--ros-args", "--params-file", broken.to_str().unwrap()], "broken.yaml: not valid YAML");
    assert_config_error(
        &["--ros-args", "-p", "rate_hz:=-1.0"],
        "[image_probe]: parameter 'rate_hz' = '-1': must be in (0, 1000]",
    );
    assert_config_error(
        &["--ros-args", "-p", "width:=wide"],
        "parameter 'width' = 'wide': expected integer, got string",
    );
    assert_config_error(&["--ros-args", "-p", "colour:=red"], "parameter 'colour' is not a parameter of this node");
    assert_config_error(
        &["--ros-args", "-p", "mode:=teleport"],
        "parameter 'mode' = 'teleport': unknown variant `teleport`, expected `publish` or `receive`",
    );
    assert_config_error(&["--ros-args", "--params-file", "/no/such/file.yaml"], "/no/such/file.yaml");
    assert_config_error(&["--ros-args", "-r", "__node:=bad-name"], "invalid ROS name");
    assert_config_error(&["--ros-args", "--frobnicate"], "unknown argument '--frobnicate'");
}

#[test]
fn bad_domain_id_is_a_configuration_error() {
    let out = ros_command(&bin("image_probe"), 12).env("ROS_DOMAIN_ID", "999").output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("ROS_DOMAIN_ID='999'"));
}

#[test]
fn sigterm_stops_a_node_cleanly() {
    let mut child = ros_command(&bin("image_probe"), 12)
        .args(["--ros-args", "-r", "__node:=terminated", "-p", "mode:=receive", "-p", "duration_s:=120.0"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));
    navid_e2e::signal(&child, libc::SIGTERM);
    let status = navid_e2e::wait_with_timeout(&mut child, std::time::Duration::from_secs(15), "node after SIGTERM");
    let log = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{log}");
    assert!(log.contains("[terminated]: SIGTERM received, shutting down"), "{log}");
}

/// Every node process, given NaN for one of its double parameters, exits 2 within seconds with
/// one line naming the key, before it touches DDS (the cores' fuzz tests cover every value;
/// this is the process's own path: argument parsing, loading, the exit status).
#[test]
fn every_node_refuses_nan_by_name_and_exits_2() {
    use std::time::Duration;
    let cases = [
        ("depth_node", "max_depth_m"),
        ("costmap_node", "tsdf.voxel_m"),
        ("planner_node", "guidance.scale"),
        ("controller_node", "max_linear_mps"),
        ("topomap_node", "lost_distance"),
        ("sim_node", "camera_rate_hz"),
        ("record_node", "flush_period_s"),
        ("replay_node", "rate"),
        ("image_probe", "rate_hz"),
    ];
    for (exe, key) in cases {
        let mut child = ros_command(&bin(exe), 13)
            .args(["--ros-args", "-p", &format!("{key}:=.nan")])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{exe}: {e}"));
        let status = navid_e2e::wait_with_timeout(&mut child, Duration::from_secs(30), exe);
        let log = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
        assert_eq!(status.code(), Some(2), "{exe} {key}:=.nan: {log}");
        let lines: Vec<&str> = log.lines().collect();
        assert_eq!(lines.len(), 1, "{exe}: one line expected, got:\n{log}");
        assert!(lines[0].contains(&format!("'{key}'")), "{exe}: the key is not named: {}", lines[0]);
    }
}
