//! `model.yaml`: the architecture, input and action conventions stored next to the weights
//! (`model.safetensors`), so that a model directory is self-describing.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::context::ContextConfig;
use crate::policy::PolicyConfig;
use crate::unet1d::UnetConfig;
use crate::ModelError;

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EncoderConfig {
    /// navid's compact CNN (stride-2 3x3 conv + GroupNorm + SiLU per width).
    SmallCnn { widths: Vec<usize> },
    /// NoMaD's EfficientNet-B0 with GroupNorm.
    EfficientnetB0,
}

/// The expert positions a model's waypoints were trained on (`navid_training.train --waypoints`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum WaypointLabels {
    /// NoMaD's: the positions at the next `trajectory_length` frames (all at the robot while it
    /// turns in place).
    #[default]
    Time,
    /// Points `k * metric_waypoint_spacing_m` metres along the expert's future path: the way it
    /// drives next, also while it turns in place first.
    Path,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UnetSection {
    pub step_embed_dim: usize,
    pub down_dims: Vec<usize>,
    pub kernel_size: usize,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImageNormalisation {
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// A point-goal input: the goal's position in base_link through a small MLP into the goal token
/// (`vision_encoder.point_goal_encoder`), as NoMaD-P / ViNT-P take point goals.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointGoalConfig {
    /// Width of the MLP's two hidden layers.
    pub hidden: usize,
    /// Goals farther than this read as this far (only the direction matters beyond it).
    pub range_m: f64,
}

impl PointGoalConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=4096).contains(&self.hidden) {
            return Err(format!("point_goal.hidden {} must be within 1..=4096", self.hidden));
        }
        if !(self.range_m > 0.0 && self.range_m.is_finite()) {
            return Err(format!("point_goal.range_m {} must be positive", self.range_m));
        }
        Ok(())
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    pub name: String,
    /// Network input (width, height).
    pub image_size: [usize; 2],
    pub context_size: usize,
    pub trajectory_length: usize,
    pub encoder: EncoderConfig,
    pub d_model: usize,
    pub heads: usize,
    pub layers: usize,
    pub ff_dim: usize,
    pub groups: usize,
    pub unet: UnetSection,
    pub action_stats: navid_core::ActionStats,
    /// Metres per unit of the un-normalised waypoint deltas.
    pub metric_waypoint_spacing_m: f64,
    /// Which future positions the actions were trained to predict (absent: `time`, NoMaD's).
    #[serde(default)]
    pub waypoint_labels: WaypointLabels,
    pub normalisation: ImageNormalisation,
    /// Rate of the frames the model was trained on (context spacing and waypoint timing);
    /// NoMaD and navid's training both use 4 Hz.
    #[serde(default = "default_frame_rate_hz")]
    pub frame_rate_hz: f64,
    /// Present when the model also takes point goals (trained with them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point_goal: Option<PointGoalConfig>,
    /// Free-form provenance (data, command), carried along.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<serde_yaml::Value>,
}

fn default_frame_rate_hz() -> f64 {
    4.0
}

impl ModelConfig {
    pub fn load(path: &Path) -> Result<ModelConfig, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
        let config: ModelConfig =
            serde_yaml::from_str(&text).map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
        config.validate().map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.image_size.iter().any(|&s| !(16..=1024).contains(&s)) {
            return Err(format!("image_size {:?} must be within 16..1024", self.image_size));
        }
        if self.trajectory_length != 8 {
            return Err(format!("trajectory_length {} is not supported (the UNet needs 8)", self.trajectory_length));
        }
        if !(self.metric_waypoint_spacing_m > 0.0 && self.metric_waypoint_spacing_m.is_finite()) {
            return Err("metric_waypoint_spacing_m must be positive".into());
        }
        self.action_stats.validate()?;
        if !(self.frame_rate_hz > 0.0 && self.frame_rate_hz.is_finite()) {
            return Err(format!("frame_rate_hz {} must be positive", self.frame_rate_hz));
        }
        if self.normalisation.std.iter().any(|s| *s <= 0.0) {
            return Err("normalisation std must be positive".into());
        }
        if let Some(point_goal) = &self.point_goal {
            point_goal.validate()?;
        }
        Ok(())
    }

    /// The network configuration.
    pub fn policy_config(&self) -> Result<PolicyConfig, ModelError> {
        Ok(PolicyConfig {
            context: ContextConfig {
                d_model: self.d_model,
                heads: self.heads,
                layers: self.layers,
                ff_dim: self.ff_dim,
                context_size: self.context_size,
            },
            unet: UnetConfig {
                input_dim: 2,
                global_cond_dim: self.d_model,
                diffusion_step_embed_dim: self.unet.step_embed_dim,
                down_dims: self.unet.down_dims.clone(),
                kernel_size: self.unet.kernel_size,
                n_groups: self.groups,
            },
            encoder: self.encoder.clone(),
            groups: self.groups,
            point_goal: self.point_goal.clone(),
        })
    }
}

/// `model.yaml` and `model.safetensors` of a model directory (or the YAML given directly, with
/// the weights beside it).
pub fn model_files(path: &Path) -> (PathBuf, PathBuf) {
    if path.is_dir() {
        (path.join("model.yaml"), path.join("model.safetensors"))
    } else {
        (path.to_path_buf(), path.with_file_name("model.safetensors"))
    }
}
