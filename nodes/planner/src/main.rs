//! `planner_node`: camera frames + odometry + the cost grid + a goal (point or image) → /plan
//! (nav_msgs/Path in base_link; image goals turn in place toward /topomap/turn_goal first),
//! /plan/candidates (MarkerArray), /plan/grid_path (nav_msgs/Path in
//! odom: the point goal's grid path) and /plan/diagnostics. Glue
//! only: navid_planner_node's `PlannerCore` runs on a worker thread fed by a frame queue that
//! drops stale camera frames (counted in /diagnostics).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, Context};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use navid_msgs::geometry_msgs::PoseStamped;
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::navid::CostGrid;
use navid_msgs::std_msgs::{Bool, Header};
use navid_msgs::tf2_msgs::TFMessage;
use navid_msgs::visualization_msgs::MarkerArray;
use navid_planner_node::{FrameResult, PlanOutput, PlannerCore, PlannerParams};
use navid_ros::diagnostics::{FrameWorker, StatusPublisher, WorkerOutput, WorkerThread};
use navid_ros::frame_queue::Item;
use navid_ros::logging::Throttle;
use navid_ros::{qos, ImageInput, ImageTransport, ReceivedImage, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<PlannerParams, _, _, _>("planner_node", run)
}

enum Other {
    Odom(Box<Odometry>),
    Grid(Box<CostGrid>),
    Goal(Box<PoseStamped>),
    GoalPath(Box<Path>),
    GoalImage(Box<ReceivedImage>),
    TurnGoal(Box<PoseStamped>),
    SubgoalPath(Box<Path>),
    TfStatic(TFMessage),
}

enum Publish {
    Plan(Box<PlanOutput>),
    GoalReached {
        first: bool,
        stop_plan: Path,
    },
    /// The answer on /plan/diagnostics for a frame that got no plan.
    Unplanned(DiagnosticArray),
}

type Output = WorkerOutput<Publish>;

fn unplanned(stamp_ns: i64, level: u8, message: String) -> Output {
    let header = Header::new(Time::from_nanos(stamp_ns), "");
    let status = navid_planner_node::messages::frame_status(level, message, &header);
    Output::Result(Box::new(Publish::Unplanned(DiagnosticArray { header, status: vec![status] })))
}

fn outputs(result: FrameResult) -> Vec<Output> {
    match result {
        FrameResult::Plan(p) => vec![Output::Result(Box::new(Publish::Plan(p)))],
        FrameResult::GoalReached { first, stop_plan } => {
            let stamp_ns = stop_plan.header.stamp.to_nanos();
            vec![
                Output::Result(Box::new(Publish::GoalReached { first, stop_plan })),
                unplanned(stamp_ns, DiagnosticStatus::OK, "point goal reached: stop".into()),
            ]
        }
        FrameResult::Skipped { stamp_ns, why } => {
            let message = format!("no plan: {why}");
            vec![unplanned(stamp_ns, DiagnosticStatus::WARN, message.clone()), Output::Problem(message)]
        }
    }
}

struct Worker {
    core: PlannerCore,
    name: String,
}

impl FrameWorker for Worker {
    type Frame = ReceivedImage;
    type Other = Other;
    type Output = Publish;

    fn handle(&mut self, item: Item<ReceivedImage, Other>) -> Vec<Output> {
        let results = match item {
            Item::Frame(image) => self.core.on_image(&image),
            Item::Other(Other::Odom(o)) => self.core.on_odom(&o),
            Item::Other(Other::Grid(g)) => match self.core.on_grid(&g) {
                Ok(r) => r,
                Err(e) => return vec![Output::Problem(format!("costmap/grid ignored: {e}"))],
            },
            Item::Other(Other::Goal(g)) => {
                return match self.core.on_goal(&g) {
                    Ok(p) => {
                        tracing::info!("point goal at ({:.2}, {:.2}) in {}", p[0], p[1], self.core.params().odom_frame);
                        Vec::new()
                    }
                    Err(e) => vec![Output::Problem(format!("goal_pose ignored: {e}"))],
                }
            }
            Item::Other(Other::GoalPath(path)) => {
                return match self.core.on_goal_path(&path) {
                    Ok(n) => {
                        tracing::info!("route of {n} points");
                        Vec::new()
                    }
                    Err(e) => vec![Output::Problem(format!("goal_path ignored: {e}"))],
                }
            }
            Item::Other(Other::GoalImage(i)) => match self.core.on_goal_image(&i) {
                Ok(r) => r,
                Err(e) => return vec![Output::Problem(format!("goal image ignored: {e}"))],
            },
            Item::Other(Other::TurnGoal(t)) => match self.core.on_turn_goal(&t) {
                Ok(r) => r,
                Err(e) => return vec![Output::Problem(format!("topomap/turn_goal ignored: {e}"))],
            },
            Item::Other(Other::SubgoalPath(p)) => match self.core.on_subgoal_path(&p) {
                Ok(r) => r,
                Err(e) => return vec![Output::Problem(format!("topomap/subgoal_path ignored: {e}"))],
            },
            Item::Other(Other::TfStatic(t)) => {
                self.core.on_tf_static(&t);
                Vec::new()
            }
        };
        results.into_iter().flat_map(outputs).collect()
    }

    fn status(&self, dropped: u64) -> DiagnosticStatus {
        self.core.status(&self.name, dropped)
    }
}

async fn run(mut node: RosNode<PlannerParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let core = PlannerCore::new(p.clone()).with_context(|| format!("starting the planner with '{}'", p.model))?;
    tracing::info!(
        "model {} ({}x{}, context {} at {} Hz), {:?} mode, {} samples",
        core.model().name,
        core.model().image_size[0],
        core.model().image_size[1],
        core.model().context_size,
        core.model().frame_rate_hz,
        p.mode,
        p.samples
    );
    let sensor_in = p.image_qos.profile(5);
    let images = ImageInput::subscribe(&mut node, "camera/image_raw", p.image_transport, &sensor_in)?;
    let goal_images = ImageInput::subscribe(&mut node, "topomap/subgoal_image", ImageTransport::Raw, &qos::latched())?;
    let odom = node.subscription::<Odometry>("odom", &qos::reliable(100))?;
    let grid = node.subscription::<CostGrid>("costmap/grid", &qos::latched())?;
    let goal = node.subscription::<PoseStamped>("goal_pose", &qos::reliable(10))?;
    let goal_path = node.subscription::<Path>("goal_path", &qos::reliable(10))?;
    let turn_goal = node.subscription::<PoseStamped>("topomap/turn_goal", &qos::reliable(10))?;
    let subgoal_path = node.subscription::<Path>("topomap/subgoal_path", &qos::reliable(10))?;
    let tf_static = node.subscription::<TFMessage>("/tf_static", &qos::latched())?;
    let plan_pub = node.publisher::<Path>("plan", &qos::reliable(10))?;
    let candidates_pub = node.publisher::<MarkerArray>("plan/candidates", &qos::reliable(10))?;
    let grid_path_pub = node.publisher::<Path>("plan/grid_path", &qos::reliable(10))?;
    let cycle_pub = node.publisher::<DiagnosticArray>("plan/diagnostics", &qos::reliable(10))?;
    let reached_pub = node.publisher::<Bool>("goal_reached", &qos::latched())?;
    let mut diagnostics = StatusPublisher::new(&mut node)?;
    tracing::info!("planning on {}", images.topic());

    let mut worker = WorkerThread::spawn("planner", Worker { core, name: node.fully_qualified_name() }, p.drop_frames)?;
    let queue = worker.queue();
    let publish = |out: Publish| -> anyhow::Result<()> {
        match out {
            Publish::Plan(plan) => {
                let PlanOutput { path, grid_path, candidates, cycle, .. } = *plan;
                let header = Header::new(path.header.stamp, "");
                // The cycle's diagnostics go last: a lockstep replayer waiting on them finds the
                // plan already sent.
                plan_pub.publish(path).map_err(|e| anyhow!("publishing plan: {e:?}"))?;
                candidates_pub.publish(candidates).map_err(|e| anyhow!("publishing plan/candidates: {e:?}"))?;
                if let Some(g) = grid_path {
                    grid_path_pub.publish(g).map_err(|e| anyhow!("publishing plan/grid_path: {e:?}"))?;
                }
                cycle_pub
                    .publish(DiagnosticArray { header, status: vec![cycle] })
                    .map_err(|e| anyhow!("publishing plan/diagnostics: {e:?}"))
            }
            Publish::GoalReached { first, stop_plan } => {
                if first {
                    tracing::info!("point goal reached");
                    reached_pub.publish(Bool { data: true }).map_err(|e| anyhow!("publishing goal_reached: {e:?}"))?;
                }
                plan_pub.publish(stop_plan).map_err(|e| anyhow!("publishing plan: {e:?}"))
            }
            Publish::Unplanned(msg) => {
                cycle_pub.publish(msg).map_err(|e| anyhow!("publishing plan/diagnostics: {e:?}"))
            }
        }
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
            got = goal_images.next() => match got {
                Ok(image) => queue.push_other(Other::GoalImage(Box::new(image))),
                Err(e) => bad_input.warn(e),
            },
            got = odom.async_take() => match got {
                Ok((o, _)) => queue.push_other(Other::Odom(Box::new(o))),
                Err(e) => bad_input.warn(format!("odom: {e}")),
            },
            got = grid.async_take() => match got {
                Ok((g, _)) => queue.push_other(Other::Grid(Box::new(g))),
                Err(e) => bad_input.warn(format!("costmap/grid: {e}")),
            },
            got = goal.async_take() => match got {
                Ok((g, _)) => queue.push_other(Other::Goal(Box::new(g))),
                Err(e) => bad_input.warn(format!("goal_pose: {e}")),
            },
            got = goal_path.async_take() => match got {
                Ok((g, _)) => queue.push_other(Other::GoalPath(Box::new(g))),
                Err(e) => bad_input.warn(format!("goal_path: {e}")),
            },
            got = turn_goal.async_take() => match got {
                Ok((t, _)) => queue.push_other(Other::TurnGoal(Box::new(t))),
                Err(e) => bad_input.warn(format!("topomap/turn_goal: {e}")),
            },
            got = subgoal_path.async_take() => match got {
                Ok((p, _)) => queue.push_other(Other::SubgoalPath(Box::new(p))),
                Err(e) => bad_input.warn(format!("topomap/subgoal_path: {e}")),
            },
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
