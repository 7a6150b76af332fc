//! Every costmap_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each
//! is refused by name, or the node's core starts, fuses a frame and publishes a finite map.

use std::time::Duration;

use navid_costmap_node::{CostmapCore, CostmapParams, FrameError};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::image::PixelBuffer;
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::sensor_msgs::CameraInfo;
use navid_msgs::std_msgs::Header;
use navid_ros::param_fuzz::fuzz;

fn one_frame(params: CostmapParams) -> Result<(), String> {
    let mut core = CostmapCore::new(params).map_err(|e| format!("CostmapCore::new: {e}"))?;
    let info = CameraInfo {
        header: Header::new(Time::default(), "camera_optical"),
        width: 64,
        height: 48,
        k: [32.0, 0.0, 32.0, 0.0, 32.0, 24.0, 0.0, 0.0, 1.0],
        ..Default::default()
    };
    core.on_camera_info(info);
    for t in [0.0, 1.0] {
        let mut o = Odometry::default();
        o.header.stamp = Time::from_nanos((t * 1e9) as i64);
        o.pose.pose.orientation.w = 1.0;
        core.on_odom(&o);
    }
    let depth = PixelBuffer::from_f32(64, 48, &vec![2.0; 64 * 48])
        .map_err(|e| e.to_string())?
        .to_image(Header::new(Time::from_nanos(500_000_000), "camera_optical"));
    let out = match core.on_depth(&depth) {
        Ok(out) => out,
        // `base_from_camera:=[]` asks for the mounting on /tf_static: a reason, not a failure.
        Err(FrameError::NoMounting { .. }) => return Ok(()),
        Err(e) => return Err(format!("the frame: {e}")),
    };
    if out.cost_grid.data.iter().any(|c| !c.is_finite()) {
        return Err("the cost grid holds a non-finite cost".into());
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_node_still_answers() {
    // The camera mounting as a parameter, so a frame can be fused without /tf_static.
    let base = vec![("base_from_camera".to_string(), "[0.0, 0.0, 0.5, 0.0, 0.0, 0.0]".to_string())];
    let (problems, refused, ran) = fuzz::<CostmapParams, _>(&base, Duration::from_secs(20), one_frame);
    eprintln!("{refused} refused by name, {ran} accepted and answered");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
