//! Cost grids from a TSDF of analytic scenes: high on the box, zero on observed floor away from
//! it, the unobserved cost behind it and outside the view, and a valid grid from an empty view.

mod scenes;

use navid_core::costmap::{cost_grid, occupancy};
use navid_core::{CostmapConfig, Tsdf, TsdfConfig};
use scenes::{camera, camera_pose, render, Aabb};

#[test]
fn a_box_on_the_floor_becomes_a_cost_peak() {
    let cam = camera();
    let b = Aabb { min: [2.5, -0.3, 0.0], max: [3.1, 0.3, 0.7] };
    let mut tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    for x in [0.0, 0.2, 0.4] {
        let pose = camera_pose(x, 0.0, 0.0);
        tsdf.integrate(&render(&cam, &pose, &[Aabb { ..b }], true), &cam, &pose).unwrap();
    }
    let cfg = CostmapConfig::default();
    let (_, n, occ) = occupancy(&tsdf, [0.4, 0.0], &cfg);
    let grid = cost_grid(&tsdf, [0.4, 0.0], &cfg);
    assert_eq!(grid.width, n);
    let cost = |x: f64, y: f64| grid.sample([x, y]).0;
    assert!(cost(2.55, 0.0) > 0.5, "front face of the box: {}", cost(2.55, 0.0));
    assert!(cost(1.5, 0.0) < 0.02, "observed floor 1 m before the box: {}", cost(1.5, 0.0));
    assert!(cost(2.2, 0.0) > cost(1.9, 0.0), "cost rises towards the box");
    let behind = cost(3.6, 0.0);
    assert!((behind - cfg.unobserved_cost as f64).abs() < 0.05, "occluded behind the box: {behind}");
    assert!((cost(-3.0, 0.0) - cfg.unobserved_cost as f64).abs() < 1e-3, "behind the camera: never seen");
    // The obstacle cells are where the box is and nowhere on the open floor: they start
    // `obstacle_below_sdf_m` (1.5 voxels) behind its face, so the face's own cell is not one.
    let cell = |x: f64, y: f64| grid.cell_of([x, y]).map(|(i, j)| j * n + i).unwrap();
    assert!(occ.obstacle[cell(2.62, 0.0)]);
    assert!(!occ.obstacle[cell(2.42, 0.0)], "in front of the box");
    assert!(!occ.obstacle[cell(1.5, 0.0)] && occ.observed[cell(1.5, 0.0)]);
    let (_, grad) = grid.sample([2.3, 0.0]);
    assert!(grad[0] > 0.0, "the gradient points into the box: {grad:?}");
}

#[test]
fn an_empty_view_gives_a_valid_grid_of_unobserved_cost() {
    let tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    let cfg = CostmapConfig::default();
    let grid = cost_grid(&tsdf, [0.0, 0.0], &cfg);
    assert!(grid.cells.iter().all(|c| (c - cfg.unobserved_cost).abs() < 1e-5));
    assert!(navid_core::CostGrid::new(
        grid.resolution_m,
        grid.origin,
        grid.width,
        grid.height,
        grid.cells.clone(),
        0.3
    )
    .is_ok());
}

/// A box that goes away (a person walking off) leaves the map once the floor and wall behind it
/// have been seen for a while: free-space carving overwrites its voxels. Without carving the
/// stale obstacle stays.
#[test]
fn an_obstacle_that_moves_away_is_carved_out() {
    let cam = camera();
    let b = Aabb { min: [2.0, -0.3, 0.0], max: [2.4, 0.3, 0.9] };
    let wall = Aabb { min: [4.0, -3.0, 0.0], max: [4.2, 3.0, 2.0] };
    let pose = camera_pose(0.0, 0.0, 0.0);
    let cfg = CostmapConfig::default();
    let box_cell_is_obstacle = |carve_stride: usize| {
        let tsdf_cfg = TsdfConfig { carve_stride, ..TsdfConfig::default() };
        let mut tsdf = Tsdf::new(tsdf_cfg, [0.0, 0.0]).unwrap();
        for _ in 0..5 {
            tsdf.integrate(&render(&cam, &pose, &[Aabb { ..b }, Aabb { ..wall }], true), &cam, &pose).unwrap();
        }
        let seen = |tsdf: &Tsdf| {
            let (origin, n, occ) = occupancy(tsdf, [0.0, 0.0], &cfg);
            // A cell just inside the box's front face (x 2.1-2.15; obstacle cells start 1.5
            // voxels behind a surface), at its centre.
            let (i, j) = (((2.125 - origin[0]) / 0.05) as usize, ((0.025 - origin[1]) / 0.05) as usize);
            occ.obstacle[j * n + i]
        };
        assert!(seen(&tsdf), "the box is there first");
        // The box leaves; 3 s of the empty room at 10 Hz.
        for _ in 0..30 {
            tsdf.integrate(&render(&cam, &pose, &[Aabb { ..wall }], true), &cam, &pose).unwrap();
        }
        seen(&tsdf)
    };
    assert!(!box_cell_is_obstacle(3), "carving removes the stale obstacle");
    assert!(box_cell_is_obstacle(0), "without carving it lingers");
}
