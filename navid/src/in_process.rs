//! A closed-loop launch config run in one process, in lockstep: the nodes' own cores (sim,
//! depth, costmap, [topomap], planner, controller) called with the messages sim_node's
//! lockstep mode makes flow over DDS, in the order they arrive there, and the recorder's log
//! written directly. The parameters come from the same launch config through the same loader
//! as the node processes', so a run differs from `navid launch` of that config only in having
//! no transport: no process start, no discovery, no waiting on sockets (`navid eval --stack
//! in_process`, `tests/eval.rs` checks that both give the same run).
//!
//! What a lockstep DDS run does, per control period of sim_node: publish /odom, /tf,
//! /sim/pose, /sim/collisions and, on a camera period, camera_info and the image; wait for the
//! /cmd_vel stamped with that frame (a frame that gets no plan gets none: sim_node's lockstep
//! timeout then advances with a stop, which is what happens here at once); advance.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use navid_bag::{BagWriter, OfferedQos, WriterOptions};
use navid_controller_node::{command_diagnostics, twist_stamped_msg, ControllerCore, ControllerParams};
use navid_costmap_node::{CostmapCore, CostmapOutput, CostmapParams, DepthSource, FrameError};
use navid_depth_node::{DepthCore, DepthParams};
use navid_msgs::diagnostic_msgs::DiagnosticArray;
use navid_msgs::sensor_msgs::Image;
use navid_msgs::std_msgs::{Bool, Header, UInt32};
use navid_msgs::RosMessage;
use navid_planner_node::{FrameResult, PlannerCore, PlannerParams};
use navid_record::RecordParams;
use navid_ros::{NodeParameters, ReceivedImage};
use navid_sim_node::{Mode, SimCore, SimParams};
use navid_topomap_node::{TopomapCore, TopomapParams};

use crate::launch::{LaunchConfig, LaunchNode};

/// The controller's fully qualified name in the launch configs `navid` writes (its statuses say
/// it, as the node process's do).
const CONTROLLER_NAME: &str = "/controller";

/// What the run did.
#[derive(Debug, Clone, PartialEq)]
pub struct InProcessSummary {
    pub frames: u64,
    /// Frames answered with a command (a plan or a stop at the goal).
    pub answered: u64,
    /// Frames that got no command (sim_node's lockstep timeout: a stop).
    pub unanswered: u64,
    pub messages: u64,
    /// Wall seconds spent per part of the loop (reporting only, never a decision).
    pub seconds: StageSeconds,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageSeconds {
    pub sim: f64,
    pub depth: f64,
    pub costmap: f64,
    pub topomap: f64,
    pub planner: f64,
    pub log: f64,
}

/// Adds the wall time of `f` to `slot`.
fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = std::time::Instant::now();
    let out = f();
    *slot += t.elapsed().as_secs_f64();
    out
}

/// The recorder's log: channels made on first use, only for the topics the record node takes.
struct Log {
    writer: BagWriter,
    params: RecordParams,
    channels: HashMap<String, Option<u16>>,
    seconds: f64,
}

impl Log {
    fn create(params: RecordParams) -> Result<Log> {
        let path = Path::new(&params.output);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let options = WriterOptions {
            compression: params.compression.parse()?,
            chunk_size: params.chunk_size_kib.max(1) as u64 * 1024,
        };
        let writer = BagWriter::create(path, &options).with_context(|| format!("creating {}", path.display()))?;
        Ok(Log { writer, params, channels: HashMap::new(), seconds: 0.0 })
    }

    /// Record `msg` on `topic` at sim time `stamp_ns` (log and publish time alike: the log of a
    /// replayed run is the same file every time).
    fn write<T: RosMessage>(&mut self, topic: &str, stamp_ns: i64, latched: bool, msg: &T) -> Result<()> {
        let started = std::time::Instant::now();
        let channel = match self.channels.get(topic) {
            Some(c) => *c,
            None => {
                let accepted = self.params.accepts(topic, &T::ros_name());
                let qos = if latched { OfferedQos::latched() } else { OfferedQos::default() };
                let c = if accepted { Some(self.writer.add_channel_for::<T>(topic, &[qos])?) } else { None };
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        if let Some(c) = channel {
            let t = stamp_ns.max(0) as u64;
            self.writer.write(c, t, t, msg)?;
        }
        self.seconds += started.elapsed().as_secs_f64();
        Ok(())
    }
}

/// One node's parameters from its launch entry, loaded as the node process would load them.
fn params_of<P: NodeParameters>(node: &LaunchNode) -> Result<P> {
    let fqn = format!(
        "{}/{}",
        node.namespace.as_deref().unwrap_or("").trim_end_matches('/'),
        node.name.as_deref().unwrap_or(node.kind.kind)
    );
    let files: Vec<_> = node.params_file.iter().cloned().collect();
    let loaded =
        navid_ros::params::load::<P>(&fqn, &files, &node.params).map_err(|e| anyhow!("{}: {e}", node.label))?;
    Ok(loaded.values)
}

fn received(image: &Image) -> Result<ReceivedImage> {
    let pixels = image.to_pixel_buffer().map_err(|e| anyhow!("image at {:?}: {e}", image.header.stamp))?;
    Ok(ReceivedImage { header: image.header.clone(), pixels })
}

/// The nodes of a closed loop, as cores.
struct Stack {
    sim: SimCore,
    /// None with ground-truth depth (its output would go unused).
    depth: Option<DepthCore>,
    costmap: CostmapCore,
    topomap: Option<TopomapCore>,
    planner: PlannerCore,
    controller: ControllerCore,
    controller_params: ControllerParams,
    log: Log,
    seconds: StageSeconds,
}

impl Stack {
    fn from_launch(config: &LaunchConfig) -> Result<Stack> {
        let mut by_kind: HashMap<&str, &LaunchNode> = HashMap::new();
        for node in &config.nodes {
            if !node.remaps.is_empty() || !node.args.is_empty() {
                bail!("{}: remaps and extra arguments are not supported in one process", node.label);
            }
            if by_kind.insert(node.kind.kind, node).is_some() {
                bail!("two '{}' nodes: one process runs one of each", node.kind.kind);
            }
        }
        let node =
            |kind: &str| by_kind.get(kind).copied().ok_or_else(|| anyhow!("the launch config has no {kind} node"));
        let known = ["sim", "depth", "costmap", "topomap", "planner", "controller", "record"];
        if let Some(other) = config.nodes.iter().find(|n| !known.contains(&n.kind.kind)) {
            bail!("{}: a '{}' node cannot run in one process", other.label, other.kind.kind);
        }
        let sim_params: SimParams = params_of(node("sim")?)?;
        if sim_params.mode != Mode::Lockstep || sim_params.autopilot || !sim_params.lockstep_on_frames {
            bail!("one process runs sim in lockstep on frames, without the autopilot");
        }
        let costmap_params: CostmapParams = params_of(node("costmap")?)?;
        let depth = if costmap_params.depth_source == DepthSource::GroundTruth {
            None
        } else {
            let p: DepthParams = params_of(node("depth")?)?;
            Some(DepthCore::new(p.clone()).with_context(|| format!("loading the depth model '{}'", p.model))?)
        };
        let topomap = match by_kind.get("topomap") {
            Some(n) => {
                let p: TopomapParams = params_of(n)?;
                Some(
                    TopomapCore::new(p.clone())
                        .with_context(|| format!("loading the topological map '{}'", p.topomap))?,
                )
            }
            None => None,
        };
        let planner_params: PlannerParams = params_of(node("planner")?)?;
        let controller_params: ControllerParams = params_of(node("controller")?)?;
        if !controller_params.answer_plans {
            bail!("one process needs the controller to answer plans (answer_plans: true)");
        }
        Ok(Stack {
            sim: SimCore::new(&sim_params).map_err(|e| anyhow!("{}: {e}", sim_params.world))?,
            depth,
            costmap: CostmapCore::new(costmap_params).map_err(|e| anyhow!("costmap configuration: {e}"))?,
            topomap,
            planner: PlannerCore::new(planner_params.clone())
                .with_context(|| format!("starting the planner with '{}'", planner_params.model))?,
            controller: ControllerCore::new(controller_params.clone())
                .map_err(|e| anyhow!("controller configuration: {e}"))?,
            controller_params,
            log: Log::create(params_of(node("record")?)?)?,
            seconds: StageSeconds::default(),
        })
    }

    /// A new map goes to the log, the planner and the controller; the planner may plan on it.
    fn on_costmap(&mut self, result: Result<CostmapOutput, FrameError>, plans: &mut Vec<FrameResult>) -> Result<()> {
        let map = match result {
            Ok(m) => m,
            // A frame waiting for odometry, or one the costmap rejects, publishes nothing.
            Err(_) => return Ok(()),
        };
        let t = map.cost_grid.header.stamp.to_nanos();
        self.log.write("/costmap", t, true, &map.occupancy_grid)?;
        self.log.write("/costmap/grid", t, true, &map.cost_grid)?;
        let _ = self.controller.on_grid(&map.cost_grid);
        let planner = &mut self.planner;
        if let Ok(released) = timed(&mut self.seconds.planner, || planner.on_grid(&map.cost_grid)) {
            plans.extend(released);
        }
        Ok(())
    }

    /// The planner's results go to the log and the controller; returns the command answering
    /// the frame stamped `now_ns`, if one does.
    fn on_plans(&mut self, results: Vec<FrameResult>, now_ns: i64) -> Result<Option<(f64, f64)>> {
        let mut answer = None;
        for result in results {
            let path = match result {
                FrameResult::Plan(p) => {
                    let t = p.path.header.stamp.to_nanos();
                    self.log.write("/plan", t, false, &p.path)?;
                    self.log.write("/plan/candidates", t, false, &p.candidates)?;
                    if let Some(g) = &p.grid_path {
                        self.log.write("/plan/grid_path", t, false, g)?;
                    }
                    let header = Header::new(p.path.header.stamp, "");
                    self.log.write(
                        "/plan/diagnostics",
                        t,
                        false,
                        &DiagnosticArray { header, status: vec![p.cycle] },
                    )?;
                    p.path
                }
                FrameResult::GoalReached { first, stop_plan } => {
                    let t = stop_plan.header.stamp.to_nanos();
                    if first {
                        self.log.write("/goal_reached", t, true, &Bool { data: true })?;
                        self.sim.goal_declared();
                    }
                    self.log.write("/plan", t, false, &stop_plan)?;
                    stop_plan
                }
                FrameResult::Skipped { stamp_ns, why } => {
                    let header = Header::new(navid_msgs::builtin_interfaces::Time::from_nanos(stamp_ns), "");
                    let level = navid_msgs::diagnostic_msgs::DiagnosticStatus::WARN;
                    let status = navid_planner_node::messages::frame_status(level, format!("no plan: {why}"), &header);
                    self.log.write(
                        "/plan/diagnostics",
                        stamp_ns,
                        false,
                        &DiagnosticArray { header, status: vec![status] },
                    )?;
                    continue;
                }
            };
            if self.controller.on_plan(&path).is_err() {
                continue;
            }
            let stamp = path.header.stamp;
            let cmd = self.controller.answer(stamp);
            let msg = twist_stamped_msg(&cmd, stamp, &self.controller_params.base_frame);
            let status = command_diagnostics(&cmd, stamp, CONTROLLER_NAME);
            self.log.write("/controller/diagnostics", stamp.to_nanos(), false, &status)?;
            self.log.write("/cmd_vel", stamp.to_nanos(), false, &msg)?;
            if stamp.to_nanos() == now_ns {
                answer = Some((msg.twist.linear.x, msg.twist.angular.z));
            }
        }
        Ok(answer)
    }

    /// A depth frame and its calibration into the cost map, as costmap_node receives them
    /// (a frame held for the calibration is fused first).
    fn fuse(
        &mut self,
        info: navid_msgs::sensor_msgs::CameraInfo,
        depth: &Image,
        plans: &mut Vec<FrameResult>,
    ) -> Result<()> {
        let costmap = &mut self.costmap;
        let (held, fused) =
            timed(&mut self.seconds.costmap, || (costmap.on_camera_info(info), costmap.on_depth(depth)));
        if let Some(h) = held {
            self.on_costmap(h, plans)?;
        }
        self.on_costmap(fused, plans)
    }

    /// The frames topomap localised (an image or a pose can release several): their topics to
    /// the log and to the planner; a frame it cannot localise publishes nothing.
    fn on_localised(
        &mut self,
        localised: Vec<Result<navid_topomap_node::TopomapOutput, navid_topomap_node::Skip>>,
        plans: &mut Vec<FrameResult>,
    ) -> Result<()> {
        for out in localised.into_iter().flatten() {
            let t = out.stamp_ns;
            if let Some(turn) = &out.turn_goal {
                self.log.write("/topomap/turn_goal", t, false, turn)?;
                let planner = &mut self.planner;
                // The same process's topomap core made it: a refusal is a bug, not bad input.
                let released = timed(&mut self.seconds.planner, || planner.on_turn_goal(turn))
                    .map_err(|e| anyhow!("planner refused topomap/turn_goal: {e}"))?;
                plans.extend(released);
            }
            if let Some(path) = &out.subgoal_path {
                self.log.write("/topomap/subgoal_path", t, false, path)?;
                let planner = &mut self.planner;
                let released = timed(&mut self.seconds.planner, || planner.on_subgoal_path(path))
                    .map_err(|e| anyhow!("planner refused topomap/subgoal_path: {e}"))?;
                plans.extend(released);
            }
            if let Some(subgoal) = &out.subgoal_image {
                self.log.write("/topomap/subgoal_image", t, true, subgoal)?;
                let subgoal = received(subgoal)?;
                let planner = &mut self.planner;
                if let Ok(released) = timed(&mut self.seconds.planner, || planner.on_goal_image(&subgoal)) {
                    plans.extend(released);
                }
            }
            self.log.write("/topomap/closest_node", t, false, &UInt32 { data: out.localisation.closest as u32 })?;
            if out.goal_just_reached {
                self.log.write("/goal_reached", t, true, &Bool { data: true })?;
                self.controller.on_goal_reached(true);
                self.sim.goal_declared();
            }
        }
        Ok(())
    }

    /// One camera frame through depth → costmap, topomap and planner → controller.
    fn on_frame(
        &mut self,
        image: &Image,
        info: &navid_msgs::sensor_msgs::CameraInfo,
        gt_depth: Option<&Image>,
    ) -> Result<Option<(f64, f64)>> {
        let now_ns = image.header.stamp.to_nanos();
        let mut plans = Vec::new();
        let rgb = received(image)?;
        match &mut self.depth {
            Some(depth) => {
                let frames = timed(&mut self.seconds.depth, || {
                    let held = depth.on_camera_info(info.clone());
                    held.into_iter().chain([depth.on_image(rgb.clone())]).collect::<Vec<_>>()
                });
                for frame in frames {
                    // A frame the depth node cannot use publishes nothing (it says so on /diagnostics).
                    let Ok(Some(frame)) = frame else { continue };
                    let t = frame.depth.header.stamp.to_nanos();
                    self.log.write("/depth/image", t, false, &frame.depth)?;
                    self.log.write("/depth/camera_info", t, false, &frame.camera_info)?;
                    self.fuse(frame.camera_info, &frame.depth, &mut plans)?;
                }
            }
            None => {
                let depth = gt_depth.ok_or_else(|| anyhow!("ground-truth depth needs sim's publish_depth: true"))?;
                self.fuse(info.clone(), depth, &mut plans)?;
            }
        }
        if let Some(topomap) = &mut self.topomap {
            let localised = timed(&mut self.seconds.topomap, || topomap.on_image(&rgb));
            self.on_localised(localised, &mut plans)?;
        }
        let planner = &mut self.planner;
        plans.extend(timed(&mut self.seconds.planner, || planner.on_image(&rgb)));
        self.on_plans(plans, now_ns)
    }

    fn run(mut self) -> Result<InProcessSummary> {
        let tf_static = self.sim.static_transforms();
        let t0 = self.sim.time_ns();
        self.log.write("/tf_static", t0, true, &tf_static)?;
        self.log.write("/sim/world", t0, true, &self.sim.world_markers())?;
        if let Some(depth) = &mut self.depth {
            depth.on_tf(&tf_static);
        }
        self.costmap.on_tf_static(&tf_static);
        self.planner.on_tf_static(&tf_static);
        let mut summary =
            InProcessSummary { frames: 0, answered: 0, unanswered: 0, messages: 0, seconds: StageSeconds::default() };
        loop {
            if self.sim.finished().is_some() {
                break;
            }
            let sim = &mut self.sim;
            let out = timed(&mut self.seconds.sim, || sim.outputs());
            let t = self.sim.time_ns();
            self.log.write("/odom", t, false, &out.odom)?;
            self.log.write("/tf", t, false, &out.tf)?;
            self.log.write("/sim/pose", t, false, &out.pose)?;
            self.log.write("/sim/collisions", t, true, &out.collisions)?;
            let mut plans = Vec::new();
            if let Some(topomap) = &mut self.topomap {
                let mut localised = topomap.on_true_pose(&out.pose);
                localised.extend(topomap.on_odom(&out.odom));
                self.on_localised(localised, &mut plans)?;
            }
            for r in self.costmap.on_odom(&out.odom).into_iter().chain(self.costmap.on_tf(&out.tf)) {
                self.on_costmap(r, &mut plans)?;
            }
            if let Some(contact) = &out.bumper {
                self.log.write("/bumper", t, false, contact)?;
                self.costmap.on_bumper(contact);
            }
            plans.extend(self.planner.on_odom(&out.odom));
            self.controller.on_odom(&out.odom);
            let mut answer = self.on_plans(plans, t)?;
            if let Some((image, info, depth)) = &out.camera {
                summary.frames += 1;
                self.log.write("/camera/camera_info", t, false, info)?;
                self.log.write("/camera/image_raw", t, false, image)?;
                if let Some(d) = depth {
                    self.log.write("/sim/depth", t, false, d)?;
                }
                answer = answer.or(self.on_frame(image, info, depth.as_ref())?);
                match answer {
                    Some((v, w)) => {
                        summary.answered += 1;
                        self.sim.command(v, w);
                    }
                    None => {
                        summary.unanswered += 1;
                        self.sim.command(0.0, 0.0);
                    }
                }
            }
            let sim = &mut self.sim;
            timed(&mut self.seconds.sim, || sim.advance(false));
        }
        summary.messages = self.log.writer.message_count();
        let started = std::time::Instant::now();
        self.log.writer.finish().context("finishing the log")?;
        self.seconds.log = self.log.seconds + started.elapsed().as_secs_f64();
        summary.seconds = self.seconds;
        Ok(summary)
    }
}

/// Run a closed-loop launch config (sim in lockstep, depth, costmap, [topomap], planner,
/// controller, record) to its `duration_s` in this process.
pub fn run(config: &LaunchConfig) -> Result<InProcessSummary> {
    Stack::from_launch(config)?.run()
}
