//! One planning cycle of NaviDiffusor: encode the observation context (and the goal image),
//! draw N samples with the DDPM reverse loop, guide them with the cost gradient (navid_core's
//! guidance), cost every candidate and select one (navid_core's selection). With
//! `publish_unguided`, the same noise is also denoised without guidance for comparison. The noise
//! comes from a generator seeded by the configured seed and the observation stamp, so a replay
//! gives the same paths.

use std::hash::{Hash, Hasher};
use std::sync::Mutex;
use std::time::Instant;

use candle_core::{Device, Tensor};
use navid_core::checks::{count_within, within, FieldError};
use navid_core::ddpm::DdpmScheduler;
use navid_core::guidance::{CostWeights, GridInBase, GuidanceConfig, PathCosts, PathObjective};
use navid_core::selection::{path_blocked, select, Selection, SelectionConfig};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::policy::{GoalInput, ObsTokenCache, Policy};
use crate::preprocess::frames_to_tensor;
use crate::sampling::{sample_actions, sample_actions_with_unguided_twin, Conditioning, StepView};
use crate::ModelError;

/// What the robot is asked to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalMode {
    /// Follow a goal image (from the topological map); collision guidance.
    ImageGoal,
    /// Reach a point in odom; the goal image is masked, goal + collision guidance.
    PointGoal,
    /// No goal (goal masked); collision guidance.
    Explore,
}

/// How point goals reach the network.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointGoalInput {
    /// The goal's position in base_link when the model takes point goals (model.yaml
    /// `point_goal`), else masked.
    #[default]
    Auto,
    /// Always masked: the policy explores and guidance alone pulls toward the goal (the paper's
    /// point-goal setting for a policy without point-goal input).
    Masked,
}

/// What the network was given as the goal in one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalInputKind {
    Image,
    Point,
    Masked,
}

impl GoalInputKind {
    pub fn as_str(self) -> &'static str {
        match self {
            GoalInputKind::Image => "image",
            GoalInputKind::Point => "point",
            GoalInputKind::Masked => "masked",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    pub samples: usize,
    /// How point goals reach the network.
    pub point_goal_input: PointGoalInput,
    pub seed: u64,
    pub guidance: GuidanceConfig,
    pub costs: CostWeights,
    pub selection: SelectionConfig,
    /// Also denoise the same noise without guidance (for viewers and comparisons).
    pub publish_unguided: bool,
    /// Classifier-free guidance scale on a goal image: ε(masked) + w·(ε(goal) − ε(masked)) at
    /// every denoising step. 1: the network as trained; above 1 the samples follow the goal more
    /// strongly, at the price of the masked forward passes (the UNet's work doubles).
    pub image_goal_cfg_scale: f64,
    /// The same for a point goal given to the network.
    pub point_goal_cfg_scale: f64,
}

/// The largest classifier-free guidance scale accepted (beyond it the samples leave the actions the
/// network has seen).
pub const MAX_CFG_SCALE: f64 = 10.0;

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            samples: 8,
            point_goal_input: PointGoalInput::Auto,
            seed: 0,
            guidance: GuidanceConfig::default(),
            costs: CostWeights::default(),
            selection: SelectionConfig::default(),
            publish_unguided: false,
            image_goal_cfg_scale: 1.0,
            point_goal_cfg_scale: 1.0,
        }
    }
}

impl PlannerConfig {
    /// Every field in its range, named by its key (`guidance.scale`).
    pub fn validate(&self) -> Result<(), FieldError> {
        count_within("samples", self.samples, 1, 256)?;
        within("image_goal_cfg_scale", self.image_goal_cfg_scale, 0.0, MAX_CFG_SCALE, "")?;
        within("point_goal_cfg_scale", self.point_goal_cfg_scale, 0.0, MAX_CFG_SCALE, "")?;
        self.guidance.validate().map_err(|e| e.within("guidance"))?;
        self.costs.validate().map_err(|e| e.within("costs"))?;
        self.selection.validate().map_err(|e| e.within("selection"))
    }
}

/// The inputs of one cycle. Frames are packed RGB8 at the model's image size.
pub struct CycleInputs<'a> {
    /// context_size + 1 frames, oldest first, the newest being the current observation.
    pub observations: &'a [&'a [u8]],
    pub mode: GoalMode,
    /// Required in `ImageGoal` mode.
    pub goal_image: Option<&'a [u8]>,
    /// Required in `PointGoal` mode: the goal in the current base_link (metres).
    pub goal_in_base: Option<[f64; 2]>,
    /// The cost grid and base_link's pose in it; without it there is no collision cost.
    pub grid: Option<GridInBase<'a>>,
    /// The previously chosen path, already in the current base_link.
    pub previous: Option<&'a [[f64; 2]]>,
    /// The observation stamp in nanoseconds (seeds the noise).
    pub stamp_ns: i64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    pub waypoints: Vec<[f64; 2]>,
    pub costs: PathCosts,
}

/// Wall time per stage (diagnostics only: nothing decides on it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub preprocess_ms: f64,
    pub encode_ms: f64,
    /// Guided sampling, with the unguided twin when it is published.
    pub sampling_ms: f64,
    pub selection_ms: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CycleOutput {
    pub candidates: Vec<Candidate>,
    /// The same noise without guidance, when asked for.
    pub unguided: Option<Vec<Candidate>>,
    pub selection: Selection,
    /// The distance head's temporal distance to the goal image (image-goal mode).
    pub goal_distance: Option<f32>,
    /// What the network was given as the goal.
    pub goal_input: GoalInputKind,
    pub times: StageTimes,
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{mode:?} mode needs {what}")]
    MissingInput { mode: GoalMode, what: &'static str },
    #[error("{got} observation frames; the model's context needs {need}")]
    Context { got: usize, need: usize },
    #[error("no candidate has a finite cost")]
    NoSelection,
}

impl From<candle_core::Error> for PlanError {
    fn from(e: candle_core::Error) -> Self {
        PlanError::Model(ModelError::Candle(e))
    }
}

/// A 64-bit mix of the seed and the stamp (splitmix64's finaliser), so neighbouring stamps get
/// unrelated noise.
pub fn cycle_seed(seed: u64, stamp_ns: i64) -> u64 {
    let mut z = seed ^ (stamp_ns as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub struct Planner {
    pub model: ModelConfig,
    pub policy: Policy,
    pub config: PlannerConfig,
    scheduler: DdpmScheduler,
    device: Device,
    /// Observation tokens of recent frames: each context frame is encoded once, not every cycle.
    obs_tokens: Mutex<ObsTokenCache>,
}

/// Tokens kept for reuse. A planner on every frame of a fast camera meets each frame again as
/// an older context frame up to context · period later (0.75 s for the bundled model, 23 frames
/// at 30 Hz), so the cache holds more than one context's worth: 2 s of a 60 Hz camera (a
/// token is d_model floats, 512 bytes for the bundled model).
pub const OBS_TOKEN_CACHE_FRAMES: usize = 120;

/// A frame's cache key: a hash of its pixels (std's SipHash with fixed keys, the same in every
/// run), so the same image always finds the same token.
fn frame_key(frame: &[u8]) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    frame.hash(&mut h);
    h.finish()
}

impl Planner {
    /// Also tunes the process for small networks ([`crate::cpu::tune_for_small_networks`]:
    /// gemm's threading threshold, flush-to-zero on rayon's pool).
    pub fn new(model: ModelConfig, policy: Policy, config: PlannerConfig) -> Result<Planner, PlanError> {
        config.validate().map_err(|e| ModelError::Config(e.to_string()))?;
        crate::cpu::tune_for_small_networks();
        let obs_tokens = Mutex::new(ObsTokenCache::new(OBS_TOKEN_CACHE_FRAMES.max(2 * (model.context_size + 1))));
        Ok(Planner { model, policy, config, scheduler: DdpmScheduler::nomad(), device: Device::Cpu, obs_tokens })
    }

    /// The objective of one cycle: the model's action statistics, the configured weights, and
    /// the costs the mode uses.
    fn objective<'a>(&self, inputs: &CycleInputs<'a>) -> PathObjective<'a> {
        PathObjective {
            stats: self.model.action_stats,
            spacing_m: self.model.metric_waypoint_spacing_m,
            weights: self.config.costs.clone(),
            grid: inputs.grid.clone(),
            goal_in_base: if inputs.mode == GoalMode::PointGoal { inputs.goal_in_base } else { None },
        }
    }

    fn candidates(&self, objective: &PathObjective, samples: &[f32]) -> Vec<Candidate> {
        samples
            .chunks_exact(self.model.trajectory_length * 2)
            .map(|s| {
                let waypoints = objective.waypoints(s);
                let (costs, _) = objective.evaluate_waypoints(&waypoints);
                Candidate { waypoints, costs }
            })
            .collect()
    }

    pub fn plan(&self, inputs: &CycleInputs) -> Result<CycleOutput, PlanError> {
        let mut times = StageTimes::default();
        // Cheap (one register write); the thread that calls plan() may be any worker.
        crate::denormals::flush_denormals_on_this_thread();
        let need = self.model.context_size + 1;
        if inputs.observations.len() != need {
            return Err(PlanError::Context { got: inputs.observations.len(), need });
        }
        let goal_input = self.goal_input(inputs)?;
        let t = Instant::now();
        let size = self.model.image_size;
        let keys: Vec<u64> = inputs.observations.iter().map(|f| frame_key(f)).collect();
        // Only frames without a cached token are preprocessed, inside the encoder stage.
        let frame =
            |i: usize| frames_to_tensor(&[inputs.observations[i]], size, &self.model.normalisation, &self.device);
        let goal_image = match (goal_input, inputs.goal_image) {
            (GoalInputKind::Image, Some(image)) => {
                Some(frames_to_tensor(&[image], size, &self.model.normalisation, &self.device)?)
            }
            _ => None,
        };
        let goal = match (goal_input, &goal_image, inputs.goal_in_base) {
            (GoalInputKind::Image, Some(image), _) => GoalInput::Image(image),
            (GoalInputKind::Point, _, Some(g)) => GoalInput::Point(g),
            _ => GoalInput::Masked,
        };
        times.preprocess_ms = ms(t);
        let t = Instant::now();
        let cfg_scale = match goal_input {
            GoalInputKind::Image => self.config.image_goal_cfg_scale,
            GoalInputKind::Point => self.config.point_goal_cfg_scale,
            GoalInputKind::Masked => 1.0,
        } as f32;
        let (condition, masked) = {
            // A poisoned lock only means another cycle panicked; the tokens are still valid.
            let mut cache = self.obs_tokens.lock().unwrap_or_else(|e| e.into_inner());
            let condition = self.policy.encode_frames(&keys, frame, goal, &mut cache)?;
            // The goal-masked condition of classifier-free goal guidance (the observation
            // tokens come from the cache).
            let masked = if cfg_scale != 1.0 {
                Some(self.policy.encode_frames(&keys, frame, GoalInput::Masked, &mut cache)?)
            } else {
                None
            };
            (condition, masked)
        };
        let conditioning = match &masked {
            Some(masked) => Conditioning::classifier_free(&condition, masked, cfg_scale),
            None => Conditioning::from(&condition),
        };
        // The distance head was trained on image goals only.
        let goal_distance = if goal_input == GoalInputKind::Image {
            let d: Vec<f32> = self.policy.dist_pred_net.forward(&condition)?.flatten_all()?.to_vec1()?;
            d.first().copied()
        } else {
            None
        };
        times.encode_ms = ms(t);

        let objective = self.objective(inputs);
        let horizon = self.model.trajectory_length;
        let n = self.config.samples;
        let seed = cycle_seed(self.config.seed, inputs.stamp_ns);
        let t = Instant::now();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let guide = |step: StepView<'_>| {
            objective.guide(&self.config.guidance, step.t, step.sample, step.predicted_clean, horizon)
        };
        // The unguided twin shares the guided chain until guidance first changes it (see
        // sample_actions_with_unguided_twin), so its time is inside sampling_ms.
        let (guided, unguided) = if self.config.publish_unguided {
            let (guided, twin) = sample_actions_with_unguided_twin(
                &self.policy,
                &self.scheduler,
                conditioning,
                n,
                horizon,
                &mut rng,
                guide,
            )?;
            (guided, Some(self.candidates(&objective, &twin)))
        } else {
            let guided = sample_actions(&self.policy, &self.scheduler, conditioning, n, horizon, &mut rng, |step| {
                guide(step);
            })?;
            (guided, None)
        };
        times.sampling_ms = ms(t);

        let t = Instant::now();
        let candidates = self.candidates(&objective, &guided);
        let paths: Vec<Vec<[f64; 2]>> = candidates.iter().map(|c| c.waypoints.clone()).collect();
        let totals: Vec<f64> = candidates.iter().map(|c| c.costs.total).collect();
        let rule = &self.config.selection;
        let blocked: Vec<bool> = match &inputs.grid {
            Some(grid) => {
                paths.iter().map(|p| path_blocked(p, grid, rule.blocked_cost, rule.blocked_distance_m)).collect()
            }
            None => Vec::new(),
        };
        let selection = select(&paths, &totals, &blocked, inputs.previous, rule).ok_or(PlanError::NoSelection)?;
        times.selection_ms = ms(t);
        Ok(CycleOutput { candidates, unguided, selection, goal_distance, goal_input, times })
    }

    /// What the network is given as the goal this cycle: the goal image, the point goal (when
    /// the model takes them and `point_goal_input` allows it) or nothing.
    pub fn goal_input(&self, inputs: &CycleInputs) -> Result<GoalInputKind, PlanError> {
        Ok(match inputs.mode {
            GoalMode::ImageGoal => {
                inputs.goal_image.ok_or(PlanError::MissingInput { mode: inputs.mode, what: "a goal image" })?;
                GoalInputKind::Image
            }
            GoalMode::PointGoal => {
                inputs.goal_in_base.ok_or(PlanError::MissingInput { mode: inputs.mode, what: "a point goal" })?;
                match self.config.point_goal_input {
                    PointGoalInput::Auto if self.policy.takes_point_goals() => GoalInputKind::Point,
                    _ => GoalInputKind::Masked,
                }
            }
            GoalMode::Explore => GoalInputKind::Masked,
        })
    }

    /// The distance head's temporal distance from the current observation context to each goal
    /// image (topological localisation), in one batch.
    pub fn goal_distances(&self, observations: &[&[u8]], goals: &[&[u8]]) -> Result<Vec<f32>, PlanError> {
        let need = self.model.context_size + 1;
        if observations.len() != need {
            return Err(PlanError::Context { got: observations.len(), need });
        }
        if goals.is_empty() {
            return Ok(Vec::new());
        }
        let size = self.model.image_size;
        let norm = &self.model.normalisation;
        let obs = frames_to_tensor(observations, size, norm, &self.device)?;
        let goal_tensors: Vec<Tensor> =
            goals.iter().map(|g| frames_to_tensor(&[*g], size, norm, &self.device)).collect::<Result<_, _>>()?;
        let goal = Tensor::cat(&goal_tensors, 0)?;
        let condition = self.policy.encode_against_goals(&obs, &goal)?;
        Ok(self.policy.dist_pred_net.forward(&condition)?.flatten_all()?.to_vec1()?)
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycle_seeds_differ_between_neighbouring_stamps_and_repeat_for_the_same_one() {
        assert_eq!(cycle_seed(3, 100), cycle_seed(3, 100));
        assert_ne!(cycle_seed(3, 100), cycle_seed(3, 101));
        assert_ne!(cycle_seed(3, 100), cycle_seed(4, 100));
    }
}
