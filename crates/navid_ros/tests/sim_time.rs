//! `use_sim_time:=true` makes the node clock follow rosgraph_msgs/Clock on /clock.

use std::time::Duration;

use navid_msgs::builtin_interfaces::Time;
use navid_msgs::rosgraph_msgs::Clock;
use navid_ros::context::DdsEnvironment;
use navid_ros::{qos, NoParameters, RosNode, StartOptions};

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn node_clock_follows_clock_topic() {
    let dds = DdsEnvironment { domain_id: 14, localhost_only: true };
    let timed = RosNode::<NoParameters>::start(
        args(&["--ros-args", "-r", "__node:=timed", "-p", "use_sim_time:=true"]),
        StartOptions::in_process("timed", dds.clone()),
    )
    .unwrap();
    assert!(timed.clock().is_simulated());
    assert_eq!(timed.now(), Time::default(), "sim time is zero before the first /clock");

    let mut sim = RosNode::<NoParameters>::start(args(&[]), StartOptions::in_process("sim", dds)).unwrap();
    assert!(!sim.clock().is_simulated());
    let clock_pub = sim.publisher::<Clock>("/clock", &qos::clock()).unwrap();
    let target = Time { sec: 42, nanosec: 500_000_000 };
    let followed = tokio::time::timeout(Duration::from_secs(30), async {
        while timed.now() != target {
            clock_pub.publish(Clock { clock: target }).unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    assert!(followed.is_ok(), "node time is {:?}, /clock said {target:?}", timed.now());
}
