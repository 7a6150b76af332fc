//! navid_msgs/CostGrid ↔ navid_core's `CostGrid`: the cost map's exact costs on the wire, for
//! the costmap (publisher), planner and controller (subscribers).

use navid_core::CostGrid;
use navid_msgs::geometry_msgs::{Point, Pose, Quaternion};
use navid_msgs::navid::CostGrid as CostGridMsg;
use navid_msgs::std_msgs::Header;

/// The grid's origin as a pose (no rotation).
pub fn grid_origin(grid: &CostGrid) -> Pose {
    Pose {
        position: Point { x: grid.origin[0], y: grid.origin[1], z: 0.0 },
        orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
    }
}

/// The exact costs as navid_msgs/CostGrid.
pub fn cost_grid_msg(grid: &CostGrid, header: Header) -> CostGridMsg {
    CostGridMsg {
        header,
        resolution: grid.resolution_m as f32,
        width: grid.width as u32,
        height: grid.height as u32,
        origin: grid_origin(grid),
        outside_cost: grid.outside_cost,
        data: grid.cells.clone(),
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("cost grid message: {0}")]
pub struct GridMessageError(pub String);

/// A received navid_msgs/CostGrid as navid_core's grid (for the planner).
pub fn cost_grid_from_msg(msg: &CostGridMsg) -> Result<CostGrid, GridMessageError> {
    let (w, h) = (msg.width as usize, msg.height as usize);
    if w == 0 || h == 0 || msg.data.len() != w * h {
        return Err(GridMessageError(format!("{} values for {w}x{h} cells", msg.data.len())));
    }
    if !(msg.resolution.is_finite() && msg.resolution > 0.0) {
        return Err(GridMessageError(format!("resolution {}", msg.resolution)));
    }
    if msg.data.iter().any(|v| !v.is_finite()) || !msg.outside_cost.is_finite() {
        return Err(GridMessageError("non-finite cost".into()));
    }
    let q = &msg.origin.orientation;
    if (q.w.abs() - 1.0).abs() > 1e-6 {
        return Err(GridMessageError("a rotated grid origin is not supported".into()));
    }
    Ok(CostGrid {
        resolution_m: msg.resolution as f64,
        origin: [msg.origin.position.x, msg.origin.position.y],
        width: w,
        height: h,
        cells: msg.data.clone(),
        outside_cost: msg.outside_cost,
    })
}
