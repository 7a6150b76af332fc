//! `controller_node`: /plan (nav_msgs/Path in base_link) → /cmd_vel at `rate_hz` on the node's
//! clock (sim time with use_sim_time), within the hard limits, with safe stops on a stale or
//! missing plan, on /goal_reached and before high cost (odometry + costmap/grid). Glue only: the
//! logic is navid_controller_node's `ControllerCore`.

use std::process::ExitCode;
use std::time::Duration;

use anyhow::anyhow;
use navid_controller_node::{
    command_diagnostics, twist_msg, twist_stamped_msg, CmdVelType, ControllerCore, ControllerParams,
};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::diagnostic_msgs::DiagnosticArray;
use navid_msgs::geometry_msgs::{Twist, TwistStamped};
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::navid::CostGrid;
use navid_msgs::std_msgs::{Bool, Header};
use navid_ros::logging::Throttle;
use navid_ros::{qos, Publisher, RosNode};

fn main() -> ExitCode {
    navid_ros::run_node::<ControllerParams, _, _, _>("controller_node", run)
}

enum CmdPublisher {
    Twist(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>, String),
}

impl CmdPublisher {
    fn send(&self, cmd: &navid_core::control::Command, stamp: Time) -> anyhow::Result<()> {
        match self {
            CmdPublisher::Twist(p) => p.publish(twist_msg(cmd)).map_err(|e| anyhow!("publishing cmd_vel: {e:?}")),
            CmdPublisher::Stamped(p, frame) => {
                p.publish(twist_stamped_msg(cmd, stamp, frame)).map_err(|e| anyhow!("publishing cmd_vel: {e:?}"))
            }
        }
    }
}

async fn run(mut node: RosNode<ControllerParams>) -> anyhow::Result<()> {
    tracing::info!("parameters: {}", node.parameters_summary());
    let p = node.params().clone();
    let mut core = ControllerCore::new(p.clone()).map_err(|e| anyhow!("controller configuration: {e}"))?;
    // Deep enough that a burst of plans (a lockstep replay) is answered, not overwritten.
    let plans = node.subscription::<Path>("plan", &qos::reliable(100))?;
    let reached = node.subscription::<Bool>("goal_reached", &qos::latched())?;
    let odom = node.subscription::<Odometry>("odom", &qos::reliable(100))?;
    let grid = node.subscription::<CostGrid>("costmap/grid", &qos::latched())?;
    let cmd = match p.cmd_vel_type {
        CmdVelType::Twist => CmdPublisher::Twist(node.publisher::<Twist>("cmd_vel", &qos::reliable(10))?),
        CmdVelType::TwistStamped => {
            CmdPublisher::Stamped(node.publisher::<TwistStamped>("cmd_vel", &qos::reliable(10))?, p.base_frame.clone())
        }
    };
    let status = node.publisher::<DiagnosticArray>("/diagnostics", &qos::reliable(10))?;
    // One status per command: why the robot stood still, or which recovery step drove it.
    let command_status = node.publisher::<DiagnosticArray>("controller/diagnostics", &qos::reliable(100))?;
    tracing::info!(
        "{:?} at {} Hz, |v| <= {} m/s, |w| <= {} rad/s",
        p.law,
        p.rate_hz,
        p.max_linear_mps,
        p.max_angular_rps
    );

    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / p.rate_hz));
    let mut diagnostics = tokio::time::interval(Duration::from_secs_f64(p.diagnostics_period_s));
    let mut stop_log = Throttle::new(Duration::from_secs(1));
    let mut bad_input = Throttle::new(Duration::from_secs(1));
    let mut shutdown = node.shutdown();
    let name = node.fully_qualified_name();
    let send = |c: navid_core::control::Command, now: Time, stop_log: &mut Throttle| -> anyhow::Result<()> {
        if let Some(why) = c.stop {
            stop_log.warn(format!("zero velocity: {}", why.describe()));
        }
        if let Some((phase, n)) = c.recovery {
            stop_log.warn(format!("recovery {n}: {}", phase.name()));
        }
        let _ = command_status.publish(command_diagnostics(&c, now, &name));
        cmd.send(&c, now)
    };
    loop {
        tokio::select! {
            // Inputs before plans: a plan is answered with every grid and pose that had
            // already arrived, not with whichever branch the runtime happened to pick.
            biased;
            got = reached.async_take() => if let Ok((b, _)) = got { core.on_goal_reached(b.data) },
            got = odom.async_take() => match got {
                Ok((o, _)) => core.on_odom(&o),
                Err(e) => bad_input.warn(format!("odom: {e}")),
            },
            got = grid.async_take() => match got {
                Ok((g, _)) => if let Err(e) = core.on_grid(&g) { bad_input.warn(format!("costmap/grid ignored: {e}")) },
                Err(e) => bad_input.warn(format!("costmap/grid: {e}")),
            },
            got = plans.async_take() => match got {
                Ok((path, _)) => match core.on_plan(&path) {
                    Ok(()) if p.answer_plans => {
                        let c = core.answer(path.header.stamp);
                        send(c, path.header.stamp, &mut stop_log)?
                    }
                    Ok(()) => {}
                    Err(e) => bad_input.warn(format!("plan ignored: {e}")),
                },
                Err(e) => bad_input.warn(format!("plan: {e}")),
            },
            _ = ticker.tick(), if !p.answer_plans => {
                let now = node.now();
                let c = core.tick(now.to_secs_f64());
                send(c, now, &mut stop_log)?
            }
            _ = diagnostics.tick() => {
                let msg = DiagnosticArray { header: Header::new(node.now(), ""), status: vec![core.status(&name)] };
                let _ = status.publish(msg);
            },
            _ = shutdown.wait() => break,
        }
    }
    // Leave the robot stopped.
    let stop = navid_core::control::Command::zero();
    cmd.send(&stop, node.now())?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}
