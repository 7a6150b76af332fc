//! Every depth_node parameter given NaN, ±inf, 0, negative, huge and wrongly typed values: each
//! is refused by name, or the node's core loads the bundled depth model and answers a frame.

use std::time::Duration;

use navid_depth_node::{DepthCore, DepthParams};
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::image::{PixelBuffer, PixelEncoding};
use navid_msgs::sensor_msgs::CameraInfo;
use navid_msgs::std_msgs::Header;
use navid_ros::param_fuzz::fuzz;
use navid_ros::ReceivedImage;

fn one_frame(params: DepthParams) -> Result<(), String> {
    let mut core = DepthCore::new(params).map_err(|e| format!("DepthCore::new: {e}"))?;
    let info = CameraInfo {
        width: 160,
        height: 120,
        k: [80.0, 0.0, 80.0, 0.0, 80.0, 60.0, 0.0, 0.0, 1.0],
        ..Default::default()
    };
    let _ = core.on_camera_info(info);
    let data = (0..160 * 120 * 3).map(|i| (i * 7 % 251) as u8).collect();
    let image = ReceivedImage {
        header: Header::new(Time::from_nanos(1), "camera_optical_frame"),
        pixels: PixelBuffer::new(160, 120, PixelEncoding::Rgb8, data).map_err(|e| e.to_string())?,
    };
    // A frame may be refused with a reason (a mounting that TF must give, say); it must not panic.
    if let Ok(Some(frame)) = core.on_image(image) {
        let depth = frame.depth.to_pixel_buffer().and_then(|b| b.to_f32()).map_err(|e| e.to_string())?;
        if depth.iter().any(|z| z.is_infinite() || *z < 0.0) {
            return Err("depth holds an infinite or negative value (invalid pixels are NaN)".into());
        }
    }
    Ok(())
}

#[test]
fn every_bad_parameter_is_refused_by_name_or_the_node_still_answers() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/navid_depth");
    let base = vec![("model".to_string(), model.to_string()), ("backend".to_string(), "tract".to_string())];
    let (problems, refused, ran) = fuzz::<DepthParams, _>(&base, Duration::from_secs(30), one_frame);
    eprintln!("{refused} refused by name, {ran} accepted and answered");
    assert!(problems.is_empty(), "{} problems:\n{}", problems.len(), problems.join("\n"));
}
