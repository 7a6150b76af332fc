//! `depth_node`: camera image (+ CameraInfo) → /depth/image (32FC1, metres, NaN unknown) and
//! /depth/camera_info. Glue only: the model runs in navid_depth_node's `DepthCore` on a worker
//! thread fed by a frame queue that drops stale frames (counted in /diagnostics).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, Context};
use navid_depth_node::{DepthCore, DepthFrame, DepthParams};
use navid_msgs::diagnostic_msgs::DiagnosticStatus;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::diagnostics::{FrameWorker, StatusPublisher, WorkerOutput, WorkerThread};
use navid_ros::frame_queue::Item;
use navid_ros::logging::Throttle;
use navid_ros::{qos, ImageInput, ReceivedImage, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<DepthParams, _, _, _>("depth_node", run)
}

enum Other {
    Info(Box<CameraInfo>),
    Tf(TFMessage),
}

type Output = WorkerOutput<DepthFrame>;

struct Worker {
    core: DepthCore,
    name: String,
}

impl FrameWorker for Worker {
    type Frame = ReceivedImage;
    type Other = Other;
    type Output = DepthFrame;

    fn handle(&mut self, item: Item<ReceivedImage, Other>) -> Vec<Output> {
        let result = match item {
            Item::Frame(image) => Some(self.core.on_image(image)),
            Item::Other(Other::Info(info)) => self.core.on_camera_info(*info),
            Item::Other(Other::Tf(tf)) => {
                self.core.on_tf(&tf);
                None
            }
        };
        let out = match result {
            Some(Ok(Some(frame))) => Output::Result(Box::new(frame)),
            Some(Ok(None)) => {
                Output::Problem("waiting for camera_info; the newest frame is held until it arrives".into())
            }
            Some(Err(e)) => Output::Problem(e.to_string()),
            None => return Vec::new(),
        };
        vec![out]
    }

    fn status(&self, dropped: u64) -> DiagnosticStatus {
        self.core.status(&self.name, dropped)
    }
}

async fn run(mut node: RosNode<DepthParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let core = DepthCore::new(p.clone()).with_context(|| format!("loading the depth model '{}'", p.model))?;
    let config = core.estimator().config();
    tracing::info!(
        "model {} ({:?}) from {} on {}",
        config.name,
        config.output.kind,
        core.estimator().model_path().display(),
        core.estimator().runtime()
    );
    let sensor_in = p.image_qos.profile(5);
    let images = ImageInput::subscribe(&mut node, "camera/image_raw", p.image_transport, &sensor_in)?;
    let infos = node.subscription::<CameraInfo>("camera/camera_info", &sensor_in)?;
    let tf_static = node.subscription::<TFMessage>("/tf_static", &qos::latched())?;
    let depth_pub = node.publisher::<Image>("depth/image", &qos::reliable(10))?;
    let info_pub = node.publisher::<CameraInfo>("depth/camera_info", &qos::reliable(10))?;
    let mut diagnostics = StatusPublisher::new(&mut node)?;
    tracing::info!("depth from {}", images.topic());

    let mut worker = WorkerThread::spawn("depth", Worker { core, name: node.fully_qualified_name() }, p.drop_frames)?;
    let queue = worker.queue();
    let mut bad_input = Throttle::new(Duration::from_secs(1));
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(p.diagnostics_period_s));
    let mut shutdown = node.shutdown();
    let publish = |frame: DepthFrame| -> anyhow::Result<()> {
        info_pub.publish(frame.camera_info).map_err(|e| anyhow!("publishing depth/camera_info: {e:?}"))?;
        depth_pub.publish(frame.depth).map_err(|e| anyhow!("publishing depth/image: {e:?}"))
    };
    loop {
        tokio::select! {
            got = images.next() => match got {
                Ok(image) => queue.push_frame(image),
                Err(e) => bad_input.warn(e),
            },
            got = infos.async_take() => match got {
                Ok((info, _)) => queue.push_other(Other::Info(Box::new(info))),
                Err(e) => bad_input.warn(format!("camera_info: {e}")),
            },
            got = tf_static.async_take() => if let Ok((tf, _)) = got { queue.push_other(Other::Tf(tf)) },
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
