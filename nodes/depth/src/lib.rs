//! The logic of `depth_node`: parameters, and a state machine that turns each camera image (with
//! the latest CameraInfo and, for relative models, the camera mounting) into a 32FC1 depth image
//! in metres with NaN where unknown, plus its diagnostics. The binary moves messages over DDS and
//! runs this on a worker thread.

use std::path::PathBuf;
use std::time::Instant;

use nalgebra::Isometry3;
use navid_core::camera::optical_mount;
use navid_core::depth_filter::remove_flying_pixels;
use navid_core::depth_scale::GroundFitConfig;
use navid_core::PinholeCamera;
use navid_depth::estimator::Mounting;
use navid_depth::{
    Augmentation, Backend, DepthError, DepthEstimator, ExecutionProvider, OutputKind, RuntimeOptions, ScaleReport,
    TestTimeAugmentation,
};
use navid_msgs::diagnostic_msgs::{DiagnosticStatus, KeyValue};
use navid_msgs::image::PixelBuffer;
use navid_msgs::sensor_msgs::{CameraInfo, Image};
use navid_msgs::tf2_msgs::TFMessage;
use navid_ros::diagnostics::RejectionCounts;
use navid_ros::params::{require_period, require_pose_or_empty, require_within};
use navid_ros::qos::SubscriptionQos;
use navid_ros::tf::TfTree;
use navid_ros::{require, ImageTransport, NodeParameters, ParamError, ReceivedImage};
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DepthParams {
    /// A model directory (depth_model.yaml + model.onnx) or an .onnx file with its YAML beside it.
    /// Relative paths are tried from the working directory, then from $NAVID_HOME.
    pub model: String,
    pub backend: Backend,
    /// libonnxruntime.so for the onnxruntime backend; empty: ORT_DYLIB_PATH, then the Python
    /// onnxruntime package.
    pub onnxruntime_library: String,
    pub execution_provider: ExecutionProvider,
    /// Intra-op threads of ONNX Runtime (0: its default).
    pub threads: i64,
    /// ONNX Runtime's threads busy-wait between frames (its own default; off: they sleep and
    /// leave the CPU to the other nodes).
    pub spin_threads: bool,
    pub image_transport: ImageTransport,
    pub image_qos: SubscriptionQos,
    /// Drop a waiting frame when a newer one arrives (on a robot); `false` processes every
    /// frame (offline replays that must be complete).
    pub drop_frames: bool,
    /// Pose of the camera body frame (x forward, z up) in base_link: [x, y, z, roll, pitch, yaw]
    /// (metres, radians). Empty: from TF (base_link → the image's frame). Used by
    /// relative-disparity models for the ground fit.
    pub base_from_camera: Vec<f64>,
    /// Relative models: depth = fixed_scale / disparity when the ground fit fails.
    pub fixed_scale: f64,
    /// Relative models: the fit uses rows below this fraction of the image height.
    pub ground_region_start: f64,
    /// Relative models: floor points farther than this are not fitted.
    pub max_ground_depth_m: f64,
    /// Depth farther than this is unknown (NaN): monocular error grows with distance.
    pub max_depth_m: f64,
    /// Pixels whose depth jumps by more than this share to a neighbour's are unknown (flying
    /// pixels at object edges); 0 turns the filter off.
    pub edge_filter_ratio: f64,
    /// How the network sees each frame: none (once), flip (the frame and its mirror image),
    /// flip_shift (both, also shifted sideways: four passes).
    pub test_time_augmentation: TestTimeAugmentation,
    /// With more than one view, pixels whose views disagree by more than this (standard
    /// deviation over mean) are unknown: a per-pixel confidence. 0 keeps every pixel.
    pub max_disagreement: f64,
    /// For models that predict their own error (`output.uncertainty` in the model config):
    /// pixels whose predicted relative error exceeds this are unknown. 0 keeps every pixel.
    pub max_predicted_error: f64,
    pub diagnostics_period_s: f64,
}

impl Default for DepthParams {
    fn default() -> Self {
        let fit = GroundFitConfig::default();
        let augmentation = Augmentation::default();
        DepthParams {
            model: "models/navid_depth".into(),
            backend: Backend::Auto,
            onnxruntime_library: String::new(),
            execution_provider: ExecutionProvider::Cpu,
            threads: 2,
            spin_threads: false,
            image_transport: ImageTransport::Raw,
            image_qos: SubscriptionQos::SensorData,
            drop_frames: true,
            base_from_camera: Vec::new(),
            fixed_scale: fit.fixed_scale,
            ground_region_start: fit.lower_region_start,
            max_ground_depth_m: fit.max_ground_depth_m,
            max_depth_m: 6.0,
            edge_filter_ratio: 0.05,
            test_time_augmentation: augmentation.mode,
            max_disagreement: augmentation.max_disagreement as f64,
            max_predicted_error: augmentation.max_predicted_error as f64,
            diagnostics_period_s: 1.0,
        }
    }
}

impl NodeParameters for DepthParams {
    fn validate(&self) -> Result<(), ParamError> {
        require(!self.model.is_empty(), "model", &self.model, "is required (a depth model directory)")?;
        require_pose_or_empty("base_from_camera", &self.base_from_camera)?;
        require(
            self.fixed_scale > 0.0 && self.fixed_scale.is_finite(),
            "fixed_scale",
            self.fixed_scale,
            "must be positive",
        )?;
        require(
            (0.0..1.0).contains(&self.ground_region_start),
            "ground_region_start",
            self.ground_region_start,
            "must be in [0, 1)",
        )?;
        require_within("max_ground_depth_m", self.max_ground_depth_m, 0.01, 1000.0)?;
        require_within("max_depth_m", self.max_depth_m, 0.01, 1000.0)?;
        require_within("fixed_scale", self.fixed_scale, 1e-6, 1e6)?;
        require(
            (0.0..1.0).contains(&self.edge_filter_ratio),
            "edge_filter_ratio",
            self.edge_filter_ratio,
            "must be in [0, 1)",
        )?;
        require((0..=64).contains(&self.threads), "threads", self.threads, "must be in 0..64")?;
        require(
            self.max_disagreement >= 0.0 && self.max_disagreement.is_finite(),
            "max_disagreement",
            self.max_disagreement,
            "must be non-negative",
        )?;
        require(
            self.max_predicted_error >= 0.0 && self.max_predicted_error.is_finite(),
            "max_predicted_error",
            self.max_predicted_error,
            "must be non-negative",
        )?;
        require_period("diagnostics_period_s", self.diagnostics_period_s)?;
        Ok(())
    }
}

impl DepthParams {
    pub fn runtime(&self) -> RuntimeOptions {
        RuntimeOptions {
            backend: self.backend,
            onnxruntime_library: (!self.onnxruntime_library.is_empty())
                .then(|| PathBuf::from(&self.onnxruntime_library)),
            execution_provider: self.execution_provider,
            threads: self.threads as usize,
            spin_threads: self.spin_threads,
        }
    }

    pub fn augmentation(&self) -> Augmentation {
        Augmentation {
            mode: self.test_time_augmentation,
            max_disagreement: self.max_disagreement as f32,
            max_predicted_error: self.max_predicted_error as f32,
        }
    }

    pub fn ground_fit(&self) -> GroundFitConfig {
        GroundFitConfig {
            fixed_scale: self.fixed_scale,
            lower_region_start: self.ground_region_start,
            max_ground_depth_m: self.max_ground_depth_m,
            ..GroundFitConfig::default()
        }
    }

    /// `base_from_camera` as base_link ← optical frame, when given.
    pub fn base_from_optical(&self) -> Option<Isometry3<f64>> {
        optical_mount(&self.base_from_camera)
    }
}

pub use navid_ros::paths::resolve_data_path;

#[derive(Debug, thiserror::Error)]
pub enum DepthNodeError {
    #[error(transparent)]
    Model(#[from] DepthError),
    #[error("loading the depth model (parameter 'model' = '{path}'): {source}")]
    Load { path: String, source: DepthError },
    /// `kind`: the reason's name on /diagnostics (`frames_rejected.<kind>`).
    #[error("image at {stamp}: {reason}")]
    Frame { stamp: String, kind: &'static str, reason: String },
}

impl DepthNodeError {
    /// The short name /diagnostics counts this rejection under.
    pub fn reason(&self) -> &'static str {
        match self {
            DepthNodeError::Model(_) => "inference",
            DepthNodeError::Load { .. } => "model_load",
            DepthNodeError::Frame { kind, .. } => kind,
        }
    }
}

#[derive(Default, Clone, Debug)]
struct Counters {
    received: u64,
    published: u64,
    rejected: RejectionCounts,
    waiting_for_info: u64,
}

/// One output frame: the depth image and the CameraInfo it was computed with.
pub struct DepthFrame {
    pub depth: Image,
    pub camera_info: CameraInfo,
    pub scale: ScaleReport,
}

pub struct DepthCore {
    params: DepthParams,
    estimator: DepthEstimator,
    camera_info: Option<CameraInfo>,
    /// The newest frame that came before any CameraInfo.
    held: Option<ReceivedImage>,
    tf: TfTree,
    fit: GroundFitConfig,
    counters: Counters,
    last_scale: Option<ScaleReport>,
    last_unknown_share: f64,
    last_uncertain_share: f64,
    last_inference_ms: f64,
    last_error: Option<String>,
}

impl DepthCore {
    pub fn new(params: DepthParams) -> Result<Self, DepthNodeError> {
        let mut estimator = DepthEstimator::load(&resolve_data_path(&params.model), &params.runtime())
            .map_err(|source| DepthNodeError::Load { path: params.model.clone(), source })?;
        estimator.set_augmentation(params.augmentation())?;
        let fit = params.ground_fit();
        Ok(DepthCore {
            params,
            estimator,
            camera_info: None,
            held: None,
            tf: TfTree::default(),
            fit,
            counters: Counters::default(),
            last_scale: None,
            last_unknown_share: 0.0,
            last_uncertain_share: 0.0,
            last_inference_ms: 0.0,
            last_error: None,
        })
    }

    pub fn estimator(&self) -> &DepthEstimator {
        &self.estimator
    }

    /// The latest calibration. A frame that arrived before the first one is processed now.
    pub fn on_camera_info(&mut self, info: CameraInfo) -> Option<Result<Option<DepthFrame>, DepthNodeError>> {
        self.camera_info = Some(info);
        let held = self.held.take()?;
        self.counters.waiting_for_info -= 1;
        let result = self.process(held);
        Some(self.record(result).map(Some))
    }

    pub fn on_tf(&mut self, msg: &TFMessage) {
        self.tf.add(&msg.transforms);
    }

    /// The depth for one camera image; `Ok(None)` while no CameraInfo has arrived (the newest
    /// such frame is held until it does: image and info travel on separate topics).
    pub fn on_image(&mut self, image: ReceivedImage) -> Result<Option<DepthFrame>, DepthNodeError> {
        self.counters.received += 1;
        if self.camera_info.is_none() {
            self.held = Some(image);
            self.counters.waiting_for_info += 1;
            return Ok(None);
        }
        let result = self.process(image);
        self.record(result).map(Some)
    }

    /// Count a processed frame's outcome.
    fn record(&mut self, result: Result<DepthFrame, DepthNodeError>) -> Result<DepthFrame, DepthNodeError> {
        match &result {
            Ok(_) => {
                self.counters.published += 1;
                self.last_error = None;
            }
            Err(e) => {
                self.counters.rejected.add(e.reason());
                self.last_error = Some(e.to_string());
            }
        }
        result
    }

    /// Needs the CameraInfo (callers hold frames until it has come).
    fn process(&mut self, image: ReceivedImage) -> Result<DepthFrame, DepthNodeError> {
        let stamp = format!("{:.3} s", image.header.stamp.to_secs_f64());
        let frame_err =
            |kind: &'static str, reason: String| DepthNodeError::Frame { stamp: stamp.clone(), kind, reason };
        let info = self.camera_info.clone().ok_or_else(|| frame_err("no_camera_info", "no camera_info yet".into()))?;
        let (w, h) = (image.pixels.width, image.pixels.height);
        if (info.width, info.height) != (w, h) {
            let why = format!("CameraInfo is {}x{} but the image is {w}x{h}", info.width, info.height);
            return Err(frame_err("size_mismatch", why));
        }
        let rgb = image.pixels.to_rgb8().map_err(|e| frame_err("image", e.to_string()))?;
        let camera =
            PinholeCamera::from_k(&info.k, w, h).map_err(|e| frame_err("camera_info", format!("CameraInfo: {e}")))?;
        let base_from_optical =
            self.params.base_from_optical().or_else(|| self.tf.lookup("base_link", &image.header.frame_id));
        let mounting = base_from_optical.as_ref().map(|b| Mounting { camera: &camera, base_from_optical: b });
        let started = Instant::now();
        let mut estimate = self.estimator.estimate(&rgb, w, h, mounting, &self.fit)?;
        let max = self.params.max_depth_m as f32;
        for z in estimate.depth.iter_mut().filter(|z| **z > max) {
            *z = f32::NAN;
            estimate.unknown += 1;
        }
        estimate.unknown +=
            remove_flying_pixels(&mut estimate.depth, w as usize, h as usize, self.params.edge_filter_ratio as f32);
        self.last_inference_ms = started.elapsed().as_secs_f64() * 1e3;
        self.last_unknown_share = estimate.unknown as f64 / (w as f64 * h as f64);
        self.last_uncertain_share = estimate.uncertain as f64 / (w as f64 * h as f64);
        self.last_scale = Some(estimate.scale.clone());
        let pixels = PixelBuffer::from_f32(w, h, &estimate.depth).map_err(|e| frame_err("output", e.to_string()))?;
        let depth = pixels.to_image(image.header.clone());
        let camera_info = CameraInfo { header: image.header, ..info };
        Ok(DepthFrame { depth, camera_info, scale: estimate.scale })
    }

    /// The node's diagnostic status; `dropped` comes from the frame queue.
    pub fn status(&self, node_name: &str, dropped: u64) -> DiagnosticStatus {
        let c = &self.counters;
        let config = self.estimator.config();
        let mut values = vec![
            KeyValue::new("model", self.estimator.model_path().display()),
            KeyValue::new("runtime", self.estimator.runtime()),
            KeyValue::new("frames_received", c.received),
            KeyValue::new("frames_published", c.published),
            KeyValue::new("frames_dropped", dropped),
            KeyValue::new("frames_rejected", c.rejected.total()),
            KeyValue::new("frames_waiting_for_camera_info", c.waiting_for_info),
            KeyValue::new("last_inference_ms", format!("{:.1}", self.last_inference_ms)),
            KeyValue::new("last_unknown_share", format!("{:.3}", self.last_unknown_share)),
            KeyValue::new("test_time_augmentation", self.estimator.augmentation().mode.as_str()),
            KeyValue::new("last_uncertain_share", format!("{:.3}", self.last_uncertain_share)),
            KeyValue::new("predicts_error", self.estimator.predicts_error()),
        ];
        values.extend(c.rejected.key_values("frames_rejected"));
        if config.output.kind == OutputKind::RelativeDisparity {
            let (source, a, b, note) = match &self.last_scale {
                Some(ScaleReport::GroundFit { a, b, inlier_share, .. }) => {
                    ("ground_fit", *a, *b, format!("{:.0} % inliers", 100.0 * inlier_share))
                }
                Some(ScaleReport::Fixed { a, reason }) => ("fixed", *a, 0.0, reason.clone()),
                _ => ("none", 0.0, 0.0, String::new()),
            };
            values.push(KeyValue::new("scale_source", source));
            values.push(KeyValue::new("scale_a", format!("{a:.5}")));
            values.push(KeyValue::new("scale_b", format!("{b:.5}")));
            values.push(KeyValue::new("scale_note", note));
        }
        let (level, message) = if let Some(e) = &self.last_error {
            (DiagnosticStatus::ERROR, e.clone())
        } else if self.camera_info.is_none() {
            (DiagnosticStatus::WARN, "waiting for camera_info".to_string())
        } else if matches!(self.last_scale, Some(ScaleReport::Fixed { .. })) {
            (DiagnosticStatus::WARN, "ground fit failed; using the fixed scale".to_string())
        } else if c.published == 0 {
            (DiagnosticStatus::WARN, "no frame yet".to_string())
        } else {
            (DiagnosticStatus::OK, format!("{} frames", c.published))
        };
        DiagnosticStatus {
            level,
            name: format!("{node_name}: depth"),
            message,
            hardware_id: config.name.clone(),
            values,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use navid_msgs::builtin_interfaces::Time;
    use navid_msgs::image::PixelEncoding;
    use navid_msgs::std_msgs::Header;
    use std::path::Path;

    fn core(model: &str, base_from_camera: Vec<f64>) -> DepthCore {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let params = DepthParams {
            model: root.join(model).display().to_string(),
            backend: Backend::Tract,
            base_from_camera,
            ..Default::default()
        };
        params.validate().unwrap();
        DepthCore::new(params).unwrap()
    }

    fn info(w: u32, h: u32) -> CameraInfo {
        CameraInfo { width: w, height: h, k: [80.0, 0.0, 80.0, 0.0, 80.0, 60.0, 0.0, 0.0, 1.0], ..Default::default() }
    }

    fn image(encoding: PixelEncoding, stamp_ns: i64) -> ReceivedImage {
        let bytes = 160 * 120 * encoding.bytes_per_pixel();
        let data = (0..bytes).map(|i| (i * 7 % 251) as u8).collect();
        ReceivedImage {
            header: Header::new(Time::from_nanos(stamp_ns), "camera_optical_frame"),
            pixels: PixelBuffer::new(160, 120, encoding, data).unwrap(),
        }
    }

    #[test]
    fn frames_before_camera_info_wait_and_bad_frames_are_rejected_with_reasons() {
        let mut c = core("models/navid_depth", Vec::new());
        assert!(c.on_image(image(PixelEncoding::Rgb8, 1)).unwrap().is_none());
        assert_eq!(c.status("/depth_node", 0).level, DiagnosticStatus::WARN);
        // The held frame comes out when the calibration arrives, stamped as it was.
        let frame = c.on_camera_info(info(160, 120)).expect("the held frame").unwrap().unwrap();
        assert_eq!(frame.depth.encoding, "32FC1");
        assert_eq!(frame.depth.header.stamp, Time::from_nanos(1));
        assert_eq!(frame.camera_info.header, frame.depth.header);
        let depth = frame.depth.to_pixel_buffer().unwrap().to_f32().unwrap();
        assert!(depth.iter().all(|z| z.is_nan() || (0.05..=6.0).contains(z)), "NaN or within the depth range");
        let status = c.status("/depth_node", 0);
        let value = |key: &str| status.values.iter().find(|kv| kv.key == key).map(|kv| kv.value.clone());
        assert_eq!(value("test_time_augmentation").as_deref(), Some("flip"));
        let masked: f64 = value("last_uncertain_share").unwrap().parse().unwrap();
        assert!((0.0..=1.0).contains(&masked), "{masked}");
        // bgr8 and mono8 work; a depth image as input does not.
        assert!(c.on_image(image(PixelEncoding::Bgr8, 2)).unwrap().is_some());
        assert!(c.on_image(image(PixelEncoding::Mono8, 3)).unwrap().is_some());
        let err = c.on_image(image(PixelEncoding::Float32, 4)).err().unwrap();
        assert!(err.to_string().contains("32FC1"), "{err}");
        assert_eq!(c.status("/depth_node", 0).level, DiagnosticStatus::ERROR);
        c.on_camera_info(info(320, 240));
        let err = c.on_image(image(PixelEncoding::Rgb8, 5)).err().unwrap();
        assert!(err.to_string().contains("320x240"), "{err}");
        let s = c.status("/depth_node", 7);
        let value = |k: &str| s.values.iter().find(|v| v.key == k).map(|v| v.value.clone()).unwrap();
        assert_eq!(
            (value("frames_received"), value("frames_published"), value("frames_rejected")),
            ("5".into(), "3".into(), "2".into())
        );
        // Counted by reason: the float image does not convert, the 160x120 one meets 320x240.
        let reasons: Vec<(String, String)> = s
            .values
            .iter()
            .filter(|v| v.key.starts_with("frames_rejected."))
            .map(|v| (v.key.clone(), v.value.clone()))
            .collect();
        assert_eq!(
            reasons,
            [
                ("frames_rejected.image".to_string(), "1".to_string()),
                ("frames_rejected.size_mismatch".into(), "1".into())
            ]
        );
        assert_eq!(value("frames_dropped"), "7");
    }

    #[test]
    fn relative_models_report_their_fitted_scale() {
        let model = "crates/navid_depth/tests/fixtures/relative_floor";
        let mut c = core(model, vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0]);
        c.on_camera_info(info(160, 120));
        let frame = c.on_image(image(PixelEncoding::Rgb8, 1)).unwrap().unwrap();
        assert!(matches!(frame.scale, ScaleReport::GroundFit { .. }), "{:?}", frame.scale);
        let s = c.status("/depth_node", 0);
        let value = |k: &str| s.values.iter().find(|v| v.key == k).map(|v| v.value.clone()).unwrap();
        assert_eq!(value("scale_source"), "ground_fit");
        assert!((value("scale_a").parse::<f64>().unwrap() - 2.0).abs() < 0.02);
        // Without any mounting (no parameter, no TF) it falls back and warns.
        let mut c = core(model, Vec::new());
        c.on_camera_info(info(160, 120));
        c.on_image(image(PixelEncoding::Rgb8, 1)).unwrap().unwrap();
        let s = c.status("/depth_node", 0);
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert!(s.values.iter().any(|v| v.key == "scale_source" && v.value == "fixed"));
    }

    /// Depth Anything V2's architecture (the reduced fixture of tools/make_dav2_onnx.py) through
    /// depth_node's core: a 32FC1 image at the camera's size in the camera's frame, stamped like
    /// the frame, metric scale from the floor fit or the fixed fallback, nothing outside the
    /// model's depth range.
    #[test]
    fn depth_anything_v2_runs_through_the_core() {
        let model = "crates/navid_depth/tests/fixtures/dav2_reduced";
        let mut c = core(model, vec![0.0, 0.0, 0.5, 0.0, 0.0, 0.0]);
        c.on_camera_info(info(160, 120));
        let frame = c.on_image(image(PixelEncoding::Rgb8, 42)).unwrap().unwrap();
        let d = &frame.depth;
        assert_eq!((d.width, d.height, d.encoding.as_str()), (160, 120, "32FC1"));
        assert_eq!(d.header.frame_id, "camera_optical_frame");
        assert_eq!(d.header.stamp, Time::from_nanos(42));
        assert!(matches!(frame.scale, ScaleReport::GroundFit { .. } | ScaleReport::Fixed { .. }), "{:?}", frame.scale);
        let values = d.to_pixel_buffer().unwrap().to_f32().unwrap();
        assert!(values.iter().all(|z| z.is_nan() || (0.0..=20.0).contains(z)), "depth outside the model's range");
    }

    #[test]
    fn bad_parameters_are_refused() {
        let bad = DepthParams { base_from_camera: vec![0.0; 5], ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("base_from_camera"));
        let bad = DepthParams { edge_filter_ratio: 1.5, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("edge_filter_ratio"));
        let bad = DepthParams { max_disagreement: -0.1, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("max_disagreement"));
        let bad = DepthParams { max_predicted_error: f64::NAN, ..Default::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("max_predicted_error"));
        // The node's defaults are the estimator's.
        assert_eq!(DepthParams::default().augmentation(), Augmentation::default());
        let missing = DepthParams { model: "/nonexistent/model".into(), backend: Backend::Tract, ..Default::default() };
        let err = DepthCore::new(missing).err().unwrap();
        assert!(err.to_string().contains("/nonexistent/model"), "{err}");
    }
}
