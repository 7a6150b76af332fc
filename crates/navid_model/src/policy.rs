//! navid's policy network in NoMaD's layout: `vision_encoder` (image encoders, token
//! compression, context transformer), `noise_pred_net` and `dist_pred_net`.

use std::collections::VecDeque;

use candle_core::{Module, Tensor};
use candle_nn::{conv2d, linear, Conv2d, Conv2dConfig, Linear, VarBuilder};
use rayon::prelude::*;

use crate::config::{EncoderConfig, PointGoalConfig};
use crate::context::{ContextConfig, ContextTransformer, DistanceHead};
use crate::efficientnet::{EfficientNetB0, EFFICIENTNET_B0_FEATURES};
use crate::fused::{Activation, GroupNormAct};
use crate::unet1d::{ConditionalUnet1D, UnetConfig};
use crate::ModelError;

/// Stride-2 3x3 convolutions with GroupNorm and SiLU, then a global average:
/// (B, C, H, W) -> (B, widths.last()).
pub struct SmallCnnEncoder {
    layers: Vec<(Conv2d, GroupNormAct)>,
}

impl SmallCnnEncoder {
    /// Weights under `vb` as `layers.{3i}` (conv) and `layers.{3i+1}` (norm).
    pub fn new(
        in_channels: usize,
        widths: &[usize],
        groups: usize,
        vb: VarBuilder,
    ) -> Result<SmallCnnEncoder, ModelError> {
        let mut layers = Vec::new();
        let mut c = in_channels;
        for (i, &w) in widths.iter().enumerate() {
            let cfg = Conv2dConfig { padding: 1, stride: 2, ..Default::default() };
            let conv = conv2d(c, w, 3, cfg, vb.pp(format!("layers.{}", 3 * i)))?;
            let norm = GroupNormAct::new(groups, w, 1e-5, Activation::Silu, vb.pp(format!("layers.{}", 3 * i + 1)))?;
            layers.push((conv, norm));
            c = w;
        }
        Ok(SmallCnnEncoder { layers })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor, ModelError> {
        let mut x = x.clone();
        for (conv, norm) in &self.layers {
            x = norm.forward(&conv.forward(&x)?)?;
        }
        Ok(x.mean(3)?.mean(2)?)
    }
}

/// The image encoder of either kind: (B, C, H, W) → (B, features).
pub enum ImageEncoder {
    SmallCnn(SmallCnnEncoder),
    EfficientNetB0(Box<EfficientNetB0>),
}

impl ImageEncoder {
    pub fn new(
        config: &EncoderConfig,
        in_channels: usize,
        groups: usize,
        vb: VarBuilder,
    ) -> Result<ImageEncoder, ModelError> {
        Ok(match config {
            EncoderConfig::SmallCnn { widths } => {
                ImageEncoder::SmallCnn(SmallCnnEncoder::new(in_channels, widths, groups, vb)?)
            }
            EncoderConfig::EfficientnetB0 => {
                ImageEncoder::EfficientNetB0(Box::new(EfficientNetB0::new(in_channels, vb)?))
            }
        })
    }

    pub fn features(config: &EncoderConfig) -> Result<usize, ModelError> {
        match config {
            EncoderConfig::SmallCnn { widths } => {
                widths.last().copied().ok_or_else(|| ModelError::Config("encoder widths are empty".into()))
            }
            EncoderConfig::EfficientnetB0 => Ok(EFFICIENTNET_B0_FEATURES),
        }
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor, ModelError> {
        match self {
            ImageEncoder::SmallCnn(e) => e.forward(x),
            ImageEncoder::EfficientNetB0(e) => e.forward(x),
        }
    }
}

/// The point-goal features: cos and sin of the bearing and the distance over `range_m`, capped
/// at 1 (`point_goal_features` of training/navid_training/model.py).
pub fn point_goal_features(goal_in_base: [f64; 2], range_m: f64) -> [f32; 3] {
    let [x, y] = goal_in_base;
    let bearing = y.atan2(x);
    [bearing.cos() as f32, bearing.sin() as f32, (x.hypot(y).min(range_m) / range_m) as f32]
}

/// Point-goal features (B, 3) → goal tokens (B, D): Linear, SiLU, Linear, SiLU, Linear
/// (`network.{0,2,4}`).
pub struct PointGoalEncoder {
    layers: [Linear; 3],
    range_m: f64,
}

impl PointGoalEncoder {
    pub fn new(config: &PointGoalConfig, d_model: usize, vb: VarBuilder) -> Result<PointGoalEncoder, ModelError> {
        let h = config.hidden;
        let vb = vb.pp("network");
        Ok(PointGoalEncoder {
            layers: [linear(3, h, vb.pp("0"))?, linear(h, h, vb.pp("2"))?, linear(h, d_model, vb.pp("4"))?],
            range_m: config.range_m,
        })
    }

    /// Goal tokens (B, 1, D) of goals in base_link (metres), on the weights' device.
    pub fn tokens(&self, goals_in_base: &[[f64; 2]]) -> Result<Tensor, ModelError> {
        let features: Vec<f32> = goals_in_base.iter().flat_map(|g| point_goal_features(*g, self.range_m)).collect();
        let mut x = Tensor::from_vec(features, (goals_in_base.len(), 3), self.layers[0].weight().device())?;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(&x)?;
            if i < 2 {
                x = candle_nn::ops::silu(&x)?;
            }
        }
        Ok(x.unsqueeze(1)?)
    }
}

/// The goal of one encoding.
#[derive(Clone, Copy, Debug)]
pub enum GoalInput<'a> {
    /// A goal image (1, 3, H, W).
    Image(&'a Tensor),
    /// No goal: the goal token is masked (exploration, or point goals steered by guidance alone).
    Masked,
    /// A point goal in base_link (metres); needs a model with a point-goal encoder.
    Point([f64; 2]),
}

#[derive(Clone, Debug, PartialEq)]
pub struct PolicyConfig {
    pub context: ContextConfig,
    pub unet: UnetConfig,
    pub encoder: EncoderConfig,
    /// GroupNorm groups of the compact CNN and the UNet.
    pub groups: usize,
    /// The point-goal encoder, for models trained with point goals.
    pub point_goal: Option<PointGoalConfig>,
}

/// Observation tokens (1, D) of the most recent frames, by frame key (see
/// [`Policy::encode_frames`]); the oldest goes first when full.
pub struct ObsTokenCache {
    entries: VecDeque<(u64, Tensor)>,
    capacity: usize,
}

impl ObsTokenCache {
    pub fn new(capacity: usize) -> ObsTokenCache {
        ObsTokenCache { entries: VecDeque::new(), capacity: capacity.max(1) }
    }

    fn get(&self, key: u64) -> Option<Tensor> {
        self.entries.iter().find(|(k, _)| *k == key).map(|(_, t)| t.clone())
    }

    fn insert(&mut self, key: u64, token: Tensor) {
        if self.entries.len() >= self.capacity {
            self.entries.pop_front();
        }
        self.entries.push_back((key, token));
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

pub struct Policy {
    pub config: PolicyConfig,
    obs_encoder: ImageEncoder,
    goal_encoder: ImageEncoder,
    compress_obs: Linear,
    compress_goal: Linear,
    point_goal_encoder: Option<PointGoalEncoder>,
    context: ContextTransformer,
    pub noise_pred_net: ConditionalUnet1D,
    pub dist_pred_net: DistanceHead,
}

impl Policy {
    pub fn new(config: PolicyConfig, vb: VarBuilder) -> Result<Policy, ModelError> {
        let d = config.context.d_model;
        let features = ImageEncoder::features(&config.encoder)?;
        let ve = vb.pp("vision_encoder");
        Ok(Policy {
            obs_encoder: ImageEncoder::new(&config.encoder, 3, config.groups, ve.pp("obs_encoder"))?,
            goal_encoder: ImageEncoder::new(&config.encoder, 6, config.groups, ve.pp("goal_encoder"))?,
            compress_obs: linear(features, d, ve.pp("compress_obs_enc"))?,
            compress_goal: linear(features, d, ve.pp("compress_goal_enc"))?,
            point_goal_encoder: match &config.point_goal {
                Some(pg) => Some(PointGoalEncoder::new(pg, d, ve.pp("point_goal_encoder"))?),
                None => None,
            },
            context: ContextTransformer::new(config.context.clone(), ve.clone())?,
            noise_pred_net: ConditionalUnet1D::new(config.unet.clone(), vb.pp("noise_pred_net"))?,
            dist_pred_net: DistanceHead::new(d, vb.pp("dist_pred_net"))?,
            config,
        })
    }

    /// Whether the model takes point goals ([`GoalInput::Point`]).
    pub fn takes_point_goals(&self) -> bool {
        self.point_goal_encoder.is_some()
    }

    /// Point-goal tokens (B, 1, D) of goals in base_link.
    pub fn point_goal_tokens(&self, goals_in_base: &[[f64; 2]]) -> Result<Tensor, ModelError> {
        let encoder = self.point_goal_encoder.as_ref().ok_or_else(|| {
            ModelError::Config("this model takes no point goals (model.yaml has no point_goal)".into())
        })?;
        encoder.tokens(goals_in_base)
    }

    /// Features of the observation encoder (`goal` false; (B, 3, H, W)) or of the goal encoder
    /// (`goal` true; (B, 6, H, W): newest observation then goal), before compression.
    pub fn encode_images(&self, images: &Tensor, goal: bool) -> Result<Tensor, ModelError> {
        if goal {
            self.goal_encoder.forward(images)
        } else {
            self.obs_encoder.forward(images)
        }
    }

    /// Observation tokens (B, D) of frames (B, 3, H, W).
    fn obs_tokens(&self, frames: &Tensor) -> Result<Tensor, ModelError> {
        Ok(self.compress_obs.forward(&self.obs_encoder.forward(frames)?)?)
    }

    /// Goal tokens (B, 1, D) of newest-frame-and-goal stacks (B, 6, H, W).
    fn goal_tokens(&self, newest_and_goal: &Tensor) -> Result<Tensor, ModelError> {
        Ok(self.compress_goal.forward(&self.goal_encoder.forward(newest_and_goal)?)?.unsqueeze(1)?)
    }

    /// The condition (1, D) of one sample whose context frames come separately: `keys` identify
    /// each frame's content (oldest first) and `frame(i)` gives frame i as (1, 3, H, W). A masked
    /// goal is encoded as the newest frame (its token is hidden, so its value never matters).
    /// Consecutive planning cycles share all but their newest frame, so a frame's
    /// observation token comes from `cache` when an earlier cycle made it, and `frame` is only
    /// asked for the frames that are not cached and for the newest (the goal encoder's input).
    /// Every frame is encoded alone, so a cached token equals a fresh one bit for bit and the
    /// cache never changes a plan.
    pub fn encode_frames(
        &self,
        keys: &[u64],
        frame: impl Fn(usize) -> Result<Tensor, ModelError>,
        goal: GoalInput,
        cache: &mut ObsTokenCache,
    ) -> Result<Tensor, ModelError> {
        let ctx = self.config.context.context_size;
        if keys.len() != ctx + 1 {
            return Err(ModelError::Config(format!("{} frames; context {ctx} needs {}", keys.len(), ctx + 1)));
        }
        let newest = frame(ctx)?;
        let cached: Vec<Option<Tensor>> = keys.iter().map(|k| cache.get(*k)).collect();
        // Uncached frames, each content once (a fresh context repeats its first frame).
        let mut missing: Vec<(u64, Tensor)> = Vec::new();
        for (i, token) in cached.iter().enumerate() {
            if token.is_none() && !missing.iter().any(|(k, _)| *k == keys[i]) {
                missing.push((keys[i], if i == ctx { newest.clone() } else { frame(i)? }));
            }
        }
        // The goal encoder and the uncached observation frames are independent: they run side
        // by side on rayon's pool (see crate::cpu for why not inside each product).
        let goal_masked = matches!(goal, GoalInput::Masked);
        let (goal_tok, fresh) = rayon::join(
            || -> Result<Tensor, ModelError> {
                match goal {
                    GoalInput::Image(image) => self.goal_tokens(&Tensor::cat(&[&newest, image], 1)?),
                    GoalInput::Masked => self.goal_tokens(&Tensor::cat(&[&newest, &newest], 1)?),
                    GoalInput::Point(g) => self.point_goal_tokens(&[g]),
                }
            },
            || -> Result<Vec<Tensor>, ModelError> {
                missing.par_iter().map(|(_, image)| self.obs_tokens(image)).collect()
            },
        );
        let goal_tok = goal_tok?;
        let fresh: Vec<(u64, Tensor)> = missing.into_iter().map(|(k, _)| k).zip(fresh?).collect();
        let mut obs_tokens = Vec::with_capacity(keys.len());
        for (key, token) in keys.iter().zip(cached) {
            // Every uncached key is in `fresh` by construction.
            let token = token.or_else(|| fresh.iter().find(|(k, _)| k == key).map(|(_, t)| t.clone()));
            obs_tokens.push(token.ok_or_else(|| ModelError::Config("observation token missing".into()))?);
        }
        for (key, token) in fresh {
            cache.insert(key, token);
        }
        let obs_tok = Tensor::cat(&obs_tokens, 0)?.unsqueeze(0)?;
        let tokens = Tensor::cat(&[&obs_tok, &goal_tok], 1)?.contiguous()?;
        self.context.forward(&tokens, &[goal_masked])
    }

    /// The condition (B, D) of one observation context `obs` (1, 3*(context+1), H, W) against each
    /// of `goals` (B, 3, H, W), none masked: what [`Policy::encode`] gives for `obs` repeated B
    /// times, bit for bit, but with the context frames encoded once instead of B times (the
    /// topological localiser compares one context with every node in its window).
    pub fn encode_against_goals(&self, obs: &Tensor, goals: &Tensor) -> Result<Tensor, ModelError> {
        let ctx = self.config.context.context_size;
        let (one, c, h, w) = obs.dims4()?;
        if one != 1 || c != 3 * (ctx + 1) {
            return Err(ModelError::Config(format!(
                "obs is {one}x{c}; one context of {ctx} needs 1x{} channels",
                3 * (ctx + 1)
            )));
        }
        let b = goals.dim(0)?;
        let newest = obs.narrow(1, 3 * ctx, 3)?.broadcast_as((b, 3, h, w))?.contiguous()?;
        let newest_and_goal = Tensor::cat(&[&newest, goals], 1)?;
        let frames: Vec<Tensor> = (0..=ctx).map(|i| obs.narrow(1, 3 * i, 3)).collect::<candle_core::Result<_>>()?;
        let frames = Tensor::cat(&frames, 0)?;
        // Independent, so side by side on rayon's pool as in `encode_frames`.
        let (goal_tok, obs_tok) = rayon::join(|| self.goal_tokens(&newest_and_goal), || self.obs_tokens(&frames));
        let d = self.config.context.d_model;
        let obs_tok = obs_tok?.unsqueeze(0)?.broadcast_as((b, ctx + 1, d))?;
        let tokens = Tensor::cat(&[&obs_tok, &goal_tok?], 1)?.contiguous()?;
        self.context.forward(&tokens, &vec![false; b])
    }

    /// The condition (B, D) from `obs` (B, 3*(context+1), H, W, oldest frame first, normalised)
    /// and `goal` (B, 3, H, W), the goal hidden where `goal_masked`.
    pub fn encode(&self, obs: &Tensor, goal: &Tensor, goal_masked: &[bool]) -> Result<Tensor, ModelError> {
        let ctx = self.config.context.context_size;
        let (b, c, _, _) = obs.dims4()?;
        if c != 3 * (ctx + 1) {
            return Err(ModelError::Config(format!("obs has {c} channels; context {ctx} needs {}", 3 * (ctx + 1))));
        }
        let newest_and_goal = Tensor::cat(&[&obs.narrow(1, 3 * ctx, 3)?, goal], 1)?;
        let goal_tok = self.goal_tokens(&newest_and_goal)?;
        // Frame-major batch, as NoMaD: [frame 0 of every sample, frame 1, ...].
        let frames: Vec<Tensor> = (0..=ctx).map(|i| obs.narrow(1, 3 * i, 3)).collect::<candle_core::Result<_>>()?;
        let obs_tok = self.obs_tokens(&Tensor::cat(&frames, 0)?)?;
        let d = self.config.context.d_model;
        let obs_tok = obs_tok.reshape((ctx + 1, b, d))?.transpose(0, 1)?;
        let tokens = Tensor::cat(&[&obs_tok, &goal_tok], 1)?.contiguous()?;
        self.context.forward(&tokens, goal_masked)
    }
}
