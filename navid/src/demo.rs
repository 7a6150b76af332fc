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

/// The launch config of one closed-loop run (YAML text).
fn launch_yaml(world: &Path, start: [f64; 3], duration_s: f64, planner: &str, extra_nodes: &str, out: &Path) -> String {
    format!(
        r#"# Written by `navid demo`; rerun with `navid launch {launch}`.
env:
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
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
      duration_s: {duration_s:.1}
  - kind: depth
    name: depth
    params: {{model: models/navid_depth, image_qos: reliable, drop_frames: false}}
  - kind: costmap
    name: costmap
    params: {{depth_qos: reliable, drop_frames: false, pose_tolerance_s: 0.0}}
{extra_nodes}  - kind: planner
    name: planner
    params: {{{planner}, grid_sync: exact, image_qos: reliable, drop_frames: false, publish_unguided: true}}
  - kind: controller
    name: controller
    params: {{answer_plans: true, cmd_vel_type: twist_stamped}}
  - kind: record
    name: recorder
    params:
      output: {bag}
      topics: [/camera/image_raw, /camera/camera_info, /odom, /tf, /tf_static, /sim/pose, /sim/collisions,
               /sim/world, /depth/image, /costmap, /costmap/grid, /topomap/closest_node, /plan, /plan/candidates,
               /plan/diagnostics, /cmd_vel, /goal_reached, /diagnostics]
"#,
        launch = out.with_extension("launch.yaml").display(),
        world = world.display(),
        sx = start[0],
        sy = start[1],
        syaw = start[2],
        bag = out.display(),
    )
}

fn closed_loop(yaml: &str, bag: &Path) -> Result<()> {
    let launch_path = bag.with_extension("launch.yaml");
    std::fs::write(&launch_path, yaml).with_context(|| format!("writing {}", launch_path.display()))?;
    let _ = std::fs::remove_file(bag);
    let config = crate::launch::load(&launch_path)?;
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let outcome = runtime.block_on(crate::launch::run(config))?;
    if outcome.exit_code() != 0 {
        anyhow::bail!("{}: the launch failed ({outcome:?})", launch_path.display());
    }
    Ok(())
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
    let duration_s = (episode.route_length_m / 0.25 + 20.0).min(240.0);
    let image_bag = opts.out.join("demo_image_goal.mcap");
    let topomap_node = format!(
        "  - kind: topomap\n    name: topomap\n    params: {{topomap: {}, image_qos: reliable, drop_frames: false, publish_every_frame: true}}\n",
        topomap_dir.display()
    );
    eprintln!("[demo] image goal through the topological map ...");
    closed_loop(
        &launch_yaml(
            &world_with_obstacles,
            opts.start,
            duration_s,
            "mode: image_goal, goal_image_sync: exact",
            &topomap_node,
            &image_bag,
        ),
        &image_bag,
    )?;
    let point_bag = opts.out.join("demo_point_goal.mcap");
    let planner = format!("mode: point_goal, point_goal: [{}, {}], point_goal_frame: map", opts.goal[0], opts.goal[1]);
    eprintln!("[demo] point goal ...");
    closed_loop(&launch_yaml(&world_with_obstacles, opts.start, duration_s, &planner, "", &point_bag), &point_bag)?;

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
