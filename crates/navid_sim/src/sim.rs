//! The simulator proper: one robot in one world with one episode's appearance, advanced in
//! fixed physics steps. Time is the step count; nothing reads the wall clock.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::appearance::{Appearance, Randomisation};
use crate::camera::CameraConfig;
use crate::pose::Pose2;
use crate::render::{Frame, Renderer};
use crate::robot::{Robot, RobotConfig};
use crate::scene::{Scene, SceneGeometry};

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub camera: CameraConfig,
    pub robot: RobotConfig,
    /// Per-episode appearance randomisation; `None` renders the world's nominal look.
    pub randomisation: Option<Randomisation>,
}

impl SimConfig {
    pub fn validate(&self) -> Result<(), String> {
        self.camera.validate().map_err(|e| format!("camera: {e}"))?;
        self.robot.validate().map_err(|e| format!("robot: {e}"))
    }
}

pub struct Simulator {
    geometry: Arc<SceneGeometry>,
    appearance: Appearance,
    renderer: Renderer,
    pub robot: Robot,
    seed: u64,
    steps: u64,
    /// Stamp of step 0, so logs do not start at the ROS "unset" time 0.
    pub epoch_ns: i64,
}

impl Simulator {
    pub fn new(geometry: Arc<SceneGeometry>, config: &SimConfig, start: Pose2, seed: u64) -> Result<Simulator, String> {
        config.validate()?;
        let appearance = match &config.randomisation {
            Some(r) => Appearance::randomised(&geometry, r, seed),
            None => Appearance::nominal(&geometry),
        };
        let robot = Robot::new(config.robot, start, seed);
        if robot.collides_at(&geometry, start) {
            return Err(format!("start pose ({:.2}, {:.2}) overlaps an obstacle", start.x, start.y));
        }
        Ok(Simulator {
            renderer: Renderer::new(config.camera)?,
            geometry,
            appearance,
            robot,
            seed,
            steps: 0,
            epoch_ns: 1_000_000_000,
        })
    }

    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    pub fn step_s(&self) -> f64 {
        self.robot.config.step_s
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sim time of the current state, in nanoseconds.
    pub fn time_ns(&self) -> i64 {
        self.epoch_ns + (self.steps as f64 * self.robot.config.step_s * 1e9).round() as i64
    }

    pub fn stamp(&self) -> navid_msgs::builtin_interfaces::Time {
        navid_msgs::builtin_interfaces::Time::from_nanos(self.time_ns())
    }

    /// One physics step under the command (v, w).
    pub fn step(&mut self, v: f64, w: f64) {
        self.robot.step(&self.geometry, v, w);
        self.steps += 1;
    }

    /// Advance `n` physics steps.
    pub fn advance(&mut self, n: u64, v: f64, w: f64) {
        for _ in 0..n {
            self.step(v, w);
        }
    }

    /// The camera view now; noise and exposure depend on the seed and the step only.
    pub fn render(&mut self) -> Frame {
        let scene = Scene::borrowed(&self.geometry, &self.appearance);
        let frame_seed = self.seed.rotate_left(17) ^ self.steps;
        self.renderer.render(&scene, self.robot.pose, frame_seed)
    }
}
