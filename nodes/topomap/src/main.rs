//! `topomap_node`: camera frames → the closest node of a topological map and the subgoal image
//! for the planner (/topomap/subgoal_image, latched), the bearing of the route where the map turns
//! in place (/topomap/turn_goal), the map's poses ahead as point goals where odometry localises
//! (/topomap/subgoal_path), /topomap/closest_node and /goal_reached.
//! Glue only: navid_topomap_node's `TopomapCore` runs on a worker thread fed by a frame queue
//! that drops stale camera frames.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, Context};
use navid_msgs::diagnostic_msgs::DiagnosticStatus;
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::{Bool, UInt32};
use navid_ros::diagnostics::{FrameWorker, StatusPublisher, WorkerOutput, WorkerThread};
use navid_ros::frame_queue::Item;
use navid_ros::logging::Throttle;
use navid_ros::{qos, ImageInput, ReceivedImage, RosNode};
use navid_topomap_node::{TopomapCore, TopomapOutput, TopomapParams};

fn main() -> ExitCode {
    navid_ros::run_node::<TopomapParams, _, _, _>("topomap_node", run)
}

struct Worker {
    core: TopomapCore,
    name: String,
}

impl FrameWorker for Worker {
    type Frame = ReceivedImage;
    /// The true pose or odometry, for `subgoal_source: true_pose` or `odometry`.
    type Other = Pose;
    type Output = TopomapOutput;

    fn handle(&mut self, item: Item<ReceivedImage, Pose>) -> Vec<WorkerOutput<TopomapOutput>> {
        let localised = match item {
            Item::Frame(image) => self.core.on_image(&image),
            Item::Other(Pose::True(pose)) => self.core.on_true_pose(&pose),
            Item::Other(Pose::Odometry(odom)) => self.core.on_odom(&odom),
        };
        localised
            .into_iter()
            .map(|r| match r {
                Ok(out) => WorkerOutput::Result(Box::new(out)),
                Err(e) => WorkerOutput::Problem(format!("not localised: {e}")),
            })
            .collect()
    }

    fn status(&self, _dropped: u64) -> DiagnosticStatus {
        self.core.status(&self.name)
    }
}

/// What the worker takes besides camera frames.
enum Pose {
    True(PoseStamped),
    Odometry(Box<Odometry>),
}

/// The next message, or never without the subscription.
async fn next_message<M: serde::de::DeserializeOwned + 'static>(
    sub: Option<&navid_ros::Subscription<M>>,
) -> Option<Result<M, String>> {
    match sub {
        Some(sub) => Some(sub.async_take().await.map(|(m, _)| m).map_err(|e| format!("{e:?}"))),
        None => std::future::pending().await,
    }
}

async fn run(mut node: RosNode<TopomapParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let core = TopomapCore::new(p.clone()).with_context(|| format!("loading the topological map '{}'", p.topomap))?;
    tracing::info!("{} nodes from {}, starting at node {}", core.nodes(), p.topomap, p.start_node);
    let images = ImageInput::subscribe(&mut node, "camera/image_raw", p.image_transport, &p.image_qos.profile(5))?;
    let subgoal_pub = node.publisher::<Image>("topomap/subgoal_image", &qos::latched())?;
    let turn_pub = node.publisher::<PoseStamped>("topomap/turn_goal", &qos::reliable(10))?;
    let path_pub = node.publisher::<Path>("topomap/subgoal_path", &qos::reliable(10))?;
    let closest_pub = node.publisher::<UInt32>("topomap/closest_node", &qos::reliable(10))?;
    let reached_pub = node.publisher::<Bool>("goal_reached", &qos::latched())?;
    // Only the evaluation oracle reads the simulator's true pose.
    let true_pose = if core.needs_true_pose() {
        Some(node.subscription::<PoseStamped>("sim/pose", &qos::reliable(100))?)
    } else {
        None
    };
    let odometry =
        if core.needs_odometry() { Some(node.subscription::<Odometry>("odom", &qos::reliable(100))?) } else { None };
    let mut diagnostics = StatusPublisher::new(&mut node)?;
    let mut worker = WorkerThread::spawn("topomap", Worker { core, name: node.fully_qualified_name() }, p.drop_frames)?;
    let queue = worker.queue();
    let publish = |out: TopomapOutput| -> anyhow::Result<()> {
        if let Some(turn) = out.turn_goal {
            turn_pub.publish(turn).map_err(|e| anyhow!("publishing topomap/turn_goal: {e:?}"))?;
        }
        if let Some(path) = out.subgoal_path {
            path_pub.publish(path).map_err(|e| anyhow!("publishing topomap/subgoal_path: {e:?}"))?;
        }
        if let Some(img) = out.subgoal_image {
            subgoal_pub.publish(img).map_err(|e| anyhow!("publishing topomap/subgoal_image: {e:?}"))?;
        }
        closest_pub
            .publish(UInt32 { data: out.localisation.closest as u32 })
            .map_err(|e| anyhow!("publishing topomap/closest_node: {e:?}"))?;
        if out.goal_just_reached {
            tracing::info!("goal node {} reached", out.localisation.closest);
            reached_pub.publish(Bool { data: true }).map_err(|e| anyhow!("publishing goal_reached: {e:?}"))?;
        }
        Ok(())
    };
    let mut bad_input = Throttle::new(Duration::from_secs(1));
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(p.diagnostics_period_s));
    let mut shutdown = node.shutdown();
    loop {
        tokio::select! {
            got = images.next() => match got {
                Ok(image) => queue.push_frame(image),
                Err(e) => bad_input.warn(e),
            },
            Some(got) = next_message(true_pose.as_ref()) => match got {
                Ok(pose) => queue.push_other(Pose::True(pose)),
                Err(e) => bad_input.warn(format!("sim/pose: {e}")),
            },
            Some(got) = next_message(odometry.as_ref()) => match got {
                Ok(odom) => queue.push_other(Pose::Odometry(Box::new(odom))),
                Err(e) => bad_input.warn(format!("odom: {e}")),
            },
            out = worker.next() => if let Some(result) = diagnostics.take(out?) { publish(result)? },
            _ = ticker.tick() => diagnostics.publish(node.now()),
            _ = shutdown.wait() => break,
        }
    }
    for result in worker.finish() {
        publish(result)?;
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}
