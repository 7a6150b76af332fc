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

use crate::augment::{combine, mask_predicted_error, Augmentation};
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
    /// Of those, pixels whose test-time views disagreed or whose predicted error was too large
    /// (see [`crate::augment`]).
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
    /// The graph's error output, when the config names one.
    error_name: Option<String>,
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

/// What one pass of the graph gives, at the graph's output size.
struct NetworkOutput {
    depth: Vec<f32>,
    /// The predicted error, for a model with an error output.
    error: Option<Vec<f32>>,
    width: usize,
    height: usize,
}

/// `predict_augmented`'s result at the image's size.
#[derive(Clone, Debug, PartialEq)]
pub struct AugmentedOutput {
    /// The network's output (metres or relative disparity), NaN where the views disagree.
    pub raw: Vec<f32>,
    /// Pixels the disagreement mask set to NaN.
    pub disagreeing: usize,
    /// The views' median predicted relative error, for a model with an error output while the
    /// augmentation's `max_predicted_error` mask is on (nothing reads it otherwise).
    pub error: Option<Vec<f32>>,
}

/// The graph's output names: depth, and the predicted error if the model has one.
#[derive(Clone, Copy)]
struct OutputNames<'a> {
    depth: &'a str,
    error: Option<&'a str>,
}

/// One pass of the graph on prepared input.
fn run_network(
    session: &mut Session,
    input_name: &str,
    names: OutputNames<'_>,
    data: Vec<f32>,
    iw: u32,
    ih: u32,
) -> Result<NetworkOutput, DepthError> {
    let infer = |e: ort::Error| DepthError::Inference(e.to_string());
    let tensor = Tensor::from_array(([1usize, 3, ih as usize, iw as usize], data)).map_err(infer)?;
    let outputs = session.run(ort::inputs![input_name => tensor]).map_err(infer)?;
    let image = |name: &str| -> Result<(Vec<f32>, usize, usize), DepthError> {
        let value = outputs.get(name).ok_or_else(|| DepthError::Inference(format!("no output '{name}'")))?;
        let (shape, values) = value.try_extract_tensor::<f32>().map_err(infer)?;
        let dims: Vec<i64> = shape.iter().copied().collect();
        match dims.as_slice() {
            [.., h, w] if *h > 0 && *w > 0 && (*h * *w) as usize == values.len() => {
                Ok((values.to_vec(), *w as usize, *h as usize))
            }
            _ => Err(DepthError::Inference(format!("output '{name}' shape {dims:?} is not one image"))),
        }
    };
    let (depth, width, height) = image(names.depth)?;
    let error = match names.error {
        Some(name) => {
            let (error, w, h) = image(name)?;
            if (w, h) != (width, height) {
                return Err(DepthError::Inference(format!(
                    "error output '{name}' is {w}x{h}, the depth {width}x{height}"
                )));
            }
            Some(error)
        }
        None => None,
    };
    Ok(NetworkOutput { depth, error, width, height })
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
        let output_names: Vec<String> = session.outputs().iter().map(|o| o.name().to_string()).collect();
        let output_name = pick(&config.output.name, output_names.clone(), "output")?;
        let error_name = match &config.output.uncertainty {
            Some(u) => Some(pick(&u.name, output_names, "error output")?),
            None => None,
        };
        Ok(DepthEstimator {
            config,
            sessions,
            input_name,
            output_name,
            error_name,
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

    /// Whether the model predicts its own per-pixel error (`output.uncertainty`).
    pub fn predicts_error(&self) -> bool {
        self.error_name.is_some()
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
        let names = OutputNames { depth: &self.output_name, error: None };
        let out = run_network(&mut self.sessions[0], &self.input_name, names, data, iw, ih)?;
        resize_f32_bilinear(&out.depth, out.width, out.height, width as usize, height as usize)
            .map_err(|e| DepthError::Inference(e.to_string()))
    }

    /// The raw output with the estimator's test-time augmentation: every view's pass mapped back
    /// and combined, pixels NaN where the views disagree; for models with an error output, and
    /// with the error mask on, also the views' combined error.
    pub fn predict_augmented(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<AugmentedOutput, DepthError> {
        let (iw, ih, data) = self.prepare(rgb, width, height)?;
        let aug = self.augmentation;
        let views = aug.mode.views();
        let error = self.error_name.as_deref().filter(|_| aug.max_predicted_error > 0.0);
        let names = OutputNames { depth: &self.output_name, error };
        let input_name = self.input_name.as_str();
        // Every view through its own session, side by side.
        let passes: Vec<Result<NetworkOutput, DepthError>> = std::thread::scope(|scope| {
            let running: Vec<_> = self
                .sessions
                .iter_mut()
                .zip(views)
                .map(|(session, view)| {
                    let input = view.apply(&data, iw as usize);
                    scope.spawn(move || run_network(session, input_name, names, input, iw, ih))
                })
                .collect();
            running
                .into_iter()
                .map(|pass| pass.join().unwrap_or_else(|_| Err(DepthError::Inference("a depth pass panicked".into()))))
                .collect()
        });
        let (mut outputs, mut errors) = (Vec::new(), Vec::new());
        let mut size = (0, 0);
        for (view, pass) in views.iter().zip(passes) {
            let pass = pass?;
            if outputs.is_empty() {
                size = (pass.width, pass.height);
            } else if size != (pass.width, pass.height) {
                return Err(DepthError::Inference("the graph's output size changed between views".into()));
            }
            outputs.push((*view, pass.depth));
            if let Some(error) = pass.error {
                errors.push((*view, error));
            }
        }
        let (ow, oh) = size;
        let scale = ow as f64 / iw as f64;
        let (combined, masked) = combine(&outputs, ow, oh, scale, aug.max_disagreement);
        let to_image = |map: &[f32]| {
            resize_f32_bilinear(map, ow, oh, width as usize, height as usize)
                .map_err(|e| DepthError::Inference(e.to_string()))
        };
        let error = match errors.is_empty() {
            true => None,
            false => Some(to_image(&combine(&errors, ow, oh, scale, 0.0).0)?),
        };
        Ok(AugmentedOutput {
            raw: to_image(&combined)?,
            disagreeing: masked * (width * height) as usize / (ow * oh).max(1),
            error,
        })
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
        let AugmentedOutput { raw, disagreeing, error } = self.predict_augmented(rgb, width, height)?;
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
        let uncertain = disagreeing
            + error.map_or(0, |e| mask_predicted_error(&mut depth, &e, self.augmentation.max_predicted_error));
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
