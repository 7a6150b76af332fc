//! Every controller_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values:
//! each is refused by name, or the node's core starts and answers a plan with a command within
//! the hard limits.

use std::time::Duration;

use navid_controller_node::{ControllerCore, ControllerParams};
use navid_core::control::{HARD_MAX_ANGULAR_RPS, HARD_MAX_LINEAR_MPS};
use navid_core::costgrid::CostGrid;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::{Pose, PoseStamped};
use navid_msgs::nav_msgs::{Odometry, Path};
use navid_msgs::std_msgs::Header;
use navid_ros::param_fuzz::fuzz;

fn drive(params: ControllerParams) -> Result<(), String> {
    let (odom_frame, base_frame) = (params.odom_frame.clone(), params.base_frame.clone());
    let mut core = ControllerCore::new(params).map_err(|e| format!("ControllerCore::new: {e}"))?;
    let grid = CostGrid::new(0.1, [-2.0, -2.0], 40, 40, vec![0.0; 1600], 0.3).map_err(|e| e.to_string())?;
    core.on_grid(&navid_ros::cost_grid::cost_grid_msg(&grid, Header::new(Time::from_secs_f64(0.9), &odom_frame)))
        .map_err(|e| format!("the grid: {e}"))?;
    for k in 0..40 {
        let t = 1.0 + 0.05 * k as f64;
        let mut odom = Odometry { header: Header::new(Time::from_secs_f64(t), &odom_frame), ..Default::default() };
        odom.pose.pose = Pose::planar(0.02 * k as f64, 0.0, 0.0);
        core.on_odom(&odom);
        let header = Header::new(Time::from_secs_f64(t), &base_frame);
        let poses = (1..=8)
            .map(|i| PoseStamped { header: header.clone(), pose: Pose::planar(0.1 * i as f64, 0.05 * i as f64, 0.0) })
            .collect();
        core.on_plan(&Path { header, poses }).map_err(|e| format!("the plan: {e}"))?;
        for cmd in [core.tick(t + 0.01), core.answer(Time::from_secs_f64(t))] {
            let (v, w) = (cmd.twist.linear, cmd.twist.angular);
            if !(v.abs() <= HARD_MAX_LINEAR_MPS && w.abs() <= HARD_MAX_ANGULAR_RPS) {
                return Err(format!("command ({v}, {w}) outside the hard limits"));
            }
        }
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_node_still_answers() {
    let (problems, refused, ran) = fuzz::<ControllerParams, _>(&[], Duration::from_secs(20), drive);
    eprintln!("{refused} refused by name, {ran} accepted and answered");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
