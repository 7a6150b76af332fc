//! Monocular depth through ONNX models: a model config next to the `.onnx` file
//! ([`config::DepthModelConfig`]), a choice of runtime ([`backend`]), and the estimator that turns
//! a camera image into metric depth at the image's own size ([`estimator::DepthEstimator`]),
//! converting relative-disparity models with a per-frame ground-plane fit.

pub mod augment;
pub mod backend;
pub mod config;
pub mod estimator;

use std::path::PathBuf;

pub use augment::{Augmentation, TestTimeAugmentation};
pub use backend::{activate, Backend, ExecutionProvider, RuntimeOptions};
pub use config::{DepthModelConfig, OutputKind};
pub use estimator::{AugmentedOutput, DepthEstimate, DepthEstimator, ScaleReport};

#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error("depth backend: {0}")]
    Backend(String),
    #[error("{path}: {reason}")]
    Model { path: PathBuf, reason: String },
    #[error("depth inference: {0}")]
    Inference(String),
    #[error("input image: {0}")]
    Input(String),
}
