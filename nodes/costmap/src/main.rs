//! `costmap_node`: depth image + CameraInfo + odometry (or TF) (+ bumper contacts) → a local TSDF fused over time →
//! /costmap (nav_msgs/OccupancyGrid, for viewers) and /costmap/grid (navid_msgs/CostGrid, for the
//! planner). Glue only: navid_costmap_node's `CostmapCore` runs on a worker thread fed by a
//! frame queue that drops stale depth frames (counted in /diagnostics).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::anyhow;
use navid_costmap_node::{CostmapCore, CostmapOutput, CostmapParams, FrameError};
use navid_msgs::diagnostic_msgs::DiagnosticStatus;
use navid_msgs::geometry_msgs::PointStamped;
use navid_msgs::nav_msgs::{OccupancyGrid, Odometry};
use navid_msgs::navid::CostGrid;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::diagnostics::{FrameWorker, StatusPublisher, WorkerOutput, WorkerThread};
use navid_ros::frame_queue::Item;
use navid_ros::logging::Throttle;
use navid_ros::{qos, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<CostmapParams, _, _, _>("costmap_node", run)
}

enum Other {
    Info(Box<CameraInfo>),
    Odom(Box<Odometry>),
    Bumper(PointStamped),
    Tf(TFMessage),
    TfStatic(TFMessage),
}

type Output = WorkerOutput<CostmapOutput>;

/// What to send on for one frame's result (a frame waiting for odometry is normal: nothing).
fn output(result: Result<CostmapOutput, FrameError>) -> Option<Output> {
    match result {
        Ok(map) => Some(Output::Result(Box::new(map))),
        Err(FrameError::WaitingForPose { .. }) => None,
        Err(FrameError::NoCameraInfo) => {
            Some(Output::Problem("waiting for camera_info; the newest depth frame is held".into()))
        }
        Err(e) => Some(Output::Problem(format!("depth frame skipped: {e}"))),
    }
}

struct Worker {
    core: CostmapCore,
    name: String,
}

impl FrameWorker for Worker {
    type Frame = Image;
    type Other = Other;
    type Output = CostmapOutput;

    fn handle(&mut self, item: Item<Image, Other>) -> Vec<Output> {
        let results = match item {
            Item::Frame(depth) => vec![self.core.on_depth(&depth)],
            Item::Other(Other::Info(i)) => self.core.on_camera_info(*i).into_iter().collect(),
            Item::Other(Other::Odom(o)) => self.core.on_odom(&o),
            Item::Other(Other::Bumper(b)) => {
                self.core.on_bumper(&b);
                Vec::new()
            }
            Item::Other(Other::Tf(t)) => self.core.on_tf(&t),
            Item::Other(Other::TfStatic(t)) => {
                self.core.on_tf_static(&t);
                Vec::new()
            }
        };
        results.into_iter().filter_map(output).collect()
    }

    fn status(&self, dropped: u64) -> DiagnosticStatus {
        self.core.status(&self.name, dropped)
    }
}

async fn run(mut node: RosNode<CostmapParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let core = CostmapCore::new(p.clone()).map_err(|e| anyhow!("costmap configuration: {e}"))?;
    let (depth_topic, info_topic) = p.depth_source.topics();
    let sensor_in = p.depth_qos.profile(5);
    let depth = node.subscription::<Image>(depth_topic, &sensor_in)?;
    let infos = node.subscription::<CameraInfo>(info_topic, &sensor_in)?;
    let odom = node.subscription::<Odometry>("odom", &qos::reliable(100))?;
    let bumper = node.subscription::<PointStamped>("bumper", &qos::reliable(100))?;
    let tf = node.subscription::<TFMessage>("/tf", &qos::reliable(100))?;
    let tf_static = node.subscription::<TFMessage>("/tf_static", &qos::latched())?;
    // Latched: a viewer that starts later still gets the current map.
    let occupancy_pub = node.publisher::<OccupancyGrid>("costmap", &qos::latched())?;
    let grid_pub = node.publisher::<CostGrid>("costmap/grid", &qos::latched())?;
    let mut diagnostics = StatusPublisher::new(&mut node)?;
    tracing::info!(
        "{:?} map from {} with poses from {:?}, {} m voxels",
        p.fusion,
        node.resolve(depth_topic)?,
        p.pose_source,
        p.tsdf.voxel_m
    );

    let mut worker = WorkerThread::spawn("costmap", Worker { core, name: node.fully_qualified_name() }, p.drop_frames)?;
    let queue = worker.queue();
    let publish = |map: CostmapOutput| -> anyhow::Result<()> {
        occupancy_pub.publish(map.occupancy_grid).map_err(|e| anyhow!("publishing costmap: {e:?}"))?;
        grid_pub.publish(map.cost_grid).map_err(|e| anyhow!("publishing costmap/grid: {e:?}"))
    };
    let mut bad_input = Throttle::new(Duration::from_secs(1));
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(p.diagnostics_period_s));
    let mut shutdown = node.shutdown();
    loop {
        tokio::select! {
            got = depth.async_take() => match got {
                Ok((image, _)) => queue.push_frame(image),
                Err(e) => bad_input.warn(format!("{depth_topic}: {e}")),
            },
            got = infos.async_take() => match got {
                Ok((info, _)) => queue.push_other(Other::Info(Box::new(info))),
                Err(e) => bad_input.warn(format!("{info_topic}: {e}")),
            },
            got = odom.async_take() => match got {
                Ok((o, _)) => queue.push_other(Other::Odom(Box::new(o))),
                Err(e) => bad_input.warn(format!("odom: {e}")),
            },
            got = bumper.async_take() => match got {
                Ok((b, _)) => queue.push_other(Other::Bumper(b)),
                Err(e) => bad_input.warn(format!("bumper: {e}")),
            },
            got = tf.async_take() => if let Ok((t, _)) = got { queue.push_other(Other::Tf(t)) },
            got = tf_static.async_take() => if let Ok((t, _)) = got { queue.push_other(Other::TfStatic(t)) },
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
