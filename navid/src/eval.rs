//! `navid eval`: the paper's Table 1 protocol on the simulator, closed loop through the node
//! processes over DDS (sim in lockstep → depth → costmap → [topomap →] planner → controller).
//!
//! A trial is a task (basic, obstacle, long), a goal type (point, image) and an evaluation
//! world, with its own seed: the seed draws the start and goal, and for the obstacle task the new
//! obstacles, so every method drives the very same trials. Each (trial, method) run is recorded
//! to MCAP and scored with `navid report` (reached within a radius of the goal before the time
//! limit, collision events, path length). Results go to `OUT/trials/<trial>/<method>.json` as
//! they come, so a stopped evaluation resumes where it was; the table, CSV, JSON and pictures are
//! rebuilt from those files at the end. The nodes' output of a run goes to `<method>.log` beside
//! its log, so the terminal shows only the progress bar.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::demo::{time_limit_s, topomap_node_entry, ClosedLoop};
use crate::run_report::{report, RunReport};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// The route as mapped.
    Basic,
    /// New obstacles on the route, not in the topological map.
    Obstacle,
    /// Farther goals.
    Long,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum GoalType {
    Point,
    Image,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// navid: cost guidance and the paper's selector.
    Guided,
    /// The same model and selector without guidance.
    Unguided,
    /// No guidance, sample 0 (the reference NoMaD code).
    FirstSample,
    /// Guided point goals along the expert's route (point-goal trials only): its driven path
    /// every `ROUTE_SPACING_M` as successive subgoals, the goal last.
    Route,
}

/// Spacing of a route method's points along the expert's drive.
pub const ROUTE_SPACING_M: f64 = 2.0;

impl Method {
    pub const ALL: [Method; 4] = [Method::Guided, Method::Unguided, Method::FirstSample, Method::Route];

    pub fn name(self) -> &'static str {
        match self {
            Method::Guided => "guided",
            Method::Unguided => "unguided",
            Method::FirstSample => "first_sample",
            Method::Route => "route",
        }
    }

    /// How the table names it.
    pub fn label(self) -> &'static str {
        match self {
            Method::Guided => "navid (guided)",
            Method::Unguided => "w/o guidance",
            Method::FirstSample => "first sample (NoMaD)",
            Method::Route => "navid (route)",
        }
    }

    fn planner_params(self) -> &'static str {
        match self {
            Method::Guided => "",
            Method::Unguided => ", guidance.enabled: false",
            Method::FirstSample => ", guidance.enabled: false, selection.mode: first",
            Method::Route => "",
        }
    }
}

macro_rules! named_enum_parse {
    ($t:ty, $($name:literal => $v:expr),+) => {
        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($name => Ok($v),)+
                    _ => Err(format!("'{s}': expected one of {}", [$($name),+].join(", "))),
                }
            }
        }
    };
}
named_enum_parse!(Task, "basic" => Task::Basic, "obstacle" => Task::Obstacle, "long" => Task::Long);
named_enum_parse!(GoalType, "point" => GoalType::Point, "image" => GoalType::Image);
named_enum_parse!(Method, "guided" => Method::Guided, "unguided" => Method::Unguided, "first_sample" => Method::FirstSample, "route" => Method::Route);
named_enum_parse!(Stack, "in_process" => Stack::InProcess, "nodes" => Stack::Nodes);

/// How a run's closed loop is executed (the same launch config either way).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Stack {
    /// The nodes' cores in this process, lockstep ([`crate::in_process`]): no process start,
    /// discovery or transport; about twice as fast on 2 cores.
    #[default]
    InProcess,
    /// The node processes over DDS (`navid launch` of the run's launch config).
    Nodes,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::Basic => "basic",
            Task::Obstacle => "obstacle",
            Task::Long => "long",
        }
    }

    /// Straight-line distance from start to goal (m).
    fn goal_distance_m(self) -> (f64, f64) {
        match self {
            Task::Basic | Task::Obstacle => (3.0, 6.0),
            Task::Long => (8.0, 14.0),
        }
    }
}

impl GoalType {
    pub fn name(self) -> &'static str {
        match self {
            GoalType::Point => "point",
            GoalType::Image => "image",
        }
    }
}

/// Ablations applied to every method.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default)]
pub struct Ablation {
    /// The cost map from the simulator's ground-truth depth instead of estimated depth.
    pub ground_truth_depth: bool,
    /// The reference's per-frame cost map instead of the fused TSDF.
    pub single_frame: bool,
    pub samples: usize,
    /// Guidance after the denoising steps t ≤ this.
    pub guidance_from: usize,
    pub collision_weight: f64,
    pub goal_weight: f64,
    /// The paper's consistent, smoothed selection (false: lowest cost, no history).
    pub selection: bool,
    /// s_t of the guidance step.
    pub guidance_scale: f64,
    /// Take the cost gradient at the step's predicted clean sample instead of the noisy one.
    pub guide_predicted_clean: bool,
    /// The selection's hard constraint: never a candidate the controller would stop on.
    pub avoid_blocked: bool,
    /// The controller's recoveries (spin, back up, wait).
    pub recovery: bool,
    /// Point goals pull toward a carrot on the cost grid's shortest path (false: the paper's
    /// straight-line goal cost).
    pub grid_path: bool,
    /// Near the goal, the plan is the free grid path to it (false: always the policy's path).
    pub final_approach: bool,
    /// Any other planner or controller parameter, for ablations the flags above do not name.
    pub planner_set: Vec<ParamOverride>,
    pub controller_set: Vec<ParamOverride>,
    /// Image goals: the subgoal picked from the simulator's true pose instead of the distance
    /// head (topomap_node's `subgoal_source: true_pose`), to measure goal following alone.
    pub oracle_localisation: bool,
    pub topomap_set: Vec<ParamOverride>,
    /// The simulator's parameters (e.g. `odom_drift`), for runs under other conditions.
    pub sim_set: Vec<ParamOverride>,
}

/// `KEY=VALUE` of `navid eval --planner-set` / `--controller-set`: one node parameter (a dotted
/// key as the node's parameter file spells it, a plain YAML scalar as its value).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ParamOverride {
    pub key: String,
    pub value: String,
}

impl std::str::FromStr for ParamOverride {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (key, value) = s.split_once('=').ok_or_else(|| format!("'{s}': expected KEY=VALUE"))?;
        let (key, value) = (key.trim(), value.trim());
        if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.') {
            return Err(format!("'{key}': a parameter key is letters, digits, '_' and '.'"));
        }
        // The value goes into a YAML flow mapping: no characters that would end or nest it.
        if value.is_empty() || value.contains([',', '{', '}', '[', ']', ':', '#']) {
            return Err(format!("'{value}' (for {key}): a plain scalar without , : # or brackets"));
        }
        Ok(ParamOverride { key: key.into(), value: value.into() })
    }
}

fn write_overrides(s: &mut String, overrides: &[ParamOverride]) {
    for o in overrides {
        let sep = if s.is_empty() { "" } else { ", " };
        let _ = write!(s, "{sep}{}: {}", o.key, o.value);
    }
}

impl Default for Ablation {
    fn default() -> Self {
        Ablation {
            ground_truth_depth: false,
            single_frame: false,
            samples: 8,
            guidance_from: 6,
            collision_weight: 0.006,
            goal_weight: 0.03,
            selection: true,
            guidance_scale: 1.0,
            guide_predicted_clean: false,
            avoid_blocked: true,
            recovery: true,
            grid_path: true,
            final_approach: true,
            planner_set: Vec::new(),
            controller_set: Vec::new(),
            oracle_localisation: false,
            topomap_set: Vec::new(),
            sim_set: Vec::new(),
        }
    }
}

impl Ablation {
    fn planner_params(&self) -> String {
        let mut s = format!(
            ", samples: {}, guidance.last_steps_from: {}, costs.collision_weight: {}, costs.goal_weight: {}",
            self.samples, self.guidance_from, self.collision_weight, self.goal_weight
        );
        if !self.selection {
            s += ", selection.mode: lowest_cost";
        }
        let _ = write!(s, ", guidance.scale: {}, selection.avoid_blocked: {}", self.guidance_scale, self.avoid_blocked);
        if self.guide_predicted_clean {
            s += ", guidance.target: predicted_clean";
        }
        let _ = write!(s, ", grid_path.enabled: {}", self.grid_path);
        if !self.final_approach {
            s += ", grid_path.final_approach_m: 0";
        }
        write_overrides(&mut s, &self.planner_set);
        s
    }

    fn controller_params(&self) -> String {
        let mut s = format!("recovery.enabled: {}", self.recovery);
        write_overrides(&mut s, &self.controller_set);
        s
    }

    /// ", key: value" pairs for topomap_node's entry.
    fn topomap_params(&self) -> String {
        let mut s = String::new();
        if self.oracle_localisation {
            s += "subgoal_source: true_pose";
        }
        write_overrides(&mut s, &self.topomap_set);
        if s.is_empty() {
            s
        } else {
            format!(", {s}")
        }
    }

    /// sim_node's extra parameters, as lines of its block mapping.
    fn sim_params(&self) -> String {
        self.sim_set.iter().map(|o| format!("      {}: {}\n", o.key, o.value)).collect()
    }

    fn costmap_params(&self) -> String {
        let mut parts = Vec::new();
        if self.ground_truth_depth {
            parts.push("depth_source: ground_truth");
        }
        if self.single_frame {
            parts.push("fusion: single_frame");
        }
        parts.join(", ")
    }
}

#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub out: PathBuf,
    pub worlds: Vec<PathBuf>,
    pub tasks: Vec<Task>,
    pub goals: Vec<GoalType>,
    pub methods: Vec<Method>,
    pub trials: usize,
    pub seed: u64,
    pub obstacles: usize,
    pub radius_m: f64,
    /// Topological map spacing (s of the expert's route).
    pub dt_s: f64,
    /// Trials run side by side (each with its own ROS domain).
    pub jobs: usize,
    pub first_domain: u16,
    pub stack: Stack,
    pub ablation: Ablation,
    /// What made the runs ([`crate::bench_report::version_string`]), kept with each result.
    pub build: String,
}

/// What a trial is, fixed by its seed (the same for every method).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrialSpec {
    pub id: String,
    pub task: Task,
    pub goal_type: GoalType,
    pub world: String,
    pub scene: String,
    pub index: usize,
    pub seed: u64,
    pub start: [f64; 3],
    pub goal: [f64; 2],
}

/// One (trial, method) run.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrialResult {
    pub trial: TrialSpec,
    pub method: Method,
    pub route_length_m: f64,
    pub time_limit_s: f64,
    pub obstacles_added: usize,
    pub report: RunReport,
    pub wall_s: f64,
    /// The navid build that made the run (version and commit), when it was recorded.
    #[serde(default)]
    pub build: Option<String>,
}

/// "indoor" or "outdoor" from a world's file name.
pub fn scene_of(world: &Path) -> String {
    let stem = world.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    stem.split('_').next().unwrap_or(&stem).to_string()
}

/// A trial's seed from the evaluation seed and what the trial is (stable across runs).
fn trial_seed(seed: u64, task: Task, goal: GoalType, world: &str, index: usize) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (seed, task, goal, world, index).hash(&mut h);
    h.finish()
}

/// Draw a start and a goal for `task` in `world` from `seed`.
pub fn trial_spec(world: &Path, task: Task, goal_type: GoalType, index: usize, seed: u64) -> Result<TrialSpec> {
    use navid_sim::episode::{EpisodeConfig, WorldContext};
    let loaded = navid_sim::World::load(world).with_context(|| format!("loading {}", world.display()))?;
    let name = world.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let seed = trial_seed(seed, task, goal_type, &name, index);
    let (min, max) = task.goal_distance_m();
    let config = EpisodeConfig {
        min_goal_distance_m: min,
        max_goal_distance_m: max,
        perturbations: navid_sim::expert::Perturbations::NONE,
        ..EpisodeConfig::default()
    };
    let context = WorldContext::new(&loaded, &config);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (start, goal, _) = context
        .sample_task(&config, &mut rng)
        .with_context(|| format!("{}: no start and goal {min}–{max} m apart", world.display()))?;
    Ok(TrialSpec {
        id: format!("{}_{}_{}_{index:03}", task.name(), goal_type.name(), name),
        task,
        goal_type,
        world: world.display().to_string(),
        scene: scene_of(world),
        index,
        seed,
        start: [start.x, start.y, start.yaw],
        goal,
    })
}

/// Every trial of the evaluation, in a stable order.
pub fn trial_specs(opts: &EvalOptions) -> Result<Vec<TrialSpec>> {
    let mut specs = Vec::new();
    for world in crate::dataset::world_files(&opts.worlds)? {
        for &task in &opts.tasks {
            for &goal in &opts.goals {
                for index in 0..opts.trials {
                    specs.push(trial_spec(&world, task, goal, index, opts.seed)?);
                }
            }
        }
    }
    Ok(specs)
}

/// What every method of a trial shares: the expert route, the world it runs in and the map.
struct Prepared {
    world: PathBuf,
    topomap: Option<PathBuf>,
    /// The expert's drive as route points (map), for the route method.
    route_points: Vec<[f64; 2]>,
    route_length_m: f64,
    obstacles_added: usize,
}

fn prepare(spec: &TrialSpec, dir: &Path, opts: &EvalOptions) -> Result<Prepared> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let route_bag = dir.join("route.mcap");
    let base_world = PathBuf::from(&spec.world);
    let episode = crate::topomap_tools::record_expert_route(&base_world, spec.start, spec.goal, spec.seed, &route_bag)?;
    let mut world = base_world.clone();
    let mut added = 0;
    if spec.task == Task::Obstacle {
        world = dir.join("world.yaml");
        added = crate::world_tools::inject(&base_world, &route_bag, opts.obstacles, spec.seed, &world, None)?;
    }
    let topomap = if spec.goal_type == GoalType::Image {
        let out = dir.join("topomap");
        let build = crate::topomap_tools::BuildOptions {
            camera_topic: "/camera/image_raw",
            odom_topic: "/odom",
            dt_s: opts.dt_s,
        };
        crate::topomap_tools::build_from_bag(&route_bag, &out, &build)?;
        Some(out)
    } else {
        None
    };
    let driven = crate::topomap_tools::ground_truth_track(&route_bag)?;
    let route_points = navid_core::route::resample(&driven, ROUTE_SPACING_M);
    Ok(Prepared { world, topomap, route_points, route_length_m: episode.route_length_m, obstacles_added: added })
}

fn run_trial(
    spec: &TrialSpec,
    method: Method,
    prepared: &Prepared,
    dir: &Path,
    opts: &EvalOptions,
    domain: u16,
) -> Result<TrialResult> {
    let started = std::time::Instant::now();
    let bag = dir.join(format!("{}.mcap", method.name()));
    let goal = match spec.goal_type {
        GoalType::Image => "mode: image_goal, goal_image_sync: exact".to_string(),
        GoalType::Point => {
            let mut goal =
                format!("mode: point_goal, point_goal: [{}, {}], point_goal_frame: map", spec.goal[0], spec.goal[1]);
            if method == Method::Route {
                let flat: Vec<String> = prepared
                    .route_points
                    .iter()
                    .flat_map(|p| [format!("{:.3}", p[0]), format!("{:.3}", p[1])])
                    .collect();
                let _ = write!(goal, ", route_points: [{}]", flat.join(", "));
            }
            goal
        }
    };
    let limit = time_limit_s(prepared.route_length_m);
    let closed_loop = ClosedLoop {
        world: &prepared.world,
        start: spec.start,
        duration_s: limit,
        planner_params: format!("{goal}{}{}", method.planner_params(), opts.ablation.planner_params()),
        sim_params: opts.ablation.sim_params(),
        costmap_params: opts.ablation.costmap_params(),
        controller_params: opts.ablation.controller_params(),
        extra_nodes: prepared
            .topomap
            .as_deref()
            .map(|dir| topomap_node_entry(dir, &opts.ablation.topomap_params()))
            .unwrap_or_default(),
        domain_id: Some(domain),
        bag: &bag,
        quiet: true,
        end_at_goal: Some((spec.goal, opts.radius_m)),
    };
    match opts.stack {
        Stack::Nodes => closed_loop.run()?,
        Stack::InProcess => {
            // The in-process run's counts and stage times, where the nodes' output would be.
            let summary = closed_loop.run_in_process()?;
            let log = bag.with_extension("log");
            std::fs::write(&log, format!("{summary:?}\n")).with_context(|| format!("writing {}", log.display()))?;
        }
    }
    let mut report = report(&bag, Some(spec.goal), opts.radius_m)?;
    if let Some(dir) = &prepared.topomap {
        report.localisation = Some(crate::localisation_score::score(&bag, dir)?);
    }
    Ok(TrialResult {
        trial: spec.clone(),
        method,
        route_length_m: prepared.route_length_m,
        time_limit_s: limit,
        obstacles_added: prepared.obstacles_added,
        report,
        wall_s: started.elapsed().as_secs_f64(),
        build: Some(opts.build.clone()),
    })
}

/// What decides a run's outcome besides its trial: every run in one output folder shares it,
/// so a resumed evaluation never mixes runs made with other flags.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Settings {
    pub seed: u64,
    pub obstacles: usize,
    pub radius_m: f64,
    pub dt_s: f64,
    /// Both stacks give the same runs (`tests/eval.rs`); a folder still keeps to one.
    #[serde(default)]
    pub stack: Stack,
    pub ablation: Ablation,
}

impl Settings {
    pub fn of(opts: &EvalOptions) -> Settings {
        Settings {
            seed: opts.seed,
            obstacles: opts.obstacles,
            radius_m: opts.radius_m,
            dt_s: opts.dt_s,
            stack: opts.stack,
            ablation: opts.ablation.clone(),
        }
    }
}

/// Writes `OUT/settings.json`, or refuses when it is there with other settings.
fn check_settings(out: &Path, settings: &Settings) -> Result<()> {
    let path = out.join("settings.json");
    if let Ok(text) = std::fs::read_to_string(&path) {
        let before: Settings = serde_json::from_str(&text)
            .with_context(|| format!("{} is not an evaluation's settings", path.display()))?;
        if before != *settings {
            bail!(
                "{} holds runs made with other settings ({}); this evaluation has {}: give the same flags, or another --out",
                out.display(),
                serde_json::to_string(&before)?,
                serde_json::to_string(settings)?
            );
        }
        return Ok(());
    }
    std::fs::write(&path, serde_json::to_string_pretty(settings)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// What must come out the same when another build reruns a run.
fn outcome(r: &RunReport) -> (bool, bool, u32, f64, Option<f64>, usize) {
    (r.goal_reached, r.declared_reached, r.collisions, r.path_length_m, r.final_goal_distance_m, r.plans)
}

/// Resuming with another build is allowed only where that build drives the same runs: the
/// first finished run of each goal type made by another build is run again (in
/// `OUT/build_check`) and must give the same outcome to the last bit of its path length.
/// Runs are deterministic (seeded, lockstep), so a change that alters behaviour shows here, and
/// an evaluation can be built up across sessions and commits without mixing behaviours.
/// The trial is taken from `specs` (as this run derives it), not from the stored result: a goal
/// read back from JSON was one unit in the last place off before serde_json's
/// `float_roundtrip`, and the expert's route to it drifted apart by 1e-14 m within seconds.
fn check_build(opts: &EvalOptions, specs: &[TrialSpec], done: &[TrialResult]) -> Result<()> {
    let mut checked = Vec::new();
    for r in done.iter().filter(|r| r.build.as_deref() != Some(opts.build.as_str())) {
        if checked.contains(&r.trial.goal_type) {
            continue;
        }
        checked.push(r.trial.goal_type);
        let trial = specs.iter().find(|s| s.id == r.trial.id).unwrap_or(&r.trial);
        eprintln!(
            "[eval] {} {} was made by {}; checking that {} drives it the same ...",
            r.trial.id,
            r.method.name(),
            r.build.as_deref().unwrap_or("an unrecorded build"),
            opts.build
        );
        let dir = opts.out.join("build_check").join(&r.trial.id);
        let prepared = prepare(trial, &dir, opts)?;
        let again = run_trial(trial, r.method, &prepared, &dir, opts, opts.first_domain)?;
        if outcome(&again.report) != outcome(&r.report) {
            bail!(
                "{} holds runs this build drives differently: {} {} gave {:?} then, {:?} now (goal reached, declared, collisions, path length, final distance, plans); use another --out",
                opts.out.display(),
                r.trial.id,
                r.method.name(),
                outcome(&r.report),
                outcome(&again.report)
            );
        }
    }
    Ok(())
}

/// The methods that run on a trial: the route method only on point goals.
fn methods_for<'a>(opts: &'a EvalOptions, spec: &'a TrialSpec) -> impl Iterator<Item = Method> + 'a {
    opts.methods.iter().copied().filter(move |m| *m != Method::Route || spec.goal_type == GoalType::Point)
}

fn result_path(out: &Path, spec: &TrialSpec, method: Method) -> PathBuf {
    out.join("trials").join(&spec.id).join(format!("{}.json", method.name()))
}

/// Run every (trial, method) not yet in `OUT/trials`, then write the summary files.
pub fn run(opts: &EvalOptions) -> Result<Vec<TrialResult>> {
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    check_settings(&opts.out, &Settings::of(opts))?;
    let specs = trial_specs(opts)?;
    check_build(opts, &specs, &load_results(opts, &specs)?)?;
    let todo: Vec<&TrialSpec> =
        specs.iter().filter(|s| methods_for(opts, s).any(|m| !result_path(&opts.out, s, m).is_file())).collect();
    let runs: usize = specs.iter().map(|s| methods_for(opts, s).count()).sum();
    let done_before: usize =
        specs.iter().map(|s| methods_for(opts, s).filter(|m| result_path(&opts.out, s, *m).is_file()).count()).sum();
    let bar = indicatif::ProgressBar::new(runs as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("[eval] {bar:40} {pos}/{len} runs, {elapsed} (eta {eta}) {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(done_before as u64);
    let jobs = opts.jobs.max(1);
    // With `--stack nodes` Ctrl-C stops the run in progress (its launch sees the signal) and no
    // further run starts; in one process it ends the process, and results are written whole.
    let interrupted = AtomicBool::new(false);
    // Each worker takes the next trial in turn: trial index by trial index across all cells,
    // so an evaluation stopped part way has every cell about equally far.
    let mut order = todo;
    order.sort_by_key(|s| s.index);
    let next = AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for worker in 0..jobs {
            let (order, next, failures, interrupted, bar) = (&order, &next, &failures, &interrupted, &bar);
            // Each worker has its own ROS domain, so parallel trials through the nodes never meet.
            let domain = opts.first_domain + worker as u16;
            scope.spawn(move || {
                while let Some(spec) = order.get(next.fetch_add(1, Ordering::SeqCst)) {
                    if interrupted.load(Ordering::SeqCst) {
                        return;
                    }
                    if let Err(e) = run_trial_methods(spec, opts, domain, interrupted, bar) {
                        if let Ok(mut f) = failures.lock() {
                            f.push(format!("{}: {e:#}", spec.id));
                        }
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_default();
    bar.finish();
    // The summary covers every run done so far, also after an interruption or a failure.
    let results = load_results(opts, &specs)?;
    write_summary(&opts.out, &results, &opts.methods)?;
    if interrupted.load(Ordering::SeqCst) {
        bail!("interrupted; {} runs are done; the same command resumes", results.len());
    }
    for f in &failures {
        eprintln!("[eval] trial failed: {f}");
    }
    if !failures.is_empty() {
        bail!("{} trial(s) failed (see above); rerun the same command to retry them", failures.len());
    }
    Ok(results)
}

/// Every method not yet run on one trial (sharing its route, world and map).
fn run_trial_methods(
    spec: &TrialSpec,
    opts: &EvalOptions,
    domain: u16,
    interrupted: &AtomicBool,
    bar: &indicatif::ProgressBar,
) -> Result<()> {
    let dir = opts.out.join("trials").join(&spec.id);
    let prepared = prepare(spec, &dir, opts)?;
    for method in methods_for(opts, spec) {
        let path = result_path(&opts.out, spec, method);
        if path.is_file() {
            continue;
        }
        if interrupted.load(Ordering::SeqCst) {
            bail!("not run: the evaluation was interrupted");
        }
        bar.set_message(format!("{} {}", spec.id, method.name()));
        let r = run_trial(spec, method, &prepared, &dir, opts, domain).inspect_err(|e| {
            if e.downcast_ref::<crate::demo::Interrupted>().is_some() {
                interrupted.store(true, Ordering::SeqCst);
            }
        })?;
        // Written whole, then renamed: a run killed part way leaves no half result.
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, serde_json::to_string_pretty(&r)?)
            .with_context(|| format!("writing {}", partial.display()))?;
        std::fs::rename(&partial, &path).with_context(|| format!("writing {}", path.display()))?;
        bar.inc(1);
    }
    Ok(())
}

fn load_results(opts: &EvalOptions, specs: &[TrialSpec]) -> Result<Vec<TrialResult>> {
    let mut out = Vec::new();
    for spec in specs {
        for method in methods_for(opts, spec) {
            let path = result_path(&opts.out, spec, method);
            if let Ok(text) = std::fs::read_to_string(&path) {
                out.push(serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))?);
            }
        }
    }
    Ok(out)
}

/// Success, collisions and length of one table cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellStats {
    pub trials: usize,
    pub successes: usize,
    pub collisions_per_trial: f64,
    /// Mean and standard deviation of the path length over successful trials.
    pub length_m: Option<(f64, f64)>,
}

pub fn cell_stats(results: &[&TrialResult]) -> CellStats {
    let trials = results.len();
    let successes: Vec<f64> =
        results.iter().filter(|r| r.report.goal_reached).map(|r| r.report.path_length_m).collect();
    let collisions = results.iter().map(|r| r.report.collisions as f64).sum::<f64>();
    let length_m = (!successes.is_empty()).then(|| {
        let n = successes.len() as f64;
        let mean = successes.iter().sum::<f64>() / n;
        let var = successes.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    });
    CellStats {
        trials,
        successes: successes.len(),
        collisions_per_trial: if trials > 0 { collisions / trials as f64 } else { 0.0 },
        length_m,
    }
}

/// Success weighted by path length (Anderson et al. 2018) over `results`: the mean of
/// S · l / max(p, l), l the expert route's length (the shortest path the evaluation knows), p the
/// path driven.
pub fn spl(results: &[&TrialResult]) -> f64 {
    if results.is_empty() {
        return 0.0;
    }
    // A fold from +0: `sum` of no terms is −0, which prints as "-0.00".
    let sum = results
        .iter()
        .filter(|r| r.report.goal_reached)
        .map(|r| r.route_length_m / r.report.path_length_m.max(r.route_length_m).max(1e-9))
        .fold(0.0, |a, b| a + b);
    sum / results.len() as f64
}

/// How every run of a cell ended: a row per (goal type, method, scene, task) with the runs
/// reached, SPL, the mean time to the goal over the runs that reached it, the count of each
/// outcome class ([`crate::run_outcome::Outcome`]), what held the stuck robots, the longest
/// stand-still outside a recovery, and the recoveries' share of commands.
pub fn outcome_table(results: &[TrialResult], methods: &[Method]) -> String {
    use crate::run_outcome::{Outcome, StillReason};
    let mut s = String::from("| goal | method | cell | runs | reached | SPL | time to goal (s) |");
    for o in Outcome::ALL.iter().skip(1) {
        let _ = write!(s, " {} |", o.label());
    }
    s += " stuck because | longest stand-still (s) |\n|---|---|---|---|---|---|---|";
    s += &"---|".repeat(Outcome::ALL.len() - 1 + 2);
    s += "\n";
    for ((goal, scene, task), cell) in cells(results) {
        for &method in methods {
            let runs = of_method(Some(&cell), method);
            if runs.is_empty() {
                continue;
            }
            let reached: Vec<f64> =
                runs.iter().filter_map(|r| r.report.time_to_goal_s.filter(|_| r.report.goal_reached)).collect();
            let time = if reached.is_empty() {
                "–".to_string()
            } else {
                format!("{:.1}", reached.iter().sum::<f64>() / reached.len() as f64)
            };
            let outcome_of = |r: &TrialResult| r.report.classification.map(|c| c.outcome);
            let _ = write!(
                s,
                "| {} | {} | {scene} {} | {} | {} | {:.2} | {time} |",
                goal.name(),
                method.label(),
                task.name(),
                runs.len(),
                runs.iter().filter(|r| r.report.goal_reached).count(),
                spl(&runs),
            );
            for o in Outcome::ALL.iter().skip(1) {
                let _ = write!(s, " {} |", runs.iter().filter(|r| outcome_of(r) == Some(*o)).count());
            }
            let reasons: Vec<String> = StillReason::ALL
                .iter()
                .filter_map(|w| {
                    let n = runs
                        .iter()
                        .filter(|r| r.report.classification.and_then(|c| c.still_reason) == Some(*w))
                        .count();
                    (n > 0).then(|| format!("{} {n}", w.label()))
                })
                .collect();
            let still = runs.iter().map(|r| r.report.longest_still_s).fold(0.0f64, f64::max);
            let reasons = if reasons.is_empty() { "–".to_string() } else { reasons.join(", ") };
            let _ = writeln!(s, " {reasons} | {still:.1} |");
        }
    }
    s
}

/// A declaration of arrival farther than this from the goal counts as a false arrival.
pub const FALSE_ARRIVAL_M: f64 = 1.0;

/// Image goals' localisation per cell and method ([`crate::localisation_score`]): frames within
/// one node of the truth over all the runs' frames, the mean node error, the mean of each run's
/// farthest distance from the route, how far along the route the runs truly got, and the runs
/// that declared arrival more than `FALSE_ARRIVAL_M` from the goal. Empty without image goals.
pub fn localisation_table(results: &[TrialResult], methods: &[Method]) -> String {
    let mut s = String::new();
    for ((goal, scene, task), cell) in cells(results) {
        for &method in methods {
            let runs = of_method(Some(&cell), method);
            let scores: Vec<_> = runs.iter().filter_map(|r| r.report.localisation.as_ref()).collect();
            if goal != GoalType::Image || scores.is_empty() {
                continue;
            }
            if s.is_empty() {
                s += "| method | cell | runs | frames within 1 node | mean node error | max off route (m, mean) | route progress (mean) | declared > 1 m away |\n|---|---|---|---|---|---|---|---|\n";
            }
            let frames: usize = scores.iter().map(|l| l.frames).sum();
            let within: usize = scores.iter().map(|l| l.within_one_node).sum();
            let n = scores.len() as f64;
            let error = scores.iter().map(|l| l.mean_node_error * l.frames as f64).sum::<f64>() / frames.max(1) as f64;
            let off = scores.iter().map(|l| l.max_route_distance_m).sum::<f64>() / n;
            let progress =
                scores.iter().map(|l| l.furthest_true_node as f64 / l.goal_node.max(1) as f64).sum::<f64>() / n;
            let false_arrivals =
                runs.iter().filter(|r| r.report.declared_goal_distance_m.is_some_and(|d| d > FALSE_ARRIVAL_M)).count();
            let _ = writeln!(
                s,
                "| {} | {scene} {} | {} | {within} of {frames} ({:.0} %) | {error:.2} | {off:.2} | {:.0} % | {false_arrivals} |",
                method.label(),
                task.name(),
                runs.len(),
                100.0 * within as f64 / frames.max(1) as f64,
                100.0 * progress
            );
        }
    }
    s
}

/// The Markdown table laid out like the paper's Table 1: a row per (goal type, method), a
/// column group per (scene, task) with Success, Collision and Length.
pub fn table(results: &[TrialResult], methods: &[Method]) -> String {
    let columns = sorted_distinct(results.iter().map(|r| (r.trial.scene.clone(), r.trial.task)));
    let goals = sorted_distinct(results.iter().map(|r| r.trial.goal_type));
    let by_cell = cells(results);
    let mut s = String::from("| goal | method |");
    for (scene, task) in &columns {
        let _ = write!(s, " {scene} {}: success | collisions | length (m) |", task.name());
    }
    s += "\n|---|---|";
    s += &"---|---|---|".repeat(columns.len());
    s += "\n";
    for goal in &goals {
        for method in methods {
            let _ = write!(s, "| {} | {} |", goal.name(), method.label());
            for (scene, task) in &columns {
                let c = cell_stats(&of_method(by_cell.get(&(*goal, scene.clone(), *task)), *method));
                if c.trials == 0 {
                    s += " – | – | – |";
                    continue;
                }
                let length = c.length_m.map(|(m, sd)| format!("{m:.2} ± {sd:.2}")).unwrap_or_else(|| "–".into());
                let _ = write!(
                    s,
                    " {}/{} ({:.0} %) | {:.2} | {length} |",
                    c.successes,
                    c.trials,
                    100.0 * c.successes as f64 / c.trials as f64,
                    c.collisions_per_trial
                );
            }
            s += "\n";
        }
    }
    s
}

/// Wilson score interval (95 %) of `successes` in `trials`, as fractions: honest at the
/// small counts and at 0 or all that a subset of the protocol gives.
pub fn wilson_interval(successes: usize, trials: usize) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let (n, z) = (trials as f64, 1.96);
    let p = successes as f64 / n;
    let centre = p + z * z / (2.0 * n);
    let spread = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    let denominator = 1.0 + z * z / n;
    (((centre - spread) / denominator).max(0.0), ((centre + spread) / denominator).min(1.0))
}

/// The totals under the table, a column per method: goals reached per goal type, over all
/// tasks and per task (with a 95 % interval), and collision events over all runs and per task.
pub fn totals(results: &[TrialResult], methods: &[Method]) -> String {
    let goals = sorted_distinct(results.iter().map(|r| r.trial.goal_type));
    let tasks = sorted_distinct(results.iter().map(|r| r.trial.task));
    let runs = |method: Method, keep: &dyn Fn(&TrialResult) -> bool| -> Vec<&TrialResult> {
        results.iter().filter(|r| r.method == method && keep(r)).collect()
    };
    let mut s = String::from("| totals |");
    for m in methods {
        let _ = write!(s, " {} |", m.label());
    }
    s += "\n|---|";
    s += &"---|".repeat(methods.len());
    s += "\n";
    let reached_row = |s: &mut String, label: String, keep: &dyn Fn(&TrialResult) -> bool| {
        let _ = write!(s, "| {label} |");
        for &m in methods {
            let rs = runs(m, keep);
            let hits = rs.iter().filter(|r| r.report.goal_reached).count();
            let (lo, hi) = wilson_interval(hits, rs.len());
            let _ = write!(s, " {hits} of {} ({:.0}–{:.0} %) |", rs.len(), 100.0 * lo, 100.0 * hi);
        }
        s.push('\n');
    };
    for &goal in &goals {
        reached_row(&mut s, format!("{} goals reached", goal.name()), &|r| r.trial.goal_type == goal);
        for &task in &tasks {
            let keep = |r: &TrialResult| r.trial.goal_type == goal && r.trial.task == task;
            reached_row(&mut s, format!("{} task, {} goals reached", task.name(), goal.name()), &keep);
        }
    }
    let collisions_row = |s: &mut String, label: String, keep: &dyn Fn(&TrialResult) -> bool| {
        let _ = write!(s, "| {label} |");
        for &m in methods {
            let rs = runs(m, keep);
            let events: u64 = rs.iter().map(|r| r.report.collisions as u64).sum();
            let _ = write!(s, " {events} in {} runs |", rs.len());
        }
        s.push('\n');
    };
    collisions_row(&mut s, "collision events, all runs".into(), &|_| true);
    for &task in &tasks {
        collisions_row(&mut s, format!("collision events, {} task", task.name()), &|r| r.trial.task == task);
    }
    s
}

fn csv(results: &[TrialResult]) -> String {
    let mut s = String::from(
        "trial,task,goal_type,scene,world,index,seed,method,start_x,start_y,start_yaw,goal_x,goal_y,route_length_m,time_limit_s,obstacles_added,reached,declared_reached,final_goal_distance_m,collisions,path_length_m,sim_time_s,plans,wall_s,time_to_goal_s,outcome,still_reason,longest_still_s,declared_goal_distance_m,localised_share\n",
    );
    for r in results {
        let t = &r.trial;
        let p = &r.report;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.1},{},{},{},{},{},{:.3},{:.2},{},{:.1},{},{},{},{:.1},{},{}",
            t.id,
            t.task.name(),
            t.goal_type.name(),
            t.scene,
            t.world,
            t.index,
            t.seed,
            r.method.name(),
            t.start[0],
            t.start[1],
            t.start[2],
            t.goal[0],
            t.goal[1],
            r.route_length_m,
            r.time_limit_s,
            r.obstacles_added,
            p.goal_reached,
            p.declared_reached,
            p.final_goal_distance_m.map(|d| format!("{d:.3}")).unwrap_or_default(),
            p.collisions,
            p.path_length_m,
            p.sim_time_s,
            p.plans,
            r.wall_s,
            p.time_to_goal_s.map(|t| format!("{t:.2}")).unwrap_or_default(),
            p.classification.map(|c| format!("{:?}", c.outcome)).unwrap_or_default(),
            p.classification.and_then(|c| c.still_reason).map(|w| format!("{w:?}")).unwrap_or_default(),
            p.longest_still_s,
            p.declared_goal_distance_m.map(|d| format!("{d:.3}")).unwrap_or_default(),
            p.localisation.as_ref().map(|l| format!("{:.3}", l.within_one_node_share())).unwrap_or_default()
        );
    }
    s
}

/// results.md, trials.csv, trials.json and the pictures, from every result so far.
pub fn write_summary(out: &Path, results: &[TrialResult], methods: &[Method]) -> Result<()> {
    let wall: f64 = results.iter().map(|r| r.wall_s).sum();
    let localisation = localisation_table(results, methods);
    let localisation = if localisation.is_empty() {
        String::new()
    } else {
        format!("## Localisation (image goals)\n\n{localisation}\n")
    };
    let md = format!(
        "# navid eval\n\n{} runs ({:.0} s of runs in all).\n\n{}\n{}\n## How the runs ended\n\n{}\n{localisation}![success and collisions](success_collisions.svg)\n",
        results.len(),
        wall,
        table(results, methods),
        totals(results, methods),
        outcome_table(results, methods)
    );
    std::fs::write(out.join("results.md"), md)?;
    std::fs::write(out.join("trials.csv"), csv(results))?;
    std::fs::write(out.join("trials.json"), serde_json::to_string_pretty(results)?)?;
    crate::eval_plots::bar_chart(results, methods, &out.join("success_collisions.svg"))?;
    crate::eval_plots::trajectories(results, methods, &out.join("trajectories"))?;
    Ok(())
}

/// The distinct values of `items`, in order: the rows and columns a set of results spans.
pub fn sorted_distinct<T: Ord>(items: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = items.collect();
    out.sort();
    out.dedup();
    out
}

/// The runs of `method` among a cell's (none when the cell is absent).
pub fn of_method<'a>(cell: Option<&Vec<&'a TrialResult>>, method: Method) -> Vec<&'a TrialResult> {
    cell.into_iter().flatten().filter(|r| r.method == method).copied().collect()
}

/// Results grouped by cell (goal type, scene, task), in a stable order.
pub fn cells(results: &[TrialResult]) -> BTreeMap<(GoalType, String, Task), Vec<&TrialResult>> {
    let mut out: BTreeMap<(GoalType, String, Task), Vec<&TrialResult>> = BTreeMap::new();
    for r in results {
        out.entry((r.trial.goal_type, r.trial.scene.clone(), r.trial.task)).or_default().push(r);
    }
    out
}

/// A scored run for tests: trial 0 of `task`, point goal, indoor_07.
#[cfg(test)]
pub(crate) fn sample_result(task: Task, method: Method, reached: bool, collisions: u32, length: f64) -> TrialResult {
    TrialResult {
        trial: TrialSpec {
            id: format!("{}_point_indoor_07_000", task.name()),
            task,
            goal_type: GoalType::Point,
            world: "worlds/eval/indoor_07.yaml".into(),
            scene: "indoor".into(),
            index: 0,
            seed: 1,
            start: [0.0; 3],
            goal: [1.0, 1.0],
        },
        method,
        route_length_m: 4.0,
        time_limit_s: 36.0,
        obstacles_added: 2,
        report: RunReport { goal_reached: reached, collisions, path_length_m: length, ..Default::default() },
        wall_s: 1.0,
        build: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(method: Method, reached: bool, collisions: u32, length: f64) -> TrialResult {
        sample_result(Task::Obstacle, method, reached, collisions, length)
    }

    /// Resuming compares a rerun's outcome with the stored one to the last bit: that needs JSON
    /// that reads back exactly (serde_json's `float_roundtrip`; its default parser is one unit
    /// in the last place off for these three numbers).
    #[test]
    fn results_read_back_from_json_to_the_last_bit() {
        let mut r = sample_result(Task::Basic, Method::Guided, true, 0, 6.041457291302884);
        r.report.final_goal_distance_m = Some(0.10863401388756701);
        r.trial.goal = [9.514982647359119, 46.695676872737444];
        let back: TrialResult = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(outcome(&back.report), outcome(&r.report));
        assert_eq!(back.trial.goal.map(f64::to_bits), r.trial.goal.map(f64::to_bits));
    }

    #[test]
    fn the_localisation_table_pools_image_runs_and_counts_false_arrivals() {
        use crate::localisation_score::LocalisationScore;
        let image = |within: usize, declared_m: Option<f64>| {
            let mut r = result(Method::Guided, false, 0, 1.0);
            r.trial.goal_type = GoalType::Image;
            r.report.declared_goal_distance_m = declared_m;
            r.report.localisation = Some(LocalisationScore {
                frames: 10,
                within_one_node: within,
                mean_node_error: 1.0,
                max_route_distance_m: 2.0,
                goal_node: 10,
                furthest_true_node: 5,
                timeline: Vec::new(),
            });
            r
        };
        let results = vec![image(9, Some(0.3)), image(3, Some(2.5)), result(Method::Guided, true, 0, 1.0)];
        let t = localisation_table(&results, &[Method::Guided]);
        assert!(
            t.contains("| navid (guided) | indoor obstacle | 2 | 12 of 20 (60 %) | 1.00 | 2.00 | 50 % | 1 |"),
            "{t}"
        );
        assert_eq!(t.lines().count(), 3, "a header, its rule and one row (the point run has no row): {t}");
        assert!(localisation_table(&results[2..], &[Method::Guided]).is_empty());
    }

    #[test]
    fn parameter_overrides_reach_the_node_params_and_bad_ones_are_refused() {
        let ablation = Ablation {
            planner_set: vec!["grid_path.lethal_cost=0.3".parse().unwrap()],
            controller_set: vec!["monitor_cost = 0.3".parse().unwrap()],
            ..Ablation::default()
        };
        assert!(ablation.planner_params().ends_with(", grid_path.lethal_cost: 0.3"), "{}", ablation.planner_params());
        assert_eq!(ablation.controller_params(), "recovery.enabled: true, monitor_cost: 0.3");
        let oracle = Ablation {
            oracle_localisation: true,
            topomap_set: vec!["radius=6".parse().unwrap()],
            ..Ablation::default()
        };
        assert_eq!(oracle.topomap_params(), ", subgoal_source: true_pose, radius: 6");
        assert_eq!(Ablation::default().topomap_params(), "");
        // Simulator overrides land in sim_node's block mapping of the launch config.
        let drift = Ablation { sim_set: vec!["odom_drift=0.05".parse().unwrap()], ..Ablation::default() };
        let launch = ClosedLoop {
            duration_s: 1.0,
            planner_params: "mode: explore".into(),
            sim_params: drift.sim_params(),
            quiet: true,
            end_at_goal: Some(([1.0, 2.0], 0.5)),
            ..ClosedLoop::new(Path::new("w.yaml"), Path::new("run.mcap"))
        }
        .launch_yaml();
        let doc: serde_yaml::Value = serde_yaml::from_str(&launch).unwrap();
        let sim = &doc["nodes"][0]["params"];
        assert_eq!(
            (sim["odom_drift"].as_f64(), sim["end_goal_radius_m"].as_f64()),
            (Some(0.05), Some(0.5)),
            "{launch}"
        );
        for bad in ["no_equals", "=1", "a b=1", "k=", "k=1, x: 2", "k={}", "k=a:b"] {
            assert!(bad.parse::<ParamOverride>().is_err(), "{bad} was accepted");
        }
    }

    #[test]
    fn a_folder_refuses_runs_with_other_settings() {
        let dir = tempfile::tempdir().unwrap();
        let settings = Settings {
            seed: 0,
            obstacles: 2,
            radius_m: 0.5,
            dt_s: 1.0,
            stack: Stack::InProcess,
            ablation: Ablation::default(),
        };
        check_settings(dir.path(), &settings).unwrap();
        check_settings(dir.path(), &settings).expect("the same settings resume");
        let other = Settings { ablation: Ablation { samples: 4, ..Ablation::default() }, ..settings.clone() };
        let err = check_settings(dir.path(), &other).unwrap_err().to_string();
        assert!(err.contains("other settings") && err.contains("\"samples\":4"), "{err}");
        let reseeded = Settings { seed: 9, ..settings };
        assert!(check_settings(dir.path(), &reseeded).is_err(), "another seed draws other trials under the same ids");
    }

    #[test]
    fn cell_statistics_count_successes_and_average_length_over_them_only() {
        let a = result(Method::Guided, true, 0, 4.0);
        let b = result(Method::Guided, true, 1, 6.0);
        let c = result(Method::Guided, false, 3, 1.0);
        let s = cell_stats(&[&a, &b, &c]);
        assert_eq!((s.trials, s.successes), (3, 2));
        assert!((s.collisions_per_trial - 4.0 / 3.0).abs() < 1e-12);
        let (mean, sd) = s.length_m.unwrap();
        assert!((mean - 5.0).abs() < 1e-12 && (sd - 1.0).abs() < 1e-12);
        assert_eq!(cell_stats(&[&c]).length_m, None);
    }

    #[test]
    fn the_table_has_a_row_per_goal_and_method_and_a_column_group_per_scene_and_task() {
        let rs = vec![result(Method::Guided, true, 0, 4.0), result(Method::Unguided, false, 2, 1.0)];
        let t = table(&rs, &[Method::Guided, Method::Unguided]);
        assert!(t.contains("| goal | method | indoor obstacle: success | collisions | length (m) |"), "{t}");
        assert!(t.contains("| point | navid (guided) | 1/1 (100 %) | 0.00 | 4.00 ± 0.00 |"), "{t}");
        assert!(t.contains("| point | w/o guidance | 0/1 (0 %) | 2.00 | – |"), "{t}");
    }

    #[test]
    fn totals_count_goals_reached_and_collision_events_per_method() {
        let rs = vec![
            result(Method::Guided, true, 0, 4.0),
            result(Method::Guided, false, 1, 1.0),
            sample_result(Task::Basic, Method::Guided, true, 2, 5.0),
            result(Method::Unguided, false, 3, 1.0),
        ];
        let t = totals(&rs, &[Method::Guided, Method::Unguided]);
        assert!(t.starts_with("| totals | navid (guided) | w/o guidance |\n|---|---|---|\n"), "{t}");
        assert!(t.contains("| point goals reached | 2 of 3 (21–94 %) | 0 of 1 (0–79 %) |"), "{t}");
        assert!(t.contains("| obstacle task, point goals reached | 1 of 2 (9–91 %) | 0 of 1 (0–79 %) |"), "{t}");
        assert!(t.contains("| basic task, point goals reached | 1 of 1 (21–100 %) | 0 of 0 (0–100 %) |"), "{t}");
        assert!(t.contains("| collision events, all runs | 3 in 3 runs | 3 in 1 runs |"), "{t}");
        assert!(t.contains("| collision events, obstacle task | 1 in 2 runs | 3 in 1 runs |"), "{t}");
        assert!(!t.contains("image"), "no image-goal rows without image-goal runs: {t}");
    }

    #[test]
    fn spl_weights_success_by_the_route_over_the_path_driven() {
        // route_length_m is 4 m: a success over 5 m counts 0.8, a failure 0.
        let (hit, miss) = (result(Method::Guided, true, 0, 5.0), result(Method::Guided, false, 0, 2.0));
        assert!((spl(&[&hit, &miss]) - 0.4).abs() < 1e-12);
        assert_eq!(format!("{:.2}", spl(&[&miss])), "0.00", "no success is 0, not -0");
        assert_eq!(spl(&[]), 0.0);
    }

    #[test]
    fn the_wilson_interval_brackets_the_rate_and_stays_within_zero_and_one() {
        let (lo, hi) = wilson_interval(73, 120);
        assert!((lo - 0.519).abs() < 1e-3 && (hi - 0.691).abs() < 1e-3, "{lo} {hi}");
        assert_eq!(wilson_interval(0, 20).0, 0.0);
        assert!(wilson_interval(0, 20).1 > 0.1 && wilson_interval(20, 20).1 > 0.999);
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
    }

    #[test]
    fn trials_are_fixed_by_their_seed_and_differ_between_indices() {
        let world = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../worlds/eval/indoor_07.yaml"));
        let a = trial_spec(world, Task::Basic, GoalType::Point, 0, 5).unwrap();
        assert_eq!(a, trial_spec(world, Task::Basic, GoalType::Point, 0, 5).unwrap());
        let b = trial_spec(world, Task::Basic, GoalType::Point, 1, 5).unwrap();
        assert_ne!((a.start, a.goal), (b.start, b.goal));
        let d = ((a.goal[0] - a.start[0]).powi(2) + (a.goal[1] - a.start[1]).powi(2)).sqrt();
        assert!((3.0..=6.0).contains(&d), "basic goals are 3–6 m away: {d}");
        let long = trial_spec(world, Task::Long, GoalType::Point, 0, 5).unwrap();
        let d = ((long.goal[0] - long.start[0]).powi(2) + (long.goal[1] - long.start[1]).powi(2)).sqrt();
        assert!(d >= 8.0, "long goals are farther: {d}");
        assert_eq!(a.scene, "indoor");
    }

    #[test]
    fn names_parse_and_unknown_ones_are_refused() {
        assert_eq!("first_sample".parse::<Method>().unwrap(), Method::FirstSample);
        assert_eq!("obstacle".parse::<Task>().unwrap(), Task::Obstacle);
        assert!("nomad".parse::<Method>().unwrap_err().contains("guided, unguided, first_sample"));
    }
}
