//! Every planner_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values:
//! each is refused by name, or the node's core loads the bundled model and plans (or says why
//! it skipped a frame) toward a point goal, within seconds and without a panic.

use std::time::Duration;

use navid_core::CostGrid;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::geometry_msgs::Pose;
use navid_msgs::image::{PixelBuffer, PixelEncoding};
use navid_msgs::nav_msgs::Odometry;
use navid_msgs::std_msgs::Header;
use navid_planner_node::{FrameResult, PlannerCore, PlannerParams};
use navid_ros::cost_grid::cost_grid_msg;
use navid_ros::param_fuzz::fuzz;
use navid_ros::ReceivedImage;

fn plan_a_few_frames(params: PlannerParams) -> Result<(), String> {
    let (odom_frame, base_frame) = (params.odom_frame.clone(), params.base_frame.clone());
    let mut core = PlannerCore::new(params).map_err(|e| format!("PlannerCore::new: {e}"))?;
    let (w, h) = (64u32, 48u32);
    let grid = CostGrid::new(0.05, [-3.0, -3.0], 120, 120, vec![0.0; 120 * 120], 0.3).map_err(|e| e.to_string())?;
    let mut answered = 0;
    for i in 0..9 {
        let t = 10.0 + i as f64 * 0.1;
        let data: Vec<u8> = (0..w * h).flat_map(|p| [(p % 251) as u8, 120, (i * 9) as u8]).collect();
        let image = ReceivedImage {
            header: Header::new(Time::from_secs_f64(t), "camera_optical_frame"),
            pixels: PixelBuffer::new(w, h, PixelEncoding::Rgb8, data).map_err(|e| e.to_string())?,
        };
        let mut odom = Odometry { header: Header::new(Time::from_secs_f64(t), &odom_frame), ..Default::default() };
        odom.child_frame_id = base_frame.clone();
        odom.pose.pose = Pose::planar(0.02 * i as f64, 0.0, 0.0);
        let mut results = core.on_image(&image);
        results.extend(core.on_odom(&odom));
        match core.on_grid(&cost_grid_msg(&grid, Header::new(Time::from_secs_f64(t), &odom_frame))) {
            Ok(more) => results.extend(more),
            Err(skip) => return Err(format!("the grid: {skip}")),
        }
        for r in results {
            answered += 1;
            if let FrameResult::Plan(p) = r {
                let finite =
                    p.path.poses.iter().all(|q| q.pose.position.x.is_finite() && q.pose.position.y.is_finite());
                if !finite {
                    return Err("a plan with a non-finite waypoint".into());
                }
            }
        }
    }
    if answered == 0 {
        return Err("no frame was planned or skipped with a reason".into());
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_node_still_answers() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/navid_default");
    let base = vec![
        ("model".to_string(), model.to_string()),
        ("mode".to_string(), "point_goal".to_string()),
        ("point_goal".to_string(), "[2.0, 0.5]".to_string()),
        ("grid_sync".to_string(), "exact".to_string()),
        // Two samples keep each of the accepted cases' cycles short.
        ("samples".to_string(), "2".to_string()),
    ];
    let t = std::time::Instant::now();
    let (problems, refused, ran) = fuzz::<PlannerParams, _>(&base, Duration::from_secs(30), plan_a_few_frames);
    eprintln!("{refused} refused by name, {ran} accepted and answered, in {:.1} s", t.elapsed().as_secs_f64());
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
