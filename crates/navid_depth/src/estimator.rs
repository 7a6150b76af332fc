//! Camera image → metric depth at the image's size: resize and normalise as the model config
//! says, run the graph, upsample the output back (half-pixel bilinear), convert to metres
//! (metric models directly; relative-disparity models through a ground-plane fit with a fixed
//! fallback), and mark everything outside the model's depth range as unknown (NaN).

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use navid_core::depth_scale::{disparity_scale, DisparityScale, GroundFitConfig, ScaleSource};
use navid_core::resize::{resize_f32_bilinear, resize_rgb};
use navid_core::PinholeCamera;
use ort::ep::ExecutionProviderDispatch;
use ort::session::Session;
use ort::value::Tensor;

use crate::augment::{combine, Augmentation};
use crate::backend::{activate, ExecutionProvider, RuntimeOptions};
use crate::config::{ChannelOrder, DepthModelConfig, OutputKind};
use crate::DepthError;

/// How a frame's depth got its metric scale.
#[derive(Clone, Debug, PartialEq)]
pub enum ScaleReport {
    /// The model outputs metres.
    Metric,
    /// disparity = a / z + b, fitted on the floor.
    GroundFit { a: f64, b: f64, inlier_share: f64, points: usize },
    /// The fit failed (`reason`); depth = a / disparity with the fixed scale.
    Fixed { a: f64, reason: String },
}

impl ScaleReport {
    /// The scale factor a (1 for metric models).
    pub fn scale(&self) -> f64 {
        match self {
            ScaleReport::Metric => 1.0,
            ScaleReport::GroundFit { a, .. } | ScaleReport::Fixed { a, .. } => *a,
        }
    }
}

#[derive(Clone, Debug)]
pub struct DepthEstimate {
    pub width: u32,
    pub height: u32,
    /// Metres along the optical axis, row-major; NaN where unknown.
    pub depth: Vec<f32>,
    pub scale: ScaleReport,
    /// Pixels set to NaN (outside the depth range, not finite, or masked by disagreement).
    pub unknown: usize,
    /// Of those, pixels whose test-time views disagreed (see [`crate::augment`]).
    pub uncertain: usize,
}

/// The camera geometry a relative model needs for its ground fit.
pub struct Mounting<'a> {
    pub camera: &'a PinholeCamera,
    pub base_from_optical: &'a Isometry3<f64>,
}

pub struct DepthEstimator {
    config: DepthModelConfig,
    /// One session per test-time view, so the views run side by side: a network this small
    /// gains little from ONNX Runtime's threads inside one pass, and two one-thread passes at
    /// once take about as long as one.
    sessions: Vec<Session>,
    input_name: String,
    output_name: String,
    model_path: PathBuf,
    runtime: String,
    options: RuntimeOptions,
    augmentation: Augmentation,
}

/// A session of the graph at `onnx` for the process's backend, with `threads` intra-op threads
/// (ONNX Runtime only; 0: its default).
fn build_session(
    onnx: &Path,
    active: &crate::backend::ActiveBackend,
    runtime: &RuntimeOptions,
    threads: usize,
) -> Result<Session, DepthError> {
    fn backend_err<E: std::fmt::Display>(e: E) -> DepthError {
        DepthError::Backend(e.to_string())
    }
    let mut builder = Session::builder(&active.environment).map_err(backend_err)?;
    if active.backend == crate::Backend::Onnxruntime {
        if threads > 0 {
            builder = builder.with_intra_threads(threads).map_err(backend_err)?;
        }
        builder = builder.with_intra_op_spinning(runtime.spin_threads).map_err(backend_err)?;
    }
    if let Some(ep) = provider(runtime.execution_provider) {
        builder = builder.with_execution_providers([ep]).map_err(backend_err)?;
    }
    builder.commit_from_file(onnx).map_err(|e| DepthError::Model { path: onnx.to_path_buf(), reason: e.to_string() })
}

/// A session per view of `augmentation`, sharing out `runtime.threads`.
fn view_sessions(
    onnx: &Path,
    active: &crate::backend::ActiveBackend,
    runtime: &RuntimeOptions,
    augmentation: Augmentation,
) -> Result<Vec<Session>, DepthError> {
    let views = augmentation.mode.views().len();
    (0..views).map(|_| build_session(onnx, active, runtime, threads_per_view(runtime.threads, views))).collect()
}

/// What one pass of the graph gives: (values, output width, output height).
type NetworkOutput = (Vec<f32>, usize, usize);

/// One pass of the graph on prepared input.
fn run_network(
    session: &mut Session,
    input_name: &str,
    output_name: &str,
    data: Vec<f32>,
    iw: u32,
    ih: u32,
) -> Result<NetworkOutput, DepthError> {
    let infer = |e: ort::Error| DepthError::Inference(e.to_string());
    let tensor = Tensor::from_array(([1usize, 3, ih as usize, iw as usize], data)).map_err(infer)?;
    let outputs = session.run(ort::inputs![input_name => tensor]).map_err(infer)?;
    let value = outputs.get(output_name).ok_or_else(|| DepthError::Inference(format!("no output '{output_name}'")))?;
    let (shape, values) = value.try_extract_tensor::<f32>().map_err(infer)?;
    let dims: Vec<i64> = shape.iter().copied().collect();
    match dims.as_slice() {
        [.., h, w] if *h > 0 && *w > 0 && (*h * *w) as usize == values.len() => {
            Ok((values.to_vec(), *w as usize, *h as usize))
        }
        _ => Err(DepthError::Inference(format!("output shape {dims:?} is not one depth image"))),
    }
}

/// The (config, model) files of a model given as a directory (`depth_model.yaml` + `model.onnx`)
/// or as the `.onnx` file (config: `depth_model.yaml` or `<stem>.yaml` beside it).
pub fn model_files(path: &Path) -> Result<(PathBuf, PathBuf), DepthError> {
    let missing = |p: &Path, what: &str| DepthError::Model { path: p.to_path_buf(), reason: format!("missing {what}") };
    if path.is_dir() {
        let (yaml, onnx) = (path.join("depth_model.yaml"), path.join("model.onnx"));
        if !yaml.is_file() {
            return Err(missing(&yaml, "depth model config"));
        }
        if !onnx.is_file() {
            return Err(missing(&onnx, "ONNX model"));
        }
        return Ok((yaml, onnx));
    }
    if !path.is_file() {
        return Err(missing(path, "depth model (a directory or an .onnx file)"));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let candidates = [path.with_extension("yaml"), dir.join("depth_model.yaml")];
    let yaml = candidates.iter().find(|p| p.is_file()).ok_or_else(|| DepthError::Model {
        path: path.to_path_buf(),
        reason: format!("no model config beside it ({} or {})", candidates[0].display(), candidates[1].display()),
    })?;
    Ok((yaml.clone(), path.to_path_buf()))
}

/// Intra-op threads of each view's session: the configured threads shared out (at least one).
fn threads_per_view(threads: usize, views: usize) -> usize {
    if threads == 0 {
        0
    } else {
        (threads / views.max(1)).max(1)
    }
}

fn provider(ep: ExecutionProvider) -> Option<ExecutionProviderDispatch> {
    match ep {
        ExecutionProvider::Cpu => None,
        ExecutionProvider::Cuda => Some(ort::ep::CUDA::default().build().error_on_failure()),
        ExecutionProvider::Tensorrt => Some(ort::ep::TensorRT::default().build().error_on_failure()),
    }
}

impl DepthEstimator {
    pub fn load(path: &Path, runtime: &RuntimeOptions) -> Result<Self, DepthError> {
        let (yaml, onnx) = model_files(path)?;
        let config = DepthModelConfig::from_file(&yaml)?;
        let active = activate(runtime)?;
        let backend = active.backend;
        if backend == crate::Backend::Tract && runtime.execution_provider != ExecutionProvider::Cpu {
            return Err(DepthError::Backend("GPU execution providers need the onnxruntime backend".into()));
        }
        let model_err = |reason: String| DepthError::Model { path: onnx.clone(), reason };
        let augmentation = Augmentation::default();
        let sessions = view_sessions(&onnx, active, runtime, augmentation)?;
        let session = &sessions[0];
        let pick = |wanted: &str, names: Vec<String>, what: &str| -> Result<String, DepthError> {
            if wanted.is_empty() {
                names.first().cloned().ok_or_else(|| model_err(format!("the graph has no {what}")))
            } else if names.iter().any(|n| n == wanted) {
                Ok(wanted.to_string())
            } else {
                Err(model_err(format!("no {what} named '{wanted}' (the graph has {names:?})")))
            }
        };
        let input_name =
            pick(&config.input.name, session.inputs().iter().map(|o| o.name().to_string()).collect(), "input")?;
        let output_name =
            pick(&config.output.name, session.outputs().iter().map(|o| o.name().to_string()).collect(), "output")?;
        Ok(DepthEstimator {
            config,
            sessions,
            input_name,
            output_name,
            model_path: onnx,
            runtime: active.description.clone(),
            options: runtime.clone(),
            augmentation,
        })
    }

    pub fn config(&self) -> &DepthModelConfig {
        &self.config
    }

    /// How `estimate` shows each frame to the network (default: [`Augmentation::default`]);
    /// builds a session per view, each with its share of the intra-op threads.
    pub fn set_augmentation(&mut self, augmentation: Augmentation) -> Result<(), DepthError> {
        if augmentation.mode.views().len() != self.sessions.len() {
            self.sessions = view_sessions(&self.model_path, activate(&self.options)?, &self.options, augmentation)?;
        }
        self.augmentation = augmentation;
        Ok(())
    }

    pub fn augmentation(&self) -> Augmentation {
        self.augmentation
    }

    pub fn model_path(&self) -> &Path {
        &self.model_path
    }

    /// The runtime executing the graph, in words.
    pub fn runtime(&self) -> &str {
        &self.runtime
    }

    /// The network input for a packed RGB8 image: (width, height, NCHW values).
    pub fn prepare(&self, rgb: &[u8], width: u32, height: u32) -> Result<(u32, u32, Vec<f32>), DepthError> {
        let (iw, ih) = self.config.input_size(width, height);
        let resized = resize_rgb(rgb, width as usize, height as usize, iw as usize, ih as usize)
            .map_err(|e| DepthError::Input(e.to_string()))?;
        let spec = &self.config.input;
        let plane = (iw * ih) as usize;
        let mut data = vec![0f32; 3 * plane];
        for c in 0..3 {
            let source = match spec.channel_order {
                ChannelOrder::Rgb => c,
                ChannelOrder::Bgr => 2 - c,
            };
            let (m, s) = (spec.mean[c], spec.std[c]);
            for (dst, px) in data[c * plane..(c + 1) * plane].iter_mut().zip(resized.chunks_exact(3)) {
                *dst = (px[source] as f32 / 255.0 - m) / s;
            }
        }
        Ok((iw, ih, data))
    }

    /// The raw network output (metres or relative disparity) at the image's size, one pass.
    pub fn predict(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<Vec<f32>, DepthError> {
        let (iw, ih, data) = self.prepare(rgb, width, height)?;
        let (values, ow, oh) = run_network(&mut self.sessions[0], &self.input_name, &self.output_name, data, iw, ih)?;
        resize_f32_bilinear(&values, ow, oh, width as usize, height as usize)
            .map_err(|e| DepthError::Inference(e.to_string()))
    }

    /// The raw output with the estimator's test-time augmentation: every view's pass mapped back
    /// and combined, disagreeing pixels NaN. Returns the map and how many pixels were masked.
    pub fn predict_augmented(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<(Vec<f32>, usize), DepthError> {
        let (iw, ih, data) = self.prepare(rgb, width, height)?;
        let aug = self.augmentation;
        let views = aug.mode.views();
        let (input_name, output_name) = (self.input_name.as_str(), self.output_name.as_str());
        // Every view through its own session, side by side.
        let passes: Vec<Result<NetworkOutput, DepthError>> = std::thread::scope(|scope| {
            let running: Vec<_> = self
                .sessions
                .iter_mut()
                .zip(views)
                .map(|(session, view)| {
                    let input = view.apply(&data, iw as usize);
                    scope.spawn(move || run_network(session, input_name, output_name, input, iw, ih))
                })
                .collect();
            running
                .into_iter()
                .map(|pass| pass.join().unwrap_or_else(|_| Err(DepthError::Inference("a depth pass panicked".into()))))
                .collect()
        });
        let mut outputs = Vec::new();
        let mut size = (0, 0);
        for (view, pass) in views.iter().zip(passes) {
            let (values, ow, oh) = pass?;
            if outputs.is_empty() {
                size = (ow, oh);
            } else if size != (ow, oh) {
                return Err(DepthError::Inference("the graph's output size changed between views".into()));
            }
            outputs.push((*view, values));
        }
        let (ow, oh) = size;
        let (combined, masked) = combine(&outputs, ow, oh, ow as f64 / iw as f64, aug.max_disagreement);
        let resized = resize_f32_bilinear(&combined, ow, oh, width as usize, height as usize)
            .map_err(|e| DepthError::Inference(e.to_string()))?;
        Ok((resized, masked * (width * height) as usize / (ow * oh).max(1)))
    }

    /// Metric depth for a packed RGB8 image. Relative models need the camera's `mounting` for the
    /// ground fit; without it (or when the fit fails) `fit.fixed_scale` applies.
    pub fn estimate(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        mounting: Option<Mounting<'_>>,
        fit: &GroundFitConfig,
    ) -> Result<DepthEstimate, DepthError> {
        let (raw, uncertain) = self.predict_augmented(rgb, width, height)?;
        let out = &self.config.output;
        let (mut depth, scale) = match out.kind {
            OutputKind::MetricDepth => (raw, ScaleReport::Metric),
            OutputKind::RelativeDisparity => {
                let (s, why) = match &mounting {
                    Some(m) => disparity_scale(&raw, &m.camera.scaled_to(width, height), m.base_from_optical, fit),
                    None => (
                        DisparityScale { a: fit.fixed_scale, b: 0.0, source: ScaleSource::Fixed },
                        Some("no camera mounting known".to_string()),
                    ),
                };
                let report = match s.source {
                    ScaleSource::GroundFit { inlier_share, points } => {
                        ScaleReport::GroundFit { a: s.a, b: s.b, inlier_share, points }
                    }
                    ScaleSource::Fixed => ScaleReport::Fixed { a: s.a, reason: why.unwrap_or_default() },
                };
                (raw.iter().map(|&d| s.depth(d)).collect(), report)
            }
        };
        let mut unknown = 0;
        for z in depth.iter_mut() {
            if !(z.is_finite() && *z >= out.min_depth_m && *z <= out.max_depth_m) {
                *z = f32::NAN;
                unknown += 1;
            }
        }
        Ok(DepthEstimate { width, height, depth, scale, unknown, uncertain })
    }
}
