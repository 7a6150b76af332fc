//! Every sim_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each is
//! refused by name, or the simulator starts in an evaluation world, takes commands and renders.

use std::time::Duration;

use navid_ros::param_fuzz::fuzz;
use navid_sim_node::{SimCore, SimParams};

fn run_a_second(params: SimParams) -> Result<(), String> {
    let mut core = SimCore::new(&params).map_err(|e| format!("SimCore::new: {e}"))?;
    for _ in 0..20 {
        core.command(0.3, 0.2);
        core.advance(false);
        let _ = core.outputs();
        if core.finished().is_some() {
            break;
        }
    }
    let pose = core.simulator().robot.pose;
    if !(pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite()) {
        return Err(format!("the robot's pose is not finite: {pose:?}"));
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_simulator_still_runs() {
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/../../worlds/eval/indoor_07.yaml");
    let base = vec![("world".to_string(), world.to_string())];
    let (problems, refused, ran) = fuzz::<SimParams, _>(&base, Duration::from_secs(30), run_a_second);
    eprintln!("{refused} refused by name, {ran} accepted and ran");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
