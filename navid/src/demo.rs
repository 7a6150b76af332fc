//! `navid demo`: the paper's task end to end on the simulator, through every node over DDS.
//!
//! 1. The expert drives a route in an evaluation world; its camera frames every `dt` seconds
//!    become a topological map (`navid topomap build`).
//! 2. New obstacles are put on the route (`navid world inject`): they are not in the map.
//! 3. Image goal: sim (lockstep) → depth → costmap → topomap → planner (`image_goal`) →
//!    controller, until the map's last node is reached or time runs out, recorded to MCAP.
//! 4. Point goal: the same world and start, the planner (`point_goal`) driving to the route's end.
//!
//! Each run's launch config is written beside its log, so it can be rerun by hand; each gets a
//! summary (`navid report`) and a picture of its track over the world.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::run_report::{report, RunReport, DEFAULT_GOAL_RADIUS_M};

pub struct DemoOptions {
    pub world: PathBuf,
    pub start: [f64; 3],
    pub goal: [f64; 2],
    pub obstacles: usize,
    pub seed: u64,
    pub dt_s: f64,
    pub out: PathBuf,
}

pub struct DemoResult {
    pub nodes: usize,
    pub obstacles: usize,
    pub route_length_m: f64,
    pub image_goal: RunReport,
    pub point_goal: RunReport,
}

/// One closed-loop run through the node processes: what differs between the demo's runs and
/// `navid eval`'s trials. The `*_params` strings are extra inline YAML map entries.
pub struct ClosedLoop<'a> {
    pub world: &'a Path,
    pub start: [f64; 3],
    pub duration_s: f64,
    /// e.g. "mode: point_goal, point_goal: [1, 2], point_goal_frame: map".
    pub planner_params: String,
    /// Extra sim_node parameters as lines of its block mapping (e.g. "      odom_drift: 0.05\n").
    pub sim_params: String,
    /// e.g. "depth_source: ground_truth"; empty for the defaults.
    pub costmap_params: String,
    /// e.g. "recovery.enabled: false"; empty for the defaults.
    pub controller_params: String,
    /// Whole node entries (YAML list items) added before the planner, e.g. topomap_node.
    pub extra_nodes: String,
    /// The ROS domain (None: the caller's ROS_DOMAIN_ID).
    pub domain_id: Option<u16>,
    /// The log; the launch config is written beside it.
    pub bag: &'a Path,
    /// Write the nodes' output to `<bag>.log` instead of the terminal.
    pub quiet: bool,
    /// End the run once the robot has stayed within `radius` of this goal (map) for
    /// `END_SETTLE_S`, or that long
    /// after the stack declares it reached; `None`: run to `duration_s`.
    pub end_at_goal: Option<([f64; 2], f64)>,
}

/// How long a run goes on after its goal is reached (truly or as declared), so that the final
/// pose is where the robot came to rest.
pub const END_SETTLE_S: f64 = 1.0;

impl<'a> ClosedLoop<'a> {
    /// A run in `world` logged to `bag` with every node's defaults: no extra parameters or
    /// nodes, the start at the origin, no end goal, the caller's ROS domain, output shown;
    /// callers set what differs (`ClosedLoop { duration_s: 30.0, ..ClosedLoop::new(w, b) }`).
    pub fn new(world: &'a Path, bag: &'a Path) -> Self {
        ClosedLoop {
            world,
            start: [0.0; 3],
            duration_s: 0.0,
            planner_params: String::new(),
            sim_params: String::new(),
            costmap_params: String::new(),
            controller_params: String::new(),
            extra_nodes: String::new(),
            domain_id: None,
            bag,
            quiet: false,
            end_at_goal: None,
        }
    }

    /// The launch config (YAML text).
    pub fn launch_yaml(&self) -> String {
        let domain = self.domain_id.map(|d| format!("  ROS_DOMAIN_ID: \"{d}\"\n")).unwrap_or_default();
        let extra = |params: &str| if params.is_empty() { String::new() } else { format!(", {params}") };
        let (costmap, controller) = (extra(&self.costmap_params), extra(&self.controller_params));
        format!(
            r#"# Written by `navid`; rerun with `navid launch {launch}`.
env:
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
{domain}nodes:
  - kind: sim
    name: sim
    required: true
    params:
      world: {world}
      start: [{sx}, {sy}, {syaw}]
      mode: lockstep
      cmd_vel_type: twist_stamped
      control_period_s: 0.05
      camera_rate_hz: 4.0
      lockstep_timeout_s: 2.0
      wait_for_image_subscribers: {image_subscribers}
      duration_s: {duration_s:.1}
{sim_params}{end_goal}  - kind: depth
    name: depth
    params: {{model: models/navid_depth, image_qos: reliable, drop_frames: false}}
  - kind: costmap
    name: costmap
    params: {{depth_qos: reliable, drop_frames: false, pose_tolerance_s: 0.0{costmap}}}
{extra_nodes}  - kind: planner
    name: planner
    params: {{{planner}, grid_sync: exact, image_qos: reliable, drop_frames: false, publish_unguided: true}}
  - kind: controller
    name: controller
    params: {{answer_plans: true, cmd_vel_type: twist_stamped{controller}}}
  - kind: record
    name: recorder
    params:
      output: {bag}
      topics: [/camera/image_raw, /camera/camera_info, /odom, /tf, /tf_static, /sim/pose, /sim/collisions, /bumper,
               /sim/world, /depth/image, /costmap, /costmap/grid, /topomap/closest_node, /topomap/turn_goal, /topomap/subgoal_path, /plan, /plan/candidates,
               /plan/grid_path, /plan/diagnostics, /cmd_vel, /controller/diagnostics, /goal_reached, /diagnostics]
"#,
            launch = self.bag.with_extension("launch.yaml").display(),
            world = self.world.display(),
            sx = self.start[0],
            sy = self.start[1],
            syaw = self.start[2],
            duration_s = self.duration_s,
            sim_params = self.sim_params,
            end_goal = match self.end_at_goal {
                Some((g, radius)) => format!(
                    "      end_goal: [{}, {}]\n      end_goal_radius_m: {radius}\n      end_on_goal_reached: true\n      end_settle_s: {END_SETTLE_S}\n",
                    g[0], g[1]
                ),
                None => String::new(),
            },
            // depth, planner and recorder read the camera, and topomap_node when there is one.
            image_subscribers = 3 + self.extra_nodes.matches("kind: topomap").count(),
            extra_nodes = self.extra_nodes,
            planner = self.planner_params,
            bag = self.bag.display(),
        )
    }

    /// Write the launch config beside the log and run it in this process, lockstep
    /// ([`crate::in_process`]): the same run as [`ClosedLoop::run`] without the transport.
    pub fn run_in_process(&self) -> Result<crate::in_process::InProcessSummary> {
        let config = self.write_launch()?;
        crate::in_process::run(&config)
            .with_context(|| format!("{} in one process", self.bag.with_extension("launch.yaml").display()))
    }

    /// Write the launch config beside the log (removing an old log) and load it back.
    fn write_launch(&self) -> Result<crate::launch::LaunchConfig> {
        let launch_path = self.bag.with_extension("launch.yaml");
        std::fs::write(&launch_path, self.launch_yaml())
            .with_context(|| format!("writing {}", launch_path.display()))?;
        let _ = std::fs::remove_file(self.bag);
        Ok(crate::launch::load(&launch_path)?)
    }

    /// Write the launch config beside the log and run it to the end.
    pub fn run(&self) -> Result<()> {
        let launch_path = self.bag.with_extension("launch.yaml");
        let config = self.write_launch()?;
        let output = if self.quiet {
            let log = self.bag.with_extension("log");
            let file = std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
            crate::launch::Output::File(std::sync::Arc::new(std::sync::Mutex::new(file)))
        } else {
            crate::launch::Output::Terminal
        };
        let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
        let outcome = runtime.block_on(crate::launch::run_with_output(config, output))?;
        if let crate::launch::Outcome::Signal(name) = outcome {
            return Err(Interrupted(name).into());
        }
        if outcome.exit_code() != 0 {
            anyhow::bail!("{}: the launch failed: {outcome}", launch_path.display());
        }
        Ok(())
    }
}

/// The time limit of a closed-loop run: its route at 0.25 m/s plus 20 s, at most 240 s.
pub fn time_limit_s(route_length_m: f64) -> f64 {
    (route_length_m / 0.25 + 20.0).min(240.0)
}

/// A run stopped by Ctrl-C or SIGTERM (callers running many stop on it, not only this run).
#[derive(Debug, thiserror::Error)]
#[error("stopped by {0}")]
pub struct Interrupted(pub &'static str);

/// The topomap_node entry of an image-goal run; `extra_params` (", key: value" pairs) are
/// appended to its parameters.
pub fn topomap_node_entry(topomap_dir: &Path, extra_params: &str) -> String {
    format!(
        "  - kind: topomap\n    name: topomap\n    params: {{topomap: {}, image_qos: reliable, drop_frames: false, publish_every_frame: true{extra_params}}}\n",
        topomap_dir.display()
    )
}

pub fn run(opts: &DemoOptions) -> Result<DemoResult> {
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    // 1. The route, driven by the expert without perturbations, and its topological map.
    let route_bag = opts.out.join("demo_route.mcap");
    eprintln!("[demo] recording the route with the expert ...");
    let episode = crate::topomap_tools::record_expert_route(&opts.world, opts.start, opts.goal, opts.seed, &route_bag)?;
    let topomap_dir = opts.out.join("demo_topomap");
    let build =
        crate::topomap_tools::BuildOptions { camera_topic: "/camera/image_raw", odom_topic: "/odom", dt_s: opts.dt_s };
    let map = crate::topomap_tools::build_from_bag(&route_bag, &topomap_dir, &build)?;
    eprintln!("[demo] topological map: {} nodes over {:.1} m", map.nodes.len(), episode.route_length_m);

    // 2. Obstacles on the route that the map has never seen.
    let world_with_obstacles = opts.out.join("demo_world.yaml");
    let picture = opts.out.join("demo_world.png");
    let added = crate::world_tools::inject(
        &opts.world,
        &route_bag,
        opts.obstacles,
        opts.seed,
        &world_with_obstacles,
        Some(&picture),
    )?;
    eprintln!("[demo] {added} obstacles added on the route ({})", picture.display());

    // 3. and 4. The closed loops; time for the route at half speed plus a margin.
    let duration_s = time_limit_s(episode.route_length_m);
    let image_bag = opts.out.join("demo_image_goal.mcap");
    eprintln!("[demo] image goal through the topological map ...");
    let run = |planner_params: String, extra_nodes: String, bag: &Path| {
        ClosedLoop {
            world: &world_with_obstacles,
            start: opts.start,
            duration_s,
            planner_params,
            sim_params: String::new(),
            costmap_params: String::new(),
            controller_params: String::new(),
            extra_nodes,
            domain_id: None,
            bag,
            quiet: false,
            end_at_goal: Some((opts.goal, DEFAULT_GOAL_RADIUS_M)),
        }
        .run()
    };
    run("mode: image_goal, goal_image_sync: exact".into(), topomap_node_entry(&topomap_dir, ""), &image_bag)?;
    let point_bag = opts.out.join("demo_point_goal.mcap");
    let planner = format!("mode: point_goal, point_goal: [{}, {}], point_goal_frame: map", opts.goal[0], opts.goal[1]);
    eprintln!("[demo] point goal ...");
    run(planner, String::new(), &point_bag)?;

    for bag in [&image_bag, &point_bag] {
        crate::world_tools::draw_episode(bag, &world_with_obstacles, &bag.with_extension("png"))?;
    }
    Ok(DemoResult {
        nodes: map.nodes.len(),
        obstacles: added,
        route_length_m: episode.route_length_m,
        image_goal: report(&image_bag, Some(opts.goal), DEFAULT_GOAL_RADIUS_M)?,
        point_goal: report(&point_bag, Some(opts.goal), DEFAULT_GOAL_RADIUS_M)?,
    })
}
