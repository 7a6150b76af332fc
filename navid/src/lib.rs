//! The `navid` command's logic: launching nodes, benchmarks and tools.

pub mod bag_tools;
pub mod bench;
pub mod dataset;
pub mod executables;
pub mod launch;
pub mod model_tools;
pub mod world_tools;
