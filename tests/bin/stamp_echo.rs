//! Test support node: answers each sensor_msgs/Image on `in` with a nav_msgs/Path on `out`,
//! stamped with the image's stamp, whose poses are a pure function of the pixels (row means).
//! It stands in for a planner in the lockstep determinism test.

use std::process::ExitCode;

use navid_msgs::geometry_msgs::{Pose, PoseStamped};
use navid_msgs::nav_msgs::Path;
use navid_msgs::sensor_msgs::Image;
use navid_ros::{qos, NoParameters, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<NoParameters, _, _, _>("stamp_echo", run)
}

async fn run(mut node: RosNode<NoParameters>) -> anyhow::Result<()> {
    let input = node.subscription::<Image>("in", &qos::reliable(100))?;
    let output = node.publisher::<Path>("out", &qos::reliable(100))?;
    let mut shutdown = node.shutdown();
    loop {
        tokio::select! {
            got = input.async_take() => {
                let (image, _) = got?;
                output.publish(answer(&image)).map_err(|e| anyhow::anyhow!("publishing: {e:?}"))?;
            }
            _ = shutdown.wait() => return Ok(()),
        }
    }
}

fn answer(image: &Image) -> Path {
    let row = (image.step as usize).max(1);
    let poses = image
        .data
        .chunks(row)
        .enumerate()
        .map(|(i, r)| {
            let mean = r.iter().map(|&b| b as f64).sum::<f64>() / r.len().max(1) as f64;
            PoseStamped { header: image.header.clone(), pose: Pose::planar(i as f64 * 0.1, mean / 255.0, 0.0) }
        })
        .collect();
    Path { header: image.header.clone(), poses }
}
