//! navid's diffusion-policy networks in candle. Module trees and parameter names follow NoMaD's
//! (diffusion_policy's ConditionalUnet1D, ...), so a converted NoMaD checkpoint and the weights
//! exported by `training/` load without renaming; a missing or mis-shaped tensor is an error
//! naming it.

pub mod config;
pub mod context;
pub mod cpu;
pub mod denormals;
pub mod efficientnet;
pub mod fused;
pub mod load;
pub mod planner;
pub mod policy;
pub mod preprocess;
pub mod sampling;
pub mod unet1d;

pub use config::{EncoderConfig, ModelConfig, PointGoalConfig};
pub use context::{ContextConfig, ContextTransformer, DistanceHead};
pub use efficientnet::EfficientNetB0;
pub use load::{load_policy, load_tensors, parameter_count, policy_from_tensors};
pub use policy::{GoalInput, ImageEncoder, ObsTokenCache, PointGoalEncoder, Policy, PolicyConfig, SmallCnnEncoder};
pub use unet1d::{ConditionalUnet1D, UnetConfig};

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Ddpm(#[from] navid_core::ddpm::DdpmError),
    #[error("model config: {0}")]
    Config(String),
}
