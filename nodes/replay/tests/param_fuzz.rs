//! Every replay_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each
//! is refused by name, or the bundled log loads and its playback is planned and paced (every
//! message due at a finite offset, in log-time order) within seconds.

use std::path::Path;
use std::time::Duration;

use navid_replay::{due_after, load, ReplayParams};
use navid_ros::param_fuzz::fuzz;

fn plan_the_replay(params: ReplayParams) -> Result<(), String> {
    let (_, plan) = load(&params).map_err(|e| e.to_string())?;
    let mut last = Duration::ZERO;
    for (topic, message) in &plan.schedule {
        if *topic >= plan.topics.len() {
            return Err(format!("message on topic index {topic} of {}", plan.topics.len()));
        }
        let due = due_after(plan.start_ns, message.log_time, params.rate);
        if due < last {
            return Err(format!("message due at {due:?}, before the previous one at {last:?}"));
        }
        last = due;
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_log_is_planned() {
    let bag = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../bags/sim_indoor_episode.mcap");
    let base = vec![("bag".to_string(), format!("'{}'", bag.display()))];
    let (problems, refused, ran) = fuzz::<ReplayParams, _>(&base, Duration::from_secs(20), plan_the_replay);
    eprintln!("{refused} refused by name, {ran} accepted and planned");
    assert!(ran > 0 && refused > 0, "{refused} refused, {ran} ran");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
