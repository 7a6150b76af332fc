//! Lockstep replay: replay -> node -> record gives byte-identical output on every run, and a
//! missing output is reported by name.

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Duration;

use navid_bag::{Bag, BagWriter, WriterOptions};
use navid_e2e::{bin, ros_command, signal, wait_with_timeout};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::Header;

const FRAMES: u64 = 25;

fn input_bag(path: &Path) {
    let mut w = BagWriter::create(path, &WriterOptions::default()).unwrap();
    let cam = w.add_channel_for::<Image>("/in", &[]).unwrap();
    for i in 0..FRAMES {
        let t = 1_000_000_000 + i * 250_000_000;
        let data = (0..8 * 6 * 3).map(|j| ((j as u64 * 31 + i * 17) % 251) as u8).collect();
        let img = Image {
            header: Header::new(Time::from_nanos(t as i64), "camera_link"),
            height: 6,
            width: 8,
            encoding: "rgb8".into(),
            step: 24,
            data,
            ..Image::default()
        };
        w.write(cam, t, t, &img).unwrap();
    }
    w.finish().unwrap();
}

fn spawn(exe: &str, domain: u16, args: &[String]) -> Child {
    ros_command(&bin(exe), domain).arg("--ros-args").args(args).stderr(Stdio::piped()).spawn().unwrap()
}

fn stop(mut child: Child, what: &str) -> String {
    signal(&child, libc::SIGINT);
    let status = wait_with_timeout(&mut child, Duration::from_secs(20), what);
    let log = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
    assert!(status.success(), "{what}: {log}");
    log
}

/// One lockstep run: returns the recorded /out payloads.
fn run_once(input: &Path, output: &Path, domain: u16) -> Vec<Vec<u8>> {
    let echo = spawn("stamp_echo", domain, &["-r".into(), "in:=/in".into(), "-r".into(), "out:=/out".into()]);
    let rec = spawn(
        "record_node",
        domain,
        &["-p".into(), format!("output:={}", output.display()), "-p".into(), "topics:=[/out]".into()],
    );
    std::thread::sleep(Duration::from_millis(500));
    let replay = ros_command(&bin("replay_node"), domain)
        .args([
            "--ros-args",
            "-p",
            &format!("bag:={}", input.display()),
            "-p",
            "lockstep_outputs:=[/out]",
            "-p",
            "wait_for_subscribers_s:=5.0",
        ])
        .output()
        .unwrap();
    assert!(replay.status.success(), "{}", String::from_utf8_lossy(&replay.stderr));
    std::thread::sleep(Duration::from_millis(500));
    stop(rec, "record_node");
    stop(echo, "stamp_echo");
    let (report, messages) = Bag::open(output).unwrap().read_messages();
    assert!(report.damage.is_empty());
    messages.into_iter().map(|m| m.data).collect()
}

#[test]
fn lockstep_replay_through_a_node_is_byte_identical_twice() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mcap");
    input_bag(&input);
    let first = run_once(&input, &dir.path().join("out1.mcap"), 33);
    let second = run_once(&input, &dir.path().join("out2.mcap"), 34);
    assert_eq!(first.len() as u64, FRAMES, "every input answered once");
    assert_eq!(first, second, "the two runs differ");
}

#[test]
fn a_missing_lockstep_output_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.mcap");
    input_bag(&input);
    // The node listens elsewhere: /out exists but never answers.
    let echo = spawn("stamp_echo", 35, &["-r".into(), "in:=/elsewhere".into(), "-r".into(), "out:=/out".into()]);
    std::thread::sleep(Duration::from_millis(300));
    let replay = ros_command(&bin("replay_node"), 35)
        .args(["--ros-args", "-p", &format!("bag:={}", input.display()), "-p", "lockstep_outputs:=[/out]"])
        .args(["-p", "lockstep_timeout_s:=1.0", "-p", "wait_for_subscribers_s:=0.5"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&replay.stderr);
    assert_eq!(replay.status.code(), Some(1), "{log}");
    assert!(log.contains("lockstep: no message stamped 1.000000000 on /out within 1 s of the input on /in"), "{log}");
    stop(echo, "stamp_echo");
}
