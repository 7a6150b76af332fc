//! navid's algorithms, with no I/O and no DDS: pure functions and plain structs, so every node
//! that uses them is deterministic for its inputs.

pub mod actions;
pub mod camera;
pub mod checks;
pub mod compass;
pub mod contacts;
pub mod context_queue;
pub mod control;
pub mod costgrid;
pub mod costmap;
pub mod ddpm;
pub mod depth_filter;
pub mod depth_scale;
pub mod grid_path;
pub mod guidance;
pub mod local_map;
pub mod map_turn;
pub mod odometry_localiser;
pub mod pose_track;
pub mod resize;
pub mod route;
pub mod scan;
pub mod selection;
pub mod topomap;
pub mod tsdf;

pub use actions::{waypoints_from_normalised, ActionStats};
pub use camera::{CameraError, PinholeCamera};
pub use costgrid::{CostGrid, CostGridError};
pub use costmap::{cost_grid, CostmapConfig};
pub use ddpm::{DdpmConfig, DdpmError, DdpmScheduler, StepOutput};
pub use tsdf::{IntegrationStats, Tsdf, TsdfConfig};
