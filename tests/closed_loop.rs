//! The whole stack in a closed loop over DDS: sim_node in lockstep (each camera frame waits for
//! the command stamped like it) → depth_node (bundled depth model) → costmap_node →
//! planner_node (bundled policy, point goal in `map`, cost guidance) → controller_node → back to
//! the simulator, recorded by record_node. Run twice: the robot reaches the goal without a
//! collision, every command is within the hard limits, and both runs publish byte-identical
//! /plan and /cmd_vel.

use std::path::Path;
use std::time::Duration;

use navid_bag::Bag;
use navid_e2e::{start_node, stop_node, wait_with_timeout, PlanningStack};
use navid_msgs::cdr::from_cdr;
use navid_msgs::geometry_msgs::{PoseStamped, TwistStamped};
use navid_msgs::nav_msgs::Path as PlanPath;
use navid_msgs::std_msgs::{Bool, UInt32};

const GOAL: [f64; 2] = [4.89, 7.04];

struct Run {
    plans: Vec<Vec<u8>>,
    commands: Vec<Vec<u8>>,
    twists: Vec<TwistStamped>,
    last_pose: [f64; 2],
    collisions: u32,
    goal_reached: bool,
    /// Frames sim_node advanced without an answer.
    unanswered: usize,
    /// The planning stack's warnings (skipped frames among them).
    stack_warnings: String,
}

fn closed_loop(domain: u16, out: &Path) -> Run {
    let p = |s: &str| s.to_string();
    let recorder = start_node(
        "record_node",
        domain,
        &[
            format!("output:={}", out.display()),
            p("topics:=[/plan, /cmd_vel, /sim/pose, /sim/collisions, /goal_reached]"),
        ],
    );
    let stack = PlanningStack::start(domain, GOAL, "raw", &[], &[], &[]);
    let mut sim = start_node(
        "sim_node",
        domain,
        &[
            p("world:=worlds/eval/indoor_07.yaml"),
            p("start:=[1.51, 4.94, 0.63]"),
            p("mode:=lockstep"),
            p("cmd_vel_type:=twist_stamped"),
            p("control_period_s:=0.05"),
            p("camera_rate_hz:=4.0"),
            p("lockstep_timeout_s:=5.0"),
            // depth_node and planner_node: neither may miss the first frame while loading.
            p("wait_for_image_subscribers:=2"),
            p("duration_s:=26.0"),
        ],
    );
    let status = wait_with_timeout(&mut sim, Duration::from_secs(240), "sim_node");
    let sim_log = std::io::read_to_string(sim.stderr.take().unwrap()).unwrap_or_default();
    std::thread::sleep(Duration::from_millis(500));
    let logs = stack.stop();
    stop_node(recorder, "record_node");
    assert!(status.success(), "sim_node failed:\n{sim_log}\n{logs}");
    // Waiting only happens while the planner collects its first context (3 frames).
    let unanswered = sim_log.matches("no /cmd_vel within").count();
    assert!(unanswered <= 3, "{unanswered} frames went unanswered:\n{sim_log}\n{logs}");

    let mut run = Run {
        plans: vec![],
        commands: vec![],
        twists: vec![],
        last_pose: [0.0; 2],
        collisions: 0,
        goal_reached: false,
        unanswered,
        stack_warnings: logs.lines().filter(|l| l.contains("WARN")).collect::<Vec<_>>().join("\n"),
    };
    Bag::open(out).unwrap().scan(|ch, m| match ch.topic.as_str() {
        "/plan" => run.plans.push(m.data.to_vec()),
        "/cmd_vel" => {
            run.commands.push(m.data.to_vec());
            run.twists.push(from_cdr(m.data).unwrap());
        }
        "/sim/pose" => {
            let pose: PoseStamped = from_cdr(m.data).unwrap();
            run.last_pose = [pose.pose.position.x, pose.pose.position.y];
        }
        "/sim/collisions" => run.collisions = from_cdr::<UInt32>(m.data).unwrap().data,
        "/goal_reached" => run.goal_reached |= from_cdr::<Bool>(m.data).unwrap().data,
        _ => {}
    });
    run
}

#[test]
fn the_stack_drives_to_a_point_goal_in_lockstep_and_repeats_itself() {
    let dir = tempfile::tempdir().unwrap();
    let a = closed_loop(42, &dir.path().join("a.mcap"));
    let miss = (a.last_pose[0] - GOAL[0]).hypot(a.last_pose[1] - GOAL[1]);
    assert!(a.goal_reached, "goal not reached; robot ended {miss:.2} m from it at {:?}", a.last_pose);
    assert!(miss < 0.45, "robot ended {miss:.2} m from the goal");
    assert_eq!(a.collisions, 0);
    // 14 s at 4 Hz, all but the first context's frames answered.
    assert!(a.plans.len() >= 45, "{} plans", a.plans.len());
    // One command answers each plan, and a last one stops the robot at shutdown.
    assert_eq!(a.plans.len() + 1, a.commands.len());
    assert_eq!(a.twists.last().map(|t| (t.twist.linear.x, t.twist.angular.z)), Some((0.0, 0.0)));
    for t in &a.twists {
        let (v, w) = (t.twist.linear.x, t.twist.angular.z);
        assert!((0.0..=0.5).contains(&v) && w.abs() <= 0.4, "command {v} m/s, {w} rad/s");
    }
    let report = navid::run_report::report(&dir.path().join("a.mcap"), Some(GOAL), 0.5).unwrap();
    assert!(
        report.goal_reached && report.declared_reached && report.collisions == 0 && report.max_linear_mps <= 0.5,
        "{report:?}"
    );
    assert!(report.path_length_m > 3.0 && report.final_goal_distance_m.is_some_and(|d| (d - miss).abs() < 1e-9));
    let b = closed_loop(43, &dir.path().join("b.mcap"));
    assert!(a.plans == b.plans, "the two runs planned differently: {}", first_difference(&a, &b));
    // The shutdown stop carries the wall clock: compare the answers only.
    let n = a.plans.len();
    assert!(a.commands[..n] == b.commands[..n], "the two runs commanded differently");
}

/// Where two runs' plans part: the plan counts, the first differing plan's stamp in each, and the
/// frames each sim_node advanced without an answer, and each stack's warnings.
fn first_difference(a: &Run, b: &Run) -> String {
    let stamp = |plan: &[u8]| from_cdr::<PlanPath>(plan).map(|p| p.header.stamp.to_secs_f64()).unwrap_or(f64::NAN);
    let i = a.plans.iter().zip(&b.plans).take_while(|(x, y)| x == y).count();
    let at = |r: &Run| r.plans.get(i).map_or("none".to_string(), |p| format!("{:.2} s", stamp(p)));
    format!(
        "{} and {} plans; plan {i} stamped {} and {}; {} and {} frames unanswered\n\
         run a's stack warned:\n{}\nrun b's stack warned:\n{}",
        a.plans.len(),
        b.plans.len(),
        at(a),
        at(b),
        a.unanswered,
        b.unanswered,
        a.stack_warnings,
        b.stack_warnings
    )
}
