//! The `navid` command. Glue only: each subcommand calls into the navid library.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "navid", version, about = "NaviDiffusor visual navigation for ROS 2: tools and launcher")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Start the nodes of a launch config (YAML), each in its own process.
    Launch {
        /// The launch config, e.g. launch_configs/probe_loopback.yaml.
        config: Option<PathBuf>,
        /// List the node kinds a launch config can use, and exit.
        #[arg(long)]
        list_kinds: bool,
    },
    /// Inspect, check, cut and recover MCAP logs (rosbag2 conventions).
    Bag {
        #[command(subcommand)]
        which: BagCmd,
    },
    /// Generate, draw and look into simulator worlds.
    World {
        #[command(subcommand)]
        which: WorldCmd,
    },
    /// Cost maps offline: a log's depth and odometry through the TSDF and cost grid.
    Costmap {
        #[command(subcommand)]
        which: CostmapCmd,
    },
    /// Inspect policy models (a directory with model.yaml + model.safetensors).
    Model {
        #[command(subcommand)]
        which: ModelCmd,
    },
    /// Training datasets from the simulator's expert.
    Dataset {
        #[command(subcommand)]
        which: DatasetCmd,
    },
    /// Benchmarks that print figures (never used as pass/fail checks).
    Bench {
        #[command(subcommand)]
        which: BenchCmd,
    },
    /// The main job end to end: record a route with the expert, build its topological map, add
    /// obstacles, then navigate it by image goal and by point goal through every node over DDS.
    Demo {
        #[arg(long, default_value = "worlds/eval/indoor_07.yaml")]
        world: PathBuf,
        /// Start pose in map: x y yaw.
        #[arg(long, num_args = 3, default_values_t = [1.51, 4.94, 0.63])]
        start: Vec<f64>,
        /// The route's goal in map: x y.
        #[arg(long, num_args = 2, default_values_t = [9.36, 7.14])]
        goal: Vec<f64>,
        #[arg(long, default_value_t = 2)]
        obstacles: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Seconds of route between topological nodes.
        #[arg(long, default_value_t = 1.0)]
        dt: f64,
        #[arg(long, default_value = "demo_output")]
        out: PathBuf,
    },
    /// The paper's Table 1 protocol on the simulator through the node processes: tasks x goal
    /// types x evaluation worlds x trials, each driven by every method; resumable from --out.
    Eval(EvalArgs),
    /// Step through recorded planning cycles: candidates (guided and unguided), the chosen path,
    /// the executed track and the cost map, top down and in the camera; one run or two stacked.
    Compare {
        /// One log, or two to stack cycle by cycle (matched by stamp).
        #[arg(num_args = 1..=2, required = true)]
        bags: Vec<PathBuf>,
        #[arg(long, default_value = "compare_output")]
        out: PathBuf,
        /// Every n-th planning cycle of the first log.
        #[arg(long, default_value_t = 4)]
        every: usize,
        #[arg(long, default_value_t = 60)]
        max_frames: usize,
    },
    /// Topological maps (routes of goal images) for image-goal navigation.
    Topomap {
        #[command(subcommand)]
        which: TopomapCmd,
    },
    /// The outcome of a recorded closed-loop run: goal reached, collisions, path length, time.
    Report {
        bag: PathBuf,
        /// The goal in map (x y), for the final distance to it.
        #[arg(long, num_args = 2)]
        goal: Option<Vec<f64>>,
        /// With --goal: "reached" means the run ends within this many metres of it.
        #[arg(long, default_value_t = navid::run_report::DEFAULT_GOAL_RADIUS_M)]
        radius: f64,
        /// An image-goal run's topological map (with map poses, from a simulator log): score
        /// /topomap/closest_node against the node nearest the true pose.
        #[arg(long)]
        topomap: Option<PathBuf>,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum TopomapCmd {
    /// A map from a log: the camera frame at or after every --dt seconds of log time, with its
    /// odometry pose (and /sim/pose when logged). With --from-sim the log is first recorded:
    /// the expert drives --world from --start to --goal (into OUT/route.mcap).
    Build {
        #[arg(long, required_unless_present = "from_sim", conflicts_with = "from_sim")]
        bag: Option<PathBuf>,
        #[arg(long, requires_all = ["world", "start", "goal"])]
        from_sim: bool,
        #[arg(long)]
        world: Option<PathBuf>,
        /// Start pose in map: x y yaw (with --from-sim).
        #[arg(long, num_args = 3, allow_negative_numbers = true)]
        start: Option<Vec<f64>>,
        /// Goal in map: x y (with --from-sim).
        #[arg(long, num_args = 2, allow_negative_numbers = true)]
        goal: Option<Vec<f64>>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 1.0)]
        dt: f64,
        #[arg(long)]
        out: PathBuf,
        /// Camera topic (raw; its /compressed is read too).
        #[arg(long, default_value = "/camera/image_raw")]
        camera_topic: String,
        #[arg(long, default_value = "/odom")]
        odom_topic: String,
    },
}

#[derive(Subcommand)]
enum BagCmd {
    /// Duration, time range, size, compression, and each topic's type, count and frequency.
    Info { file: PathBuf },
    /// Print messages, decoded for known types: one JSON object per line, or YAML documents.
    Cat {
        file: PathBuf,
        /// Only these topics (repeatable).
        #[arg(long = "topic")]
        topics: Vec<String>,
        #[arg(long)]
        yaml: bool,
        /// Print long numeric arrays (image data) in full.
        #[arg(long)]
        full: bool,
    },
    /// Copy a time window and/or some topics into a new log.
    Cut {
        input: PathBuf,
        output: PathBuf,
        /// Start, seconds after the first message.
        #[arg(long)]
        from: Option<f64>,
        /// End, seconds after the first message.
        #[arg(long)]
        to: Option<f64>,
        #[arg(long = "topic")]
        topics: Vec<String>,
        /// zstd, lz4 or none.
        #[arg(long, default_value = "zstd")]
        compression: String,
    },
    /// Check CRCs, indexes and statistics; print what is damaged.
    Verify { file: PathBuf },
    /// Rewrite every intact message of a damaged or unfinished log into a complete one. Exit
    /// status: 0 nothing was damaged, 3 damaged places were skipped, 1 nothing could be recovered.
    Recover {
        input: PathBuf,
        output: PathBuf,
        #[arg(long, default_value = "zstd")]
        compression: String,
    },
}

#[derive(Subcommand)]
enum WorldCmd {
    /// Write seeded procedural worlds as YAML (`<prefix>_<seed>.yaml`).
    Generate {
        /// indoor (office floor) or outdoor (town block).
        #[arg(long)]
        kind: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 1)]
        count: u64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "world")]
        prefix: String,
    },
    /// Top-down picture of a world (PNG).
    Draw {
        world: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 20.0)]
        pixels_per_m: f32,
    },
    /// Camera view (and depth) from a pose in a world (PNG).
    View {
        world: PathBuf,
        /// x,y,yaw in the world frame (metres, radians).
        #[arg(long)]
        pose: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 160)]
        width: u32,
        #[arg(long, default_value_t = 120)]
        height: u32,
        #[arg(long, default_value_t = 0.0)]
        pitch_deg: f32,
        /// Randomise the appearance with this seed (default: the world's nominal look).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Add obstacles along an episode's track (the Obstacle task); they are marked `injected`.
    Inject {
        world: PathBuf,
        /// Episode bag whose /sim/pose track is the route.
        #[arg(long)]
        bag: PathBuf,
        #[arg(long, default_value_t = 3)]
        count: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The new world file.
        #[arg(long)]
        out: PathBuf,
        /// Also draw the new world with the track (PNG).
        #[arg(long)]
        picture: Option<PathBuf>,
    },
    /// Draw an episode bag's ground-truth track, start and goal over its world (PNG).
    Episode {
        bag: PathBuf,
        #[arg(long)]
        world: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum CostmapCmd {
    /// Score the cost maps that costmap_node published in recorded runs (their last /costmap)
    /// against the worlds they drove in, where the true camera could see; per log and pooled.
    Score {
        /// Logs (MCAP) with /costmap, /depth/image, /camera/camera_info, /sim/pose, /tf_static,
        /// as `navid eval` and `navid demo` record them.
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// The world of every log (default: `world.yaml` beside each log, as `navid eval` writes).
        #[arg(long)]
        world: Option<PathBuf>,
        /// Write the scores as JSON too.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Integrate every depth image of a log (to --until), write the final cost grid as a PNG,
    /// and with --world score its obstacles against the true geometry.
    Replay {
        bag: PathBuf,
        #[arg(long, default_value = "/sim/depth")]
        depth_topic: String,
        #[arg(long, default_value = "/camera/camera_info")]
        camera_info_topic: String,
        /// The world the log was recorded in (for the score and the outline of true obstacles).
        #[arg(long)]
        world: Option<PathBuf>,
        /// Seconds of log to integrate.
        #[arg(long)]
        until: Option<f64>,
        /// Integrate each frame alone (the reference's per-frame map) instead of fusing.
        #[arg(long)]
        single_frame: bool,
        /// Carve free space along every n-th pixel row and column (0: none).
        #[arg(long)]
        carve_stride: Option<usize>,
        /// TSDF and cost settings from a costmap_node parameters file (its `tsdf:` and
        /// `costmap:` sections, plain or under `costmap_node: ros__parameters:`).
        #[arg(long)]
        params: Option<PathBuf>,
        #[arg(long, default_value = "costmap.png")]
        out: PathBuf,
        /// Pixels per cell in the picture.
        #[arg(long, default_value_t = 2)]
        scale: u32,
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ModelCmd {
    /// Config, parameter counts per module, and a check that the network builds.
    Info { model: PathBuf },
    /// Encoders, one UNet noise prediction and the distance head on given tensors (safetensors:
    /// obs, goal, goal_mask, sample, timestep -> condition, noise, distance).
    Run {
        model: PathBuf,
        #[arg(long)]
        inputs: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Offline score on episode logs: unguided samples (goal hidden and seen) against the
    /// expert's future: endpoint error, best of N, share colliding with the true geometry.
    Eval {
        model: PathBuf,
        /// Episode logs or folders of them (from `navid dataset generate`).
        #[arg(long = "data", required = true, num_args = 1..)]
        data: Vec<PathBuf>,
        /// Folder holding the logs' worlds (`<world>.yaml`).
        #[arg(long, default_value = "worlds/eval")]
        worlds: PathBuf,
        /// Score every n-th camera frame.
        #[arg(long, default_value_t = 4)]
        every: usize,
        #[arg(long, default_value_t = 8)]
        samples: usize,
        /// The seen goal is this many frames ahead.
        #[arg(long, default_value_t = 8)]
        goal_offset: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 0.2)]
        robot_radius: f32,
        #[arg(long)]
        max_episodes: Option<usize>,
        /// Seconds of log between the nodes of the localisation score's maps (as `navid eval --dt`).
        #[arg(long, default_value_t = 1.0)]
        node_spacing: f64,
        /// Classifier-free guidance scale on the seen goals (planner_node's image_goal_cfg_scale
        /// and point_goal_cfg_scale; 1: the network as trained).
        #[arg(long, default_value_t = 1.0)]
        cfg_scale: f32,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum DatasetCmd {
    /// Expert episodes over the given worlds, one MCAP bag each (resumable, deterministic).
    Generate {
        /// World files or folders of them (repeatable).
        #[arg(long = "worlds", required = true, num_args = 1..)]
        worlds: Vec<PathBuf>,
        #[arg(long, default_value_t = 100)]
        episodes: u64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Camera rate recorded (Hz).
        #[arg(long, default_value_t = 4.0)]
        image_rate_hz: f64,
        /// jpeg (CompressedImage) or raw (rgb8 Image).
        #[arg(long, default_value = "jpeg")]
        image_format: String,
        /// Ground-truth depth with every n-th image (0: none).
        #[arg(long, default_value_t = 1)]
        depth_every: u32,
        /// Episode settings (YAML, EpisodeConfig fields); flags above override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
}

/// `navid eval`'s flags; they become [`navid::eval::EvalOptions`].
#[derive(clap::Args)]
struct EvalArgs {
    #[arg(long, default_value = "eval_output")]
    out: PathBuf,
    /// World files or folders.
    #[arg(long = "worlds", num_args = 1.., default_values = ["worlds/eval"])]
    worlds: Vec<PathBuf>,
    /// basic, obstacle, long.
    #[arg(long, value_delimiter = ',', default_value = "basic,obstacle,long")]
    tasks: Vec<navid::eval::Task>,
    /// point, image.
    #[arg(long, value_delimiter = ',', default_value = "point,image")]
    goals: Vec<navid::eval::GoalType>,
    /// guided, unguided, first_sample, route (point goals only).
    #[arg(long, value_delimiter = ',', default_value = "guided,unguided,first_sample")]
    methods: Vec<navid::eval::Method>,
    /// Trials per (task, goal type, world).
    #[arg(long, default_value_t = 50)]
    trials: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Obstacles added on the route in the obstacle task.
    #[arg(long, default_value_t = 2)]
    obstacles: usize,
    /// Success radius around the goal (m).
    #[arg(long, default_value_t = navid::run_report::DEFAULT_GOAL_RADIUS_M)]
    radius: f64,
    /// Seconds of route between topological nodes (image goals).
    #[arg(long, default_value_t = 1.0)]
    dt: f64,
    /// Trials side by side (each with its own ROS domain); each trial runs five processes.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    #[arg(long, default_value_t = 120)]
    domain_id: u16,
    /// in_process (the nodes' cores in this process, lockstep) or nodes (the node processes over DDS).
    #[arg(long, default_value = "in_process")]
    stack: navid::eval::Stack,
    /// Ablation: the cost map from the simulator's ground-truth depth.
    #[arg(long)]
    ground_truth_depth: bool,
    /// Ablation: the reference's per-frame cost map instead of the fused TSDF.
    #[arg(long)]
    single_frame: bool,
    #[arg(long, default_value_t = 8)]
    samples: usize,
    /// Guidance after the denoising steps t <= this.
    #[arg(long, default_value_t = 6)]
    guidance_from: usize,
    #[arg(long, default_value_t = 0.006)]
    collision_weight: f64,
    #[arg(long, default_value_t = 0.03)]
    goal_weight: f64,
    /// Ablation: lowest-cost selection without consistency or smoothing.
    #[arg(long)]
    no_selection: bool,
    /// s_t of each guidance step.
    #[arg(long, default_value_t = 1.0)]
    guidance_scale: f64,
    /// Take the cost gradient at each step's predicted clean sample.
    #[arg(long)]
    guide_predicted_clean: bool,
    /// Ablation: let the selection choose candidates the controller would stop on.
    #[arg(long)]
    no_avoid_blocked: bool,
    /// Ablation: no controller recoveries (spin, back up, wait).
    #[arg(long)]
    no_recovery: bool,
    /// Ablation: the paper's straight-line goal cost instead of a carrot on the cost grid's
    /// shortest path to the point goal.
    #[arg(long)]
    no_grid_path: bool,
    /// Ablation: follow the policy's path up to the goal, never the grid path's final approach.
    #[arg(long)]
    no_final_approach: bool,
    /// Ablation: set any planner parameter, KEY=VALUE (repeatable), e.g.
    /// `--planner-set grid_path.lethal_cost=0.3`.
    #[arg(long = "planner-set", value_name = "KEY=VALUE")]
    planner_set: Vec<navid::eval::ParamOverride>,
    /// Ablation: set any controller parameter, KEY=VALUE (repeatable).
    #[arg(long = "controller-set", value_name = "KEY=VALUE")]
    controller_set: Vec<navid::eval::ParamOverride>,
    /// Ablation: set any topomap_node parameter (image goals), KEY=VALUE (repeatable).
    #[arg(long = "topomap-set", value_name = "KEY=VALUE")]
    topomap_set: Vec<navid::eval::ParamOverride>,
    /// Ablation: set any sim_node parameter, KEY=VALUE (repeatable), e.g. `--sim-set
    /// odom_drift=0.05` for odometry with a per-run scale error.
    #[arg(long = "sim-set", value_name = "KEY=VALUE")]
    sim_set: Vec<navid::eval::ParamOverride>,
    /// Ablation (image goals): the subgoal from the simulator's true pose (the node nearest it,
    /// then the next), not the distance head: the policy's goal following measured alone.
    #[arg(long)]
    oracle_localisation: bool,
    /// The quick protocol for iterating: basic and obstacle tasks, point goals, guided and
    /// w/o guidance, `QUICK_TRIALS` trials per cell on the evaluation worlds (replaces --tasks,
    /// --goals, --methods and --trials).
    #[arg(long)]
    quick: bool,
}

/// Trials per cell of `navid eval --quick`.
const QUICK_TRIALS: usize = 6;

impl From<EvalArgs> for navid::eval::EvalOptions {
    fn from(a: EvalArgs) -> Self {
        use navid::eval::{GoalType, Method, Task};
        let (tasks, goals, methods, trials) = if a.quick {
            (
                vec![Task::Basic, Task::Obstacle],
                vec![GoalType::Point],
                vec![Method::Guided, Method::Unguided],
                QUICK_TRIALS,
            )
        } else {
            (a.tasks, a.goals, a.methods, a.trials)
        };
        navid::eval::EvalOptions {
            out: a.out,
            worlds: a.worlds,
            tasks,
            goals,
            methods,
            trials,
            seed: a.seed,
            obstacles: a.obstacles,
            radius_m: a.radius,
            dt_s: a.dt,
            jobs: a.jobs,
            first_domain: a.domain_id,
            stack: a.stack,
            build: navid::bench_report::version_string(std::path::Path::new(".")),
            ablation: navid::eval::Ablation {
                ground_truth_depth: a.ground_truth_depth,
                single_frame: a.single_frame,
                samples: a.samples,
                guidance_from: a.guidance_from,
                collision_weight: a.collision_weight,
                goal_weight: a.goal_weight,
                selection: !a.no_selection,
                guidance_scale: a.guidance_scale,
                guide_predicted_clean: a.guide_predicted_clean,
                avoid_blocked: !a.no_avoid_blocked,
                recovery: !a.no_recovery,
                grid_path: !a.no_grid_path,
                final_approach: !a.no_final_approach,
                planner_set: a.planner_set,
                controller_set: a.controller_set,
                oracle_localisation: a.oracle_localisation,
                topomap_set: a.topomap_set,
                sim_set: a.sim_set,
            },
        }
    }
}

#[derive(Subcommand)]
enum BenchCmd {
    /// Every benchmark below in one run, written as one Markdown report: p50/p95 per stage
    /// (decode, depth, TSDF, cost grid, encoders, guided sampling, selection, control, camera →
    /// /plan) at 160x120 and 640x480, /plan rate, DDS image and MCAP throughput.
    All {
        /// Write the report here too (default: printed only).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Few repeats and short cases: checks the report, not the figures.
        #[arg(long)]
        quick: bool,
        /// Depth backend: auto (what depth_node uses), tract or onnxruntime.
        #[arg(long, default_value = "auto")]
        backend: String,
        /// ROS domain of the first DDS case (the others count up from it).
        #[arg(long, default_value_t = 100)]
        domain_id: u16,
    },
    /// One planning cycle's network work in candle (encode, 10 UNet steps at batch N, distance
    /// head); prints one JSON line (scripts/bench_model adds PyTorch beside it).
    Model {
        model: PathBuf,
        #[arg(long, default_value_t = 8)]
        samples: usize,
        #[arg(long, default_value_t = 20)]
        repeats: usize,
        /// Leave denormal floats on (to measure what flush-to-zero saves).
        #[arg(long)]
        no_ftz: bool,
    },
    /// One planning cycle per stage (preprocess, encoders, guided sampling, selection) with
    /// cost guidance against a cost grid, p50/p95 over repeats.
    Planner {
        /// Policy model directory (default: the bundled models/navid_default).
        #[arg(long, default_value = "models/navid_default")]
        model: PathBuf,
        #[arg(long, default_value_t = 8)]
        samples: usize,
        #[arg(long, default_value_t = 30)]
        repeats: usize,
        /// image_goal, point_goal or explore.
        #[arg(long, default_value = "point_goal")]
        mode: String,
        /// Also time the unguided twin (publish_unguided).
        #[arg(long)]
        unguided: bool,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Depth inference, TSDF integration and cost grid per frame (160x120 and 640x480 frames);
    /// depth through one backend per run (--backend), optionally a second model (--model).
    Perception {
        /// Depth model directories or .onnx files (default: the bundled models/navid_depth).
        #[arg(long = "model", num_args = 1..)]
        models: Vec<PathBuf>,
        /// tract or onnxruntime.
        #[arg(long, default_value = "tract")]
        backend: String,
        /// ONNX Runtime intra-op threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Test-time augmentation: none, flip (depth_node's default) or flip_shift.
        #[arg(long, default_value = "flip")]
        augmentation: String,
        #[arg(long, default_value_t = 30)]
        repeats: usize,
        /// Leave out TSDF and cost grid.
        #[arg(long)]
        depth_only: bool,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Renderer frames per second on one core, per world and image size.
    Sim {
        /// Worlds to render (files or folders); default: the bundled evaluation worlds.
        #[arg(long = "worlds", num_args = 1..)]
        worlds: Vec<PathBuf>,
        #[arg(long, default_value_t = 500)]
        frames: u64,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// MCAP write (zstd) and read throughput for image and small-message logs.
    Bag {
        /// 640x480 rgb8 frames in the image log.
        #[arg(long, default_value_t = 300)]
        frames: u64,
        /// Messages in the small-message log.
        #[arg(long, default_value_t = 200_000)]
        small: u64,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Image throughput and latency over DDS between two processes on loopback.
    Dds {
        /// Seconds per case.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// ROS domain of the first case (each case uses its own).
        #[arg(long, default_value_t = 90)]
        domain_id: u16,
        /// Also write the table to this Markdown file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// camera → /plan through depth_node, costmap_node and planner_node over loopback DDS at
    /// camera rate: /plan rate, latency per plan, the planner's stage times.
    Pipeline {
        /// Input sizes WxH (default: 160x120 and 640x480).
        #[arg(long = "size", num_args = 1..)]
        sizes: Vec<String>,
        #[arg(long, default_value_t = 30.0)]
        camera_hz: f64,
        /// Measured seconds per size (after a 4 s warm-up).
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        #[arg(long, default_value = "worlds/eval/indoor_07.yaml")]
        world: PathBuf,
        #[arg(long, default_value = "models/navid_depth")]
        depth_model: String,
        #[arg(long, default_value = "models/navid_default")]
        model: String,
        /// ROS domain of the first case (each case uses its own).
        #[arg(long, default_value_t = 95)]
        domain_id: u16,
        /// Keep the node logs here (default: a temporary folder).
        #[arg(long)]
        logs: Option<PathBuf>,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Print a benchmark table, and write it to `out` when given.
fn emit_table(table: &str, out: Option<&std::path::Path>) -> anyhow::Result<ExitCode> {
    println!("{table}");
    if let Some(out) = out {
        std::fs::write(out, table).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn world(which: WorldCmd) -> anyhow::Result<ExitCode> {
    use navid::world_tools::*;
    match which {
        WorldCmd::Generate { kind, seed, count, out, prefix } => {
            for path in generate_worlds(parse_kind(&kind)?, seed, count, &out, &prefix)? {
                println!("{path}");
            }
        }
        WorldCmd::Draw { world, out, pixels_per_m } => draw_world(&world, &out, pixels_per_m)?,
        WorldCmd::View { world, pose, out, width, height, pitch_deg, seed } => {
            let camera = navid_sim::CameraConfig { width, height, pitch_deg, ..Default::default() };
            render_view(&world, parse_pose(&pose)?, camera, seed, &out)?
        }
        WorldCmd::Episode { bag, world, out } => draw_episode(&bag, &world, &out)?,
        WorldCmd::Inject { world, bag, count, seed, out, picture } => {
            let added = inject(&world, &bag, count, seed, &out, picture.as_deref())?;
            println!("{}: {added} obstacles added along the track", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn dataset(which: DatasetCmd, command: String) -> anyhow::Result<ExitCode> {
    let DatasetCmd::Generate { worlds, episodes, seed, out, image_rate_hz, image_format, depth_every, config, jobs } =
        which;
    let mut episode_config: navid_sim::episode::EpisodeConfig = match &config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            serde_yaml::from_str(&text).with_context(|| format!("{}: not a valid episode config", path.display()))?
        }
        None => Default::default(),
    };
    episode_config.image_rate_hz = image_rate_hz;
    episode_config.depth_every = depth_every;
    episode_config.image_format = match image_format.as_str() {
        "jpeg" => navid_sim::episode::ImageFormat::Jpeg,
        "raw" => navid_sim::episode::ImageFormat::Raw,
        other => anyhow::bail!("--image-format {other}: expected jpeg or raw"),
    };
    let report = navid::dataset::generate(navid::dataset::GenerateArgs {
        worlds: &worlds,
        episodes,
        seed,
        out: &out,
        config: episode_config,
        jobs,
        command,
    })?;
    navid::dataset::print_report(&report);
    Ok(ExitCode::SUCCESS)
}

/// `navid bag recover`'s exit status when it wrote a log but skipped damaged places.
const RECOVER_SKIPPED: u8 = 3;

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("navid: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Cmd::Launch { list_kinds: true, .. } => {
            for k in navid::executables::NODE_KINDS {
                println!("{:<12} package {:<16} executable {}", k.kind, k.package, k.executable);
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Launch { config: Some(path), .. } => {
            let config = navid::launch::load(&path)?;
            let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
            let outcome = runtime.block_on(navid::launch::run(config))?;
            eprintln!("[launch] finished: {outcome}");
            Ok(ExitCode::from(outcome.exit_code()))
        }
        Cmd::Launch { config: None, .. } => anyhow::bail!("navid launch needs a launch config (or --list-kinds)"),
        Cmd::Bag { which } => bag(which),
        Cmd::World { which } => world(which),
        Cmd::Model { which: ModelCmd::Info { model } } => {
            print!("{}", navid::model_tools::info(&model)?);
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Model { which: ModelCmd::Run { model, inputs, out } } => {
            navid::model_tools::run(&model, &inputs, &out)?;
            println!("wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Model {
            which:
                ModelCmd::Eval {
                    model,
                    data,
                    worlds,
                    every,
                    samples,
                    goal_offset,
                    seed,
                    robot_radius,
                    max_episodes,
                    node_spacing,
                    cfg_scale,
                    json,
                },
        } => {
            if !(cfg_scale.is_finite() && (0.0..=navid_model::planner::MAX_CFG_SCALE as f32).contains(&cfg_scale)) {
                anyhow::bail!("--cfg-scale must be from 0 to {}, got {cfg_scale}", navid_model::planner::MAX_CFG_SCALE);
            }
            if !(node_spacing.is_finite() && node_spacing > 0.0) {
                anyhow::bail!("--node-spacing must be a positive number of seconds, got {node_spacing}");
            }
            let opts = navid::model_eval::EvalOptions {
                every,
                samples,
                goal_offset,
                seed,
                robot_radius_m: robot_radius,
                max_episodes,
                node_spacing_s: node_spacing,
                cfg_scale,
            };
            let report = navid::model_eval::evaluate(&model, &data, &worlds, &opts)?;
            print!("{}", navid::model_eval::markdown(&report));
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Costmap { which: CostmapCmd::Score { logs, world, json } } => {
            let progress = indicatif::ProgressBar::new(logs.len() as u64);
            let mut scores = Vec::with_capacity(logs.len());
            for log in &logs {
                scores.push(navid::costmap_score::score_log(log, world.as_deref())?);
                progress.inc(1);
            }
            progress.finish_and_clear();
            print!("{}", navid::costmap_score::table(&scores));
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&scores)?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Costmap {
            which:
                CostmapCmd::Replay {
                    bag,
                    depth_topic,
                    camera_info_topic,
                    world,
                    until,
                    single_frame,
                    carve_stride,
                    params,
                    out,
                    scale,
                    json,
                },
        } => {
            let (mut tsdf, costmap) = match &params {
                Some(path) => navid::costmap_tools::configs_from_params_file(path)?,
                None => Default::default(),
            };
            tsdf.carve_stride = carve_stride.unwrap_or(tsdf.carve_stride);
            let opts = navid::costmap_tools::ReplayOptions {
                depth_topic,
                camera_info_topic,
                tsdf,
                costmap,
                until_s: until,
                single_frame,
            };
            let r = navid::costmap_tools::replay(&bag, &opts)?;
            let geometry = match &world {
                Some(w) => Some(navid_sim::SceneGeometry::new(&navid_sim::World::load(w)?)),
                None => None,
            };
            let pic = navid::costmap_tools::picture(&r, geometry.as_ref(), opts.costmap.obstacle_cost);
            let (w, h) = (pic.width() * scale.max(1), pic.height() * scale.max(1));
            image::imageops::resize(&pic, w, h, image::imageops::FilterType::Nearest)
                .save(&out)
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{} depth frames ({} invalid pixels); integrate p50 {:.2} ms, cost grid p50 {:.2} ms; grid {}x{} at {} m -> {}",
                r.frames,
                r.invalid_pixels,
                navid::bench::quantile(&r.integrate_ms, 0.5),
                navid::bench::quantile(&r.grid_ms, 0.5),
                r.grid.width,
                r.grid.height,
                r.grid.resolution_m,
                out.display()
            );
            if let Some(geo) = &geometry {
                let s = navid::costmap_tools::score(&r, geo);
                println!(
                    "true obstacle cells near observed space: {}, detected within 2 cells: {:.1} %; obstacle cells: {}, in truly free space: {:.1} %",
                    s.true_obstacle_cells,
                    100.0 * s.detected_share,
                    s.obstacle_cells,
                    100.0 * s.false_share
                );
                if let Some(path) = json {
                    std::fs::write(&path, serde_json::to_string_pretty(&s)?)?;
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Dataset { which } => dataset(which, std::env::args().collect::<Vec<_>>().join(" ")),
        Cmd::Bench { which: BenchCmd::Model { model, samples, repeats, no_ftz } } => {
            let r = navid::model_bench::bench_model(&model, samples, repeats, !no_ftz)?;
            println!("{}", serde_json::to_string(&r)?);
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Topomap {
            which: TopomapCmd::Build { bag, from_sim, world, start, goal, seed, dt, out, camera_topic, odom_topic },
        } => {
            let bag = match (bag, from_sim, world, start, goal) {
                (Some(bag), false, ..) => bag,
                (None, true, Some(world), Some(s), Some(g)) => {
                    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
                    let bag = out.join("route.mcap");
                    let e = navid::topomap_tools::record_expert_route(
                        &world,
                        [s[0], s[1], s[2]],
                        [g[0], g[1]],
                        seed,
                        &bag,
                    )?;
                    println!("{}: the expert's route, {:.1} m", bag.display(), e.route_length_m);
                    bag
                }
                _ => anyhow::bail!("give --bag, or --from-sim with --world, --start and --goal"),
            };
            let opts =
                navid::topomap_tools::BuildOptions { camera_topic: &camera_topic, odom_topic: &odom_topic, dt_s: dt };
            let map = navid::topomap_tools::build_from_bag(&bag, &out, &opts)?;
            println!("{}: {} nodes every {dt} s from {}", out.display(), map.nodes.len(), bag.display());
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Demo { world, start, goal, obstacles, seed, dt, out } => {
            let opts = navid::demo::DemoOptions {
                world,
                start: [start[0], start[1], start[2]],
                goal: [goal[0], goal[1]],
                obstacles,
                seed,
                dt_s: dt,
                out: out.clone(),
            };
            let started = std::time::Instant::now();
            let r = navid::demo::run(&opts)?;
            println!(
                "\nroute: {:.1} m, {} topological nodes, {} obstacles added (not in the map)",
                r.route_length_m, r.nodes, r.obstacles
            );
            println!(
                "\nimage goal ({}):\n{}",
                out.join("demo_image_goal.mcap").display(),
                navid::run_report::text(&r.image_goal)
            );
            println!(
                "point goal ({}):\n{}",
                out.join("demo_point_goal.mcap").display(),
                navid::run_report::text(&r.point_goal)
            );
            println!(
                "pictures: {}, {}, {}; {:.0} s in all",
                out.join("demo_world.png").display(),
                out.join("demo_image_goal.png").display(),
                out.join("demo_point_goal.png").display(),
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Eval(args) => {
            let opts = navid::eval::EvalOptions::from(args);
            let started = std::time::Instant::now();
            let results = navid::eval::run(&opts)?;
            print!("{}", navid::eval::table(&results, &opts.methods));
            println!(
                "\n{} runs; {} in {}: results.md, trials.csv, trials.json, success_collisions.svg, trajectories/ ({:.0} s this time)",
                results.len(),
                if results.is_empty() { "nothing" } else { "written" },
                opts.out.display(),
                started.elapsed().as_secs_f64()
            );
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Compare { bags, out, every, max_frames } => {
            let runs: Vec<navid::compare::Run> =
                bags.iter().map(|b| navid::compare::load_run(b)).collect::<anyhow::Result<_>>()?;
            for r in &runs {
                if r.damaged > 0 {
                    eprintln!("navid compare: {}: {} damaged messages skipped", r.name, r.damaged);
                }
            }
            let opts = navid::compare::CompareOptions { out, every, max_frames };
            let result = navid::compare::compare(&runs, &opts)?;
            println!(
                "{} frames in {}; step through them in {}; whole runs in {}",
                result.frames.len(),
                opts.out.join("frames").display(),
                result.html.display(),
                result.summary.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Report { bag, goal, radius, topomap, json } => {
            let goal = goal.map(|g| [g[0], g[1]]);
            let mut r = navid::run_report::report(&bag, goal, radius)?;
            if let Some(dir) = topomap {
                r.localisation = Some(navid::localisation_score::score(&bag, &dir)?);
            }
            print!("{}", navid::run_report::text(&r));
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&r)?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Bench { which: BenchCmd::All { out, quick, backend, domain_id } } => {
            let base = if quick { navid::bench_report::ReportOptions::quick() } else { Default::default() };
            let opts = navid::bench_report::ReportOptions {
                depth_backend: backend.parse().map_err(anyhow::Error::msg)?,
                domain_id,
                ..base
            };
            let measured = navid::bench_report::measure(&opts)?;
            let header = navid::bench_report::ReportHeader {
                machine: navid::bench::machine_description(),
                command: format!(
                    "navid bench all{} --backend {backend} --domain-id {domain_id}",
                    if quick { " --quick" } else { "" }
                ),
                version: navid::bench_report::version_string(std::path::Path::new(".")),
            };
            emit_table(&navid::bench_report::markdown(&measured, &header), out.as_deref())
        }
        Cmd::Bench { which: BenchCmd::Planner { model, samples, repeats, mode, unguided, out } } => {
            let (table, _) = navid::planner_bench::report(&model, samples, repeats, &mode, unguided)?;
            emit_table(&format!("{}\n\n{table}", navid::bench::machine_description()), out.as_deref())
        }
        Cmd::Bench {
            which: BenchCmd::Perception { models, backend, threads, augmentation, repeats, depth_only, out },
        } => {
            let augmentation = navid_depth::Augmentation {
                mode: augmentation.parse().map_err(anyhow::Error::msg)?,
                ..Default::default()
            };
            let runtime = navid_depth::RuntimeOptions {
                backend: backend.parse().map_err(anyhow::Error::msg)?,
                threads,
                ..Default::default()
            };
            let models = if models.is_empty() { vec![PathBuf::from("models/navid_depth")] } else { models };
            let (tables, _) = navid::perception_bench::report(
                &models,
                &runtime,
                augmentation,
                &[(160, 120), (640, 480)],
                repeats,
                depth_only,
            )?;
            emit_table(&format!("{}\n\n{tables}", navid::bench::machine_description()), out.as_deref())
        }
        Cmd::Bench { which: BenchCmd::Sim { worlds, frames, out } } => {
            let worlds = if worlds.is_empty() { vec![PathBuf::from("worlds/eval")] } else { worlds };
            let files = navid::dataset::world_files(&worlds)?;
            let worlds: Vec<navid_sim::World> = files.iter().map(navid_sim::World::load).collect::<Result<_, _>>()?;
            let rows = navid::bench::sim_benchmark(&worlds, &[(160, 120), (640, 480)], frames)?;
            let command = format!("navid bench sim --frames {frames}");
            let table = navid::bench::sim_table(&rows, &navid::bench::machine_description(), &command);
            emit_table(&table, out.as_deref())
        }
        Cmd::Bench { which: BenchCmd::Bag { frames, small, out } } => {
            let scratch = tempfile::tempdir().context("creating a scratch folder")?;
            let rows = navid::bench::bag_benchmark(scratch.path(), frames, small)?;
            let command = navid::bench::bag_command(frames, small);
            let table = navid::bench::bag_table(&rows, &navid::bench::machine_description(), &command);
            emit_table(&table, out.as_deref())
        }
        Cmd::Bench { which: BenchCmd::Dds { seconds, domain_id, out } } => {
            let scratch = tempfile::tempdir().context("creating a scratch folder")?;
            let results = navid::bench::dds_benchmark(seconds, domain_id, scratch.path())?;
            let command = navid::bench::dds_command(seconds);
            let table = navid::bench::dds_table(&results, &navid::bench::machine_description(), &command);
            emit_table(&table, out.as_deref())
        }
        Cmd::Bench {
            which: BenchCmd::Pipeline { sizes, camera_hz, seconds, world, depth_model, model, domain_id, logs, out },
        } => {
            let sizes = if sizes.is_empty() { vec!["160x120".into(), "640x480".into()] } else { sizes };
            let scratch = tempfile::tempdir().context("creating a scratch folder")?;
            let logs = logs.unwrap_or_else(|| scratch.path().to_path_buf());
            std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
            let case = navid::pipeline_bench::PipelineCase {
                world,
                sizes: sizes.iter().map(|s| navid::pipeline_bench::parse_size(s)).collect::<anyhow::Result<_>>()?,
                camera_hz,
                seconds,
                warmup_s: 4.0,
                depth_model,
                policy_model: model,
            };
            let results = navid::pipeline_bench::run(&case, domain_id, &logs)?;
            let command = navid::pipeline_bench::command(&case);
            let table = navid::pipeline_bench::table(&results, &navid::bench::machine_description(), &command);
            emit_table(&table, out.as_deref())
        }
    }
}

/// Exit code of a reading tool: 0 when the log was intact, 1 when anything was skipped.
fn intact(damage: &[navid_bag::Damage], file: &std::path::Path) -> ExitCode {
    for d in damage {
        eprintln!("navid bag: {}: {d}", file.display());
    }
    if damage.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn bag(cmd: BagCmd) -> anyhow::Result<ExitCode> {
    use navid::bag_tools::{self, CatFormat, Selection};
    use navid_bag::{Bag, WriterOptions};
    match cmd {
        BagCmd::Info { file } => {
            let bag = Bag::open(&file)?;
            let info = navid_bag::info::BagInfo::of(&bag);
            print!("{}", info.render(&file.display().to_string()));
            Ok(if info.report.damage.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        BagCmd::Cat { file, topics, yaml, full } => {
            let bag = Bag::open(&file)?;
            let format = if yaml { CatFormat::Yaml } else { CatFormat::JsonLines };
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::new(stdout.lock());
            let report = match bag_tools::cat(&bag, &topics, format, full, &mut out) {
                Ok(r) => r,
                // A closed pipe (`| head`) is the reader's choice, not an error.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(ExitCode::SUCCESS),
                Err(e) => return Err(e.into()),
            };
            drop(out);
            Ok(intact(&report.damage, &file))
        }
        BagCmd::Cut { input, output, from, to, topics, compression } => {
            let options = WriterOptions { compression: compression.parse()?, ..WriterOptions::default() };
            let outcome =
                bag_tools::copy(&Bag::open(&input)?, &output, &Selection { from_s: from, to_s: to, topics }, &options)?;
            eprintln!("navid bag cut: wrote {} messages to {}", outcome.written, output.display());
            Ok(intact(&outcome.input.damage, &input))
        }
        BagCmd::Verify { file } => {
            let report = navid_bag::verify::verify(&Bag::open(&file)?);
            for check in &report.passed {
                println!("ok      {check}");
            }
            for problem in &report.problems {
                println!("DAMAGED {problem}");
            }
            println!(
                "{}: {} readable messages, {}",
                file.display(),
                report.messages,
                if report.is_ok() { "intact" } else { "damaged" }
            );
            Ok(if report.is_ok() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        BagCmd::Recover { input, output, compression } => {
            let options = WriterOptions { compression: compression.parse()?, ..WriterOptions::default() };
            let outcome = bag_tools::copy(&Bag::open(&input)?, &output, &Selection::default(), &options)?;
            for d in &outcome.input.damage {
                eprintln!("navid bag recover: {}: {d}", input.display());
            }
            eprintln!(
                "navid bag recover: {} intact messages written to {} ({} damaged places skipped)",
                outcome.written,
                output.display(),
                outcome.input.damage.len()
            );
            // Scripts tell the cases apart: 0 copied whole, RECOVER_SKIPPED written with damage
            // skipped, 1 nothing recovered.
            if outcome.written == 0 {
                anyhow::bail!("{}: no intact message to recover", input.display());
            }
            Ok(if outcome.input.damage.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(RECOVER_SKIPPED) })
        }
    }
}
