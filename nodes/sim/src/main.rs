//! `sim_node`: the simulated robot on DDS. Glue only: the simulation and the messages come
//! from navid_sim_node's library; this file publishes them and paces the loop.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::anyhow;
use navid_msgs::geometry_msgs::{PointStamped, PoseStamped, Twist, TwistStamped};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::rosgraph_msgs::Clock;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::std_msgs::UInt32;
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::{qos, Publisher, RosNode, Subscription};
use navid_sim_node::{CmdVelType, Mode, Outputs, SimCore, SimParams};

fn main() -> ExitCode {
    navid_ros::run_node::<SimParams, _, _, _>("sim", run)
}

struct Pubs {
    clock: Publisher<Clock>,
    image: Publisher<Image>,
    info: Publisher<CameraInfo>,
    depth: Publisher<Image>,
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    pose: Publisher<PoseStamped>,
    collisions: Publisher<UInt32>,
    bumper: Publisher<PointStamped>,
}

fn send<T: navid_msgs::RosMessage>(p: &Publisher<T>, msg: T, what: &str) -> anyhow::Result<()> {
    p.publish(msg).map_err(|e| anyhow!("publishing {what}: {e:?}"))
}

impl Pubs {
    fn publish(&self, out: Outputs) -> anyhow::Result<bool> {
        send(&self.clock, out.clock, "/clock")?;
        send(&self.odom, out.odom, "/odom")?;
        send(&self.tf, out.tf, "/tf")?;
        send(&self.pose, out.pose, "/sim/pose")?;
        send(&self.collisions, out.collisions, "/sim/collisions")?;
        if let Some(contact) = out.bumper {
            send(&self.bumper, contact, "bumper")?;
        }
        let framed = out.camera.is_some();
        if let Some((image, info, depth)) = out.camera {
            send(&self.info, info, "camera_info")?;
            send(&self.image, image, "image")?;
            if let Some(d) = depth {
                send(&self.depth, d, "/sim/depth")?;
            }
        }
        Ok(framed)
    }
}

/// /cmd_vel of either type: (v, w, stamp in ns when stamped).
enum CmdInput {
    Plain(Subscription<Twist>),
    Stamped(Subscription<TwistStamped>),
}

type Command = (f64, f64, Option<i64>);

impl CmdInput {
    fn try_take(&self) -> Option<Command> {
        match self {
            CmdInput::Plain(s) => s.take().ok().flatten().map(|(t, _)| (t.linear.x, t.angular.z, None)),
            CmdInput::Stamped(s) => s
                .take()
                .ok()
                .flatten()
                .map(|(t, _)| (t.twist.linear.x, t.twist.angular.z, Some(t.header.stamp.to_nanos()))),
        }
    }

    async fn next(&self) -> anyhow::Result<Command> {
        match self {
            CmdInput::Plain(s) => {
                let (t, _) = s.async_take().await?;
                Ok((t.linear.x, t.angular.z, None))
            }
            CmdInput::Stamped(s) => {
                let (t, _) = s.async_take().await?;
                Ok((t.twist.linear.x, t.twist.angular.z, Some(t.header.stamp.to_nanos())))
            }
        }
    }

    /// Wait for the command that answers the frame stamped `now_ns`.
    async fn answer(&self, now_ns: i64) -> anyhow::Result<(f64, f64)> {
        loop {
            let (v, w, stamp) = self.next().await?;
            match stamp {
                Some(s) if s != now_ns => tracing::debug!("ignoring a command stamped {s} while at {now_ns}"),
                _ => return Ok((v, w)),
            }
        }
    }
}

async fn run(mut node: RosNode<SimParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let mut core = SimCore::new(&p).map_err(|e| anyhow!("{}: {e}", p.world))?;
    // Reliable keep-last publishers match both reliable and best-effort subscribers.
    let sensor = qos::reliable(10);
    let state = qos::reliable(100);
    let pubs = Pubs {
        clock: node.publisher::<Clock>("/clock", &qos::clock())?,
        image: node.publisher::<Image>("camera/image_raw", &sensor)?,
        info: node.publisher::<CameraInfo>("camera/camera_info", &sensor)?,
        depth: node.publisher::<Image>("sim/depth", &sensor)?,
        odom: node.publisher::<Odometry>("odom", &state)?,
        tf: node.publisher::<TFMessage>("/tf", &state)?,
        pose: node.publisher::<PoseStamped>("sim/pose", &state)?,
        collisions: node.publisher::<UInt32>("sim/collisions", &qos::latched())?,
        bumper: node.publisher::<PointStamped>("bumper", &state)?,
    };
    let tf_static = node.publisher::<TFMessage>("/tf_static", &qos::latched())?;
    send(&tf_static, core.static_transforms(), "/tf_static")?;
    let world = node.publisher::<navid_msgs::visualization_msgs::MarkerArray>("sim/world", &qos::latched())?;
    send(&world, core.world_markers(), "/sim/world")?;
    let cmd_topic = node.resolve("cmd_vel")?;
    let cmd = match p.cmd_vel_type {
        CmdVelType::Twist => CmdInput::Plain(node.subscription::<Twist>(&cmd_topic, &qos::reliable(10))?),
        CmdVelType::TwistStamped => {
            CmdInput::Stamped(node.subscription::<TwistStamped>(&cmd_topic, &qos::reliable(10))?)
        }
    };
    let step = node.subscription::<UInt32>("sim/step", &qos::reliable(10))?;
    // With end_on_goal_reached the stack's own claim of arrival ends the run too.
    let reached = if p.end_on_goal_reached {
        Some(node.subscription::<navid_msgs::std_msgs::Bool>("goal_reached", &qos::latched())?)
    } else {
        None
    };
    let mut shutdown = node.shutdown();
    let start = core.simulator().robot.pose;
    tracing::info!("{} in {:?} mode, robot at ({:.2}, {:.2}, {:.2})", p.world, p.mode, start.x, start.y, start.yaw);

    if p.autopilot {
        tracing::info!("autopilot on: the built-in expert drives to random goals; /cmd_vel is ignored");
    }
    if p.mode == Mode::Lockstep && !p.autopilot {
        // The first frame must not be lost to discovery: wait for whoever answers it, and for the
        // nodes that read it (a node still loading its model subscribes late; a frame one of
        // them missed would make the run differ from the next).
        let deadline = Instant::now() + Duration::from_secs_f64(p.wait_for_controller_s);
        let wanted = usize::try_from(p.wait_for_image_subscribers).unwrap_or(0);
        loop {
            let controller = node.discovered_publishers().iter().any(|d| d.topic == cmd_topic);
            let readers = pubs.image.get_subscription_count(node.inner());
            if controller && readers >= wanted {
                tracing::info!("lockstep: /cmd_vel publisher and {readers} image subscribers found");
                break;
            }
            if Instant::now() >= deadline {
                tracing::warn!(
                    "lockstep: starting after wait_for_controller_s {} s with{} a /cmd_vel publisher and {readers} of \
                     wait_for_image_subscribers {wanted} image subscribers",
                    p.wait_for_controller_s,
                    if controller { "" } else { "out" }
                );
                break;
            }
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_millis(100)) => {}
                _ = shutdown.wait() => return Ok(()),
            }
        }
        // Discovery between the other nodes (depth → costmap → planner → controller) runs at the
        // same time; give it a moment to finish.
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let period = Duration::from_secs_f64(p.control_period_s / p.rate_factor);
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut free_steps = 0u64;
    loop {
        while let Some(Ok(Some((b, _)))) = reached.as_ref().map(|r| r.take()) {
            if b.data {
                core.goal_declared();
            }
        }
        if let Some(why) = core.finished() {
            tracing::info!("run over: {}", why.describe());
            break;
        }
        // Commands that arrived during the last period.
        while let Some((v, w, stamp)) = cmd.try_take() {
            // In lockstep a stamped command only counts as the answer to its own frame.
            if !(p.mode == Mode::Lockstep && stamp.is_some()) {
                core.command(v, w);
            }
        }
        while let Ok(Some((n, _))) = step.take() {
            free_steps += n.data as u64;
        }
        let framed = pubs.publish(core.outputs())?;
        match p.mode {
            Mode::Realtime => tokio::select! {
                _ = ticker.tick() => {}
                _ = shutdown.wait() => break,
            },
            Mode::Fast => tokio::task::yield_now().await,
            Mode::Lockstep => {
                let must_wait = !p.autopilot && (framed || !p.lockstep_on_frames) && free_steps == 0;
                if must_wait {
                    // lockstep_timeout_s 0 means wait for good (a billion seconds).
                    let timeout_s = if p.lockstep_timeout_s > 0.0 { p.lockstep_timeout_s } else { 1e9 };
                    tokio::select! {
                        got = cmd.answer(core.time_ns()) => {
                            let (v, w) = got?;
                            core.command(v, w);
                        }
                        got = step.async_take() => {
                            let (n, _) = got?;
                            free_steps += n.data as u64;
                        }
                        _ = tokio::time::sleep(Duration::from_secs_f64(timeout_s)) => {
                            tracing::warn!("no /cmd_vel within {} s of the frame; advancing with a stop", p.lockstep_timeout_s);
                            core.command(0.0, 0.0);
                        }
                        _ = shutdown.wait() => break,
                    }
                }
                free_steps = free_steps.saturating_sub(1);
            }
        }
        if shutdown.is_requested() {
            break;
        }
        core.advance(p.mode != Mode::Lockstep);
    }
    let r = &core.simulator().robot;
    tracing::info!(
        "stopped at t={:.2} s, pose ({:.2}, {:.2}, {:.2}), {} collisions",
        core.simulator().steps() as f64 * core.simulator().step_s(),
        r.pose.x,
        r.pose.y,
        r.pose.yaw,
        r.collisions
    );
    // Let reliable readers fetch the last samples.
    tokio::time::sleep(Duration::from_millis(300)).await;
    Ok(())
}
