//! sim_node in lockstep, driven over DDS by a scripted /cmd_vel publisher that answers each
//! camera frame: the robot ends exactly where the same commands take the simulator library.
//! Domains 38 and 39.

use std::collections::BTreeMap;
use std::process::Stdio;
use std::time::Duration;

use navid_e2e::{bin, ros_command, signal, wait_with_timeout};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::{Twist, TwistStamped};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::Image;
use navid_ros::context::DdsEnvironment;
use navid_ros::{qos, NoParameters, RosNode, StartOptions};
use navid_sim_node::{Mode, SimCore, SimParams};

const DOMAIN: u16 = 38;
const ANSWERS: usize = 20;

fn world() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/eval/indoor_07.yaml").to_string()
}

fn command(k: usize) -> (f64, f64) {
    (0.3, 0.3 * (k as f64 * 0.4).sin())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn scripted_cmd_vel_moves_the_lockstep_robot_as_the_library_says() {
    drive(DOMAIN, false).await;
}

/// With TwistStamped, a command stamped for another frame does not answer the current one.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stamped_commands_answer_only_their_own_frame() {
    drive(DOMAIN + 1, true).await;
}

enum Driver {
    Plain(navid_ros::Publisher<Twist>),
    Stamped(navid_ros::Publisher<TwistStamped>),
}

async fn drive(domain: u16, stamped: bool) {
    let cmd_type = if stamped { "cmd_vel_type:=twist_stamped" } else { "cmd_vel_type:=twist" };
    let mut sim = ros_command(&bin("sim_node"), domain)
        .args([
            "--ros-args",
            "-p",
            &format!("world:={}", world()),
            "-p",
            "mode:=lockstep",
            "-p",
            "seed:=5",
            "-p",
            cmd_type,
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let dds = DdsEnvironment { domain_id: domain, localhost_only: true };
    let mut driver = RosNode::<NoParameters>::start(vec![], StartOptions::in_process("driver", dds)).unwrap();
    let images = driver.subscription::<Image>("/camera/image_raw", &qos::reliable(10)).unwrap();
    let odoms = driver.subscription::<Odometry>("/odom", &qos::reliable(100)).unwrap();
    let cmd = if stamped {
        Driver::Stamped(driver.publisher::<TwistStamped>("/cmd_vel", &qos::reliable(10)).unwrap())
    } else {
        Driver::Plain(driver.publisher::<Twist>("/cmd_vel", &qos::reliable(10)).unwrap())
    };

    let mut stamps = Vec::new();
    let run = tokio::time::timeout(Duration::from_secs(60), async {
        while stamps.len() <= ANSWERS {
            let (image, _) = images.async_take().await.unwrap();
            assert_eq!((image.width, image.height, image.encoding.as_str()), (160, 120, "rgb8"));
            stamps.push(image.header.stamp.to_nanos());
            if stamps.len() <= ANSWERS {
                let (v, w) = command(stamps.len() - 1);
                match &cmd {
                    Driver::Plain(p) => p.publish(Twist::planar(v, w)).unwrap(),
                    Driver::Stamped(p) => {
                        // A command for the previous frame first: it must be ignored.
                        let mut header = image.header.clone();
                        header.stamp = Time::from_nanos(header.stamp.to_nanos() - 100_000_000);
                        p.publish(TwistStamped { header, twist: Twist::planar(-0.5, 0.4) }).unwrap();
                        p.publish(TwistStamped { header: image.header.clone(), twist: Twist::planar(v, w) }).unwrap();
                    }
                }
            }
        }
    })
    .await;
    // Odometry travels on its own reader: collect it up to the last frame's stamp.
    let mut by_stamp = BTreeMap::new();
    let last_stamp = stamps.last().copied().unwrap_or_default();
    let _ = tokio::time::timeout(Duration::from_secs(10), async {
        while !by_stamp.contains_key(&last_stamp) {
            let (o, _) = odoms.async_take().await.unwrap();
            by_stamp.insert(o.header.stamp.to_nanos(), o);
        }
    })
    .await;
    signal(&sim, libc::SIGINT);
    let status = wait_with_timeout(&mut sim, Duration::from_secs(20), "sim_node");
    let log = std::io::read_to_string(sim.stderr.take().unwrap()).unwrap();
    assert!(run.is_ok(), "only {} frames arrived; sim_node said:\n{log}", stamps.len());
    assert!(status.success(), "{log}");

    // One frame per control period (10 Hz camera, 0.1 s period), no gaps: lockstep waited.
    for pair in stamps.windows(2) {
        assert_eq!(pair[1] - pair[0], 100_000_000, "frames one period apart: {stamps:?}");
    }
    let last = by_stamp.get(&last_stamp).expect("odometry for the last frame");

    // The same commands through the library.
    let params = SimParams { world: world(), mode: Mode::Lockstep, seed: 5, ..SimParams::default() };
    let mut core = SimCore::new(&params).unwrap();
    for k in 0..ANSWERS {
        let _ = core.outputs();
        let (v, w) = command(k);
        core.command(v, w);
        core.advance(false);
    }
    let expected = core.simulator().robot.odom;
    let got = &last.pose.pose;
    assert_eq!((got.position.x, got.position.y), (expected.x, expected.y), "bit-exact odometry");
    assert!((got.orientation.yaw() - expected.yaw).abs() < 1e-12);
    assert!(expected.x.hypot(expected.y) > 0.4, "the robot moved: {expected:?}");
}
