//! navid's simulator: worlds described in YAML, rendered by a ray caster into RGB and
//! ground-truth depth images, a unicycle robot with parry2d collisions, seeded domain
//! randomisation, procedural indoor and outdoor world generators, obstacle injection, a top-down
//! PNG renderer and an expert that produces demonstrations for training.
//!
//! Everything here is a pure function of its inputs and seeds: the same world, seed and commands
//! give byte-identical images.

pub mod appearance;
pub mod camera;
pub mod episode;
pub mod expert;
pub mod generate;
pub mod inject;
pub mod material;
pub mod messages;
pub mod planner;
pub mod pose;
pub mod render;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod topdown;
pub mod views;
pub mod world;

pub use appearance::{Appearance, Lighting, Randomisation};
pub use camera::{camera_info, CameraConfig};
pub use material::{Material, Pattern};
pub use pose::{wrap_angle, Pose2};
pub use render::{Frame, Renderer};
pub use robot::{FootprintConfig, Robot, RobotConfig};
pub use scene::{Scene, SceneGeometry};
pub use sim::{SimConfig, Simulator};
pub use world::{World, WorldError, WorldKind};
