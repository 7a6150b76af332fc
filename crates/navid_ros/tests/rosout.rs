//! A node's log messages reach /rosout (rcl_interfaces/Log) with its name and level.

use std::time::Duration;

use futures::StreamExt;
use navid_ros::context::{create_context, DdsEnvironment};
use navid_ros::{NoParameters, RosNode, StartOptions};
use ros2_client::{NodeName, NodeOptions};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn log_messages_are_published_on_rosout() {
    let dds = DdsEnvironment { domain_id: 15, localhost_only: true };
    let talker = RosNode::<NoParameters>::start(
        vec!["--ros-args".into(), "-r".into(), "__node:=talker".into()],
        StartOptions::in_process("talker", dds.clone()),
    )
    .unwrap();

    let context = create_context(&dds).unwrap();
    let mut listener = context
        .new_node(NodeName::new("/", "rosout_listener").unwrap(), NodeOptions::new().enable_rosout(false))
        .unwrap();
    let spinner = listener.spinner().unwrap();
    tokio::spawn(spinner.spin());
    let topic = context.get_rosout_topic();
    let sub = listener.create_subscription::<ros2_client::Log>(&topic, None).unwrap();

    let heard = tokio::time::timeout(Duration::from_secs(30), async {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        let mut i = 0u32;
        loop {
            tracing::warn!("navid rosout check {i}");
            i += 1;
            if let Ok(Some(Ok((log, _)))) = tokio::time::timeout(Duration::from_millis(200), stream.next()).await {
                if log.get_msg().starts_with("navid rosout check") {
                    return log;
                }
            }
        }
    })
    .await
    .expect("no log message arrived on /rosout");
    assert_eq!(heard.name(), "talker");
    assert_eq!(heard.get_level(), ros2_client::log::LogLevel::Warn as u8);
    drop(talker);
}
