//! Every image_probe parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each
//! is refused by name, or the probe makes its first frames and its receiver checks them intact,
//! in order, with nothing missing, within seconds.

use std::time::Duration;

use navid_probe::{frame_payload, FrameChecker, ProbeParams};
use navid_ros::param_fuzz::fuzz;

fn send_and_check(params: ProbeParams) -> Result<(), String> {
    if params.frame_count() == 0 {
        return Err("a publisher sends at least one frame".into());
    }
    let mut checker = FrameChecker::new(&params, params.topic.clone());
    let frames = params.frame_count().min(3);
    for seq in 0..frames {
        let t = seq as f64 / params.rate_hz;
        checker.on_frame(&frame_payload(params.seed as u64, seq, params.frame_bytes()), t, t + 0.001);
    }
    let report = checker.finish();
    if (report.received, report.corrupt, report.out_of_order, report.missing) != (frames, 0, 0, 0) {
        return Err(format!("the receiver's report disagrees: {report:?}"));
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_probe_still_checks_frames() {
    let (problems, refused, ran) = fuzz::<ProbeParams, _>(&[], Duration::from_secs(20), send_and_check);
    eprintln!("{refused} refused by name, {ran} accepted and checked");
    assert!(ran > 0 && refused > 0, "{refused} refused, {ran} ran");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
