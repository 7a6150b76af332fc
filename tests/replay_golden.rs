//! The bundled sim log replayed through the whole planning stack over DDS: replay_node (lockstep:
//! each camera frame waits for the planner's answer on /plan/diagnostics) → depth_node (bundled
//! depth model, compressed camera) → costmap_node → planner_node (bundled policy, cost-guided, a
//! point goal in `map`) → controller_node (one command per plan) → record_node. Run twice: both
//! runs publish byte-identical /plan and /cmd_vel, and both match the golden file within a small
//! tolerance (float kernels may round differently on another CPU).
//!
//! Regenerate the golden file after an intended change:
//! `NAVID_UPDATE_GOLDEN=1 cargo test -p navid_e2e --test replay_golden`

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use navid_bag::Bag;
use navid_e2e::{bin, repo_root, ros_command, start_node, stop_node, PlanningStack};
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::TwistStamped;
use navid_msgs::nav_msgs::Path as PathMsg;
use serde::{Deserialize, Serialize};

/// Where the bundled episode ends, in `map`.
const GOAL: [f64; 2] = [10.69, 9.41];
const GOLDEN: &str = "tests/golden/replay_plans.json";
/// Metres for waypoints, m/s and rad/s for commands.
const TOLERANCE: f64 = 1e-3;

/// What the golden file keeps: every plan's stamp and waypoints, every command.
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Golden {
    plans: Vec<(i64, Vec<[f64; 2]>)>,
    commands: Vec<(i64, f64, f64)>,
}

struct Run {
    plan_bytes: Vec<Vec<u8>>,
    command_bytes: Vec<Vec<u8>>,
    golden: Golden,
}

fn replay(domain: u16, out: &Path) -> Run {
    let root = repo_root();
    let p = |s: &str| s.to_string();
    let recorder = start_node(
        "record_node",
        domain,
        &[
            format!("output:={}", out.display()),
            p("topics:=[/plan, /cmd_vel, /costmap/grid, /plan/diagnostics, /depth/image]"),
        ],
    );
    // The golden file was made with ONNX Runtime (tests/requirements.txt installs it); tract
    // differs by up to 1.3e-5 m, which can move a cost cell.
    // A replayed robot does not answer the commands: recoveries would react to motion (or the
    // lack of it) that no command caused, and a start scan would wait for a turn that never
    // comes.
    let stack = PlanningStack::start(
        domain,
        GOAL,
        "compressed",
        &["backend:=onnxruntime"],
        &["scan.enabled:=false"],
        &["recovery.enabled:=false"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    let replay = ros_command(&bin("replay_node"), domain)
        .args(["--ros-args", "-p", &format!("bag:={}", root.join("bags/sim_indoor_episode.mcap").display())])
        .args(["-p", "duration_s:=15.0", "-p", "wait_for_subscribers_s:=15.0", "-p", "lockstep_timeout_s:=15.0"])
        .args(["-p", "topics:=[/camera/image_raw/compressed, /camera/camera_info, /odom, /tf, /tf_static]"])
        .args(["-p", "lockstep_inputs:=[/camera/image_raw/compressed]", "-p", "lockstep_outputs:=[/plan/diagnostics]"])
        .output()
        .unwrap();
    let replay_log = String::from_utf8_lossy(&replay.stderr).to_string();
    std::thread::sleep(Duration::from_millis(500));
    let logs = stack.stop();
    stop_node(recorder, "record_node");
    assert!(replay.status.success(), "replay:\n{replay_log}\n{logs}\n{}", answered(out));

    let mut commands = Vec::new();
    let mut run = Run { plan_bytes: vec![], command_bytes: vec![], golden: Golden { plans: vec![], commands: vec![] } };
    Bag::open(out).unwrap().scan(|ch, m| match ch.topic.as_str() {
        "/plan" => {
            run.plan_bytes.push(m.data.to_vec());
            let path: PathMsg = from_cdr(m.data).unwrap();
            let waypoints = path.poses.iter().map(|p| [p.pose.position.x, p.pose.position.y]).collect();
            run.golden.plans.push((path.header.stamp.to_nanos(), waypoints));
        }
        "/cmd_vel" => commands.push(m.data.to_vec()),
        _ => {}
    });
    // The shutdown stop carries the wall clock, not a plan's stamp: not part of the run.
    for data in commands {
        let t: TwistStamped = from_cdr(&data).unwrap();
        if run.golden.plans.iter().any(|(s, _)| *s == t.header.stamp.to_nanos()) {
            run.golden.commands.push((t.header.stamp.to_nanos(), t.twist.linear.x, t.twist.angular.z));
            run.command_bytes.push(data);
        }
    }
    run
}

/// A message's header stamp in seconds (every recorded topic starts with a Header).
fn header_stamp(cdr: &[u8]) -> Option<f64> {
    navid_replay::leading_stamp(cdr).map(|(sec, nsec)| sec as f64 + nsec as f64 * 1e-9)
}

/// Per topic, the recorded messages by stamp.
fn by_topic(bag: &Path) -> BTreeMap<String, Vec<(f64, Vec<u8>)>> {
    let mut topics = BTreeMap::<String, Vec<(f64, Vec<u8>)>>::new();
    let _ = Bag::open(bag).map(|b| {
        b.scan(|ch, m| {
            let stamp = header_stamp(m.data).unwrap_or(f64::NAN);
            topics.entry(ch.topic.clone()).or_default().push((stamp, m.data.to_vec()));
        })
    });
    topics
}

/// The stamps each stage answered, for a failed replay's message.
fn answered(bag: &Path) -> String {
    let line = |(topic, msgs): (&String, &Vec<(f64, Vec<u8>)>)| {
        format!("{topic}: {}", msgs.iter().map(|(s, _)| format!("{s:.2}")).collect::<Vec<_>>().join(" "))
    };
    by_topic(bag).iter().map(line).collect::<Vec<_>>().join("\n")
}

/// Per topic, the first stamp whose message differs between two recordings.
fn differing_topics(a: &Path, b: &Path) -> String {
    let (ra, rb) = (by_topic(a), by_topic(b));
    let mut out = String::new();
    for (topic, msgs) in &ra {
        let other = rb.get(topic).map(Vec::as_slice).unwrap_or_default();
        let first = msgs.iter().zip(other).find(|(x, y)| x != y).map(|((s, _), _)| format!("{s:.2}"));
        out += &format!("{topic}: {} vs {} messages, first difference at {first:?}\n", msgs.len(), other.len());
    }
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOLERANCE
}

/// The first difference beyond the tolerance, if any.
fn compare(got: &Golden, want: &Golden) -> Option<String> {
    if got.plans.len() != want.plans.len() || got.commands.len() != want.commands.len() {
        return Some(format!(
            "{} plans and {} commands, golden has {} and {}",
            got.plans.len(),
            got.commands.len(),
            want.plans.len(),
            want.commands.len()
        ));
    }
    for (i, ((ts, wa), (tw, wb))) in got.plans.iter().zip(&want.plans).enumerate() {
        let same =
            ts == tw && wa.len() == wb.len() && wa.iter().zip(wb).all(|(p, q)| close(p[0], q[0]) && close(p[1], q[1]));
        if !same {
            return Some(format!("plan {i}: {ts} {wa:?}\n  golden: {tw} {wb:?}"));
        }
    }
    for (i, (a, b)) in got.commands.iter().zip(&want.commands).enumerate() {
        if a.0 != b.0 || !close(a.1, b.1) || !close(a.2, b.2) {
            return Some(format!("command {i}: {a:?}, golden {b:?}"));
        }
    }
    None
}

#[test]
fn the_bundled_log_replays_through_the_stack_to_the_same_plans_and_commands() {
    let dir = tempfile::tempdir().unwrap();
    let (bag_a, bag_b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let a = replay(65, &bag_a);
    let b = replay(66, &bag_b);
    // 15 s at 4 Hz: every frame after the first context (3 frames) is planned and answered.
    assert!(a.golden.plans.len() >= 55, "{} plans", a.golden.plans.len());
    assert_eq!(a.golden.plans.len(), a.golden.commands.len(), "one command per plan:\n{}", answered(&bag_a));
    for (_, v, w) in &a.golden.commands {
        assert!((0.0..=0.5).contains(v) && w.abs() <= 0.4, "command {v} m/s, {w} rad/s");
    }
    assert!(
        a.plan_bytes == b.plan_bytes && a.command_bytes == b.command_bytes,
        "the two replays differ: {}\n{}",
        compare(&a.golden, &b.golden).unwrap_or_else(|| "only below the tolerance".into()),
        differing_topics(&bag_a, &bag_b)
    );

    let golden_path = repo_root().join(GOLDEN);
    if std::env::var_os("NAVID_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(golden_path.parent().unwrap()).unwrap();
        std::fs::write(&golden_path, serde_json::to_string(&a.golden).unwrap() + "\n").unwrap();
        eprintln!("wrote {}", golden_path.display());
        return;
    }
    let text = std::fs::read_to_string(&golden_path).unwrap_or_else(|e| {
        panic!("{}: {e}; write it with NAVID_UPDATE_GOLDEN=1 cargo test -p navid_e2e --test replay_golden", GOLDEN)
    });
    let want: Golden = serde_json::from_str(&text).unwrap();
    if let Some(diff) = compare(&a.golden, &want) {
        panic!(
            "the replay differs from {GOLDEN}: {diff}\nIf the change is intended: \
             NAVID_UPDATE_GOLDEN=1 cargo test -p navid_e2e --test replay_golden"
        );
    }
}
