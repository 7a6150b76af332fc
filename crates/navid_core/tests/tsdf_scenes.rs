//! TSDF integration on analytic scenes: surfaces land where they are, two viewpoints agree in
//! odom, fusion beats one noisy frame, bad depth is skipped, the window follows the robot.

mod scenes;

use navid_core::{Tsdf, TsdfConfig};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use scenes::{camera, camera_pose, render, Aabb, CAMERA_HEIGHT_M};

/// The zero crossing of the sdf along +x from `x0` at (y, z), by linear interpolation.
fn surface_along_x(tsdf: &Tsdf, x0: f64, y: f64, z: f64) -> Option<f64> {
    let v = tsdf.config().voxel_m;
    let mut prev: Option<(f64, f32)> = None;
    let mut x = x0;
    while x < x0 + 7.0 {
        if let Some((s, w)) = tsdf.at([x, y, z]) {
            if w > 0.0 {
                if let Some((px, ps)) = prev {
                    if ps > 0.0 && s <= 0.0 {
                        return Some(px + (x - px) * (ps / (ps - s)) as f64);
                    }
                }
                prev = Some((x, s));
            }
        }
        x += v;
    }
    None
}

fn wall_at(x: f64) -> Aabb {
    Aabb { min: [x, -20.0, -1.0], max: [x + 0.3, 20.0, 3.0] }
}

#[test]
fn a_fronto_parallel_wall_lands_at_its_distance() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let depth = render(&cam, &pose, &[wall_at(2.0)], false);
    assert!(depth.iter().all(|d| (d - 2.0).abs() < 1e-5), "a level camera sees the wall at depth 2");
    let mut tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    let stats = tsdf.integrate(&depth, &cam, &pose).unwrap();
    assert_eq!(stats.used, 160 * 120);
    let v = tsdf.config().voxel_m;
    // Voxel centres are v/2 off the sampled positions; sample at centres.
    for y in [-0.5, 0.0, 0.4] {
        let s = surface_along_x(&tsdf, 0.5 * v, y + 0.5 * v, CAMERA_HEIGHT_M + 0.5 * v).unwrap();
        assert!((s - 2.0).abs() <= v, "surface at {s} for y {y}");
    }
}

#[test]
fn a_box_seen_from_two_poses_lands_at_one_place() {
    let cam = camera();
    let b = Aabb { min: [3.0, -0.3, 0.0], max: [3.6, 0.3, 0.8] };
    let config = TsdfConfig { carve_stride: 0, ..TsdfConfig::default() };
    let poses = [camera_pose(0.0, 0.0, 0.0), camera_pose(1.2, -1.8, 0.9)];
    let mut faces = Vec::new();
    for pose in &poses {
        let mut tsdf = Tsdf::new(config.clone(), [1.5, 0.0]).unwrap();
        tsdf.integrate(&render(&cam, pose, &[Aabb { ..b }], false), &cam, pose).unwrap();
        // The face towards -x, through the box's middle.
        faces.push(surface_along_x(&tsdf, 2.0 + 0.025, 0.025, 0.4 + 0.025).unwrap());
    }
    let v = config.voxel_m;
    for f in &faces {
        assert!((f - 3.0).abs() <= v, "face at {f}");
    }
    assert!((faces[0] - faces[1]).abs() <= v, "{faces:?}");
}

#[test]
fn fusing_noisy_frames_beats_one() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let truth = render(&cam, &pose, &[wall_at(3.0)], false);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let noise = Normal::new(0.0f32, 0.08).unwrap();
    let error = |frames: usize, rng: &mut rand_chacha::ChaCha8Rng| {
        let mut tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
        for _ in 0..frames {
            let noisy: Vec<f32> = truth.iter().map(|d| d + noise.sample(rng)).collect();
            tsdf.integrate(&noisy, &cam, &pose).unwrap();
        }
        let ys: Vec<f64> = (-10..=10).map(|k| k as f64 * 0.1 + 0.025).collect();
        ys.iter()
            .map(|&y| (surface_along_x(&tsdf, 0.025, y, CAMERA_HEIGHT_M + 0.025).unwrap() - 3.0).abs())
            .sum::<f64>()
            / ys.len() as f64
    };
    let (one, ten) = (error(1, &mut rng), error(10, &mut rng));
    assert!(ten < one * 0.6, "fused error {ten:.4} m vs one frame {one:.4} m");
}

#[test]
fn bad_depth_is_skipped_and_counted() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let mut depth = render(&cam, &pose, &[wall_at(2.0)], false);
    depth[0] = f32::NAN;
    depth[1] = f32::INFINITY;
    depth[2] = 0.0;
    depth[3] = -1.0;
    depth[4] = 50.0;
    let mut tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    let stats = tsdf.integrate(&depth, &cam, &pose).unwrap();
    assert_eq!((stats.invalid, stats.out_of_range, stats.used), (4, 1, 160 * 120 - 5));
    assert!(tsdf.integrate(&depth[1..], &cam, &pose).is_err(), "a wrong-sized image is an error");
    // A view of nothing at all leaves an empty but valid field.
    let mut empty = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    let sky = vec![f32::INFINITY; 160 * 120];
    assert_eq!(empty.integrate(&sky, &cam, &pose).unwrap().invalid, 160 * 120);
}

#[test]
fn the_window_follows_the_robot_and_keeps_what_overlaps() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let mut tsdf = Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap();
    tsdf.integrate(&render(&cam, &pose, &[wall_at(2.0)], false), &cam, &pose).unwrap();
    let before = tsdf.at([1.975, 0.025, 0.525]).unwrap();
    assert!(before.1 > 0.0);
    assert!(!tsdf.follow([0.5, 0.0]), "small moves keep the window");
    assert!(tsdf.follow([3.0, 1.0]));
    assert_eq!(tsdf.at([1.975, 0.025, 0.525]), Some(before), "overlap kept");
    assert!(tsdf.at([-6.0, 0.0, 0.5]).is_none(), "left the window");
    let c = tsdf.center();
    assert!((c[0] - 3.0).abs() < 0.05 && (c[1] - 1.0).abs() < 0.05);
}

#[test]
fn a_large_frame_integrated_on_the_auto_stride_maps_what_every_pixel_maps() {
    use navid_core::costmap::occupancy;
    use navid_core::{CostmapConfig, PinholeCamera};
    // 640x480 with the same 90° view: neighbouring rays are 4x closer than at 160x120.
    let cam = PinholeCamera::new(320.0, 320.0, 319.5, 239.5, 640, 480).unwrap();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let boxes = [Aabb { min: [2.5, -0.8, 0.0], max: [2.9, -0.2, 0.8] }, wall_at(5.0)];
    let depth = render(&cam, &pose, &boxes, true);
    let map = |stride: usize| {
        let mut tsdf = Tsdf::new(TsdfConfig { pixel_stride: stride, ..TsdfConfig::default() }, [0.0, 0.0]).unwrap();
        let stats = tsdf.integrate(&depth, &cam, &pose).unwrap();
        (tsdf.pixel_stride(&cam), stats.used, occupancy(&tsdf, [0.0, 0.0], &CostmapConfig::default()).2)
    };
    let (auto, used_auto, strided) = map(0);
    let (one, used_all, full) = map(1);
    assert_eq!((auto, one), (2, 1), "auto: rays under a voxel apart at 8 m");
    assert_eq!(used_auto * 4, used_all, "a quarter of the rays");
    assert_eq!(
        Tsdf::new(TsdfConfig::default(), [0.0, 0.0]).unwrap().pixel_stride(&camera()),
        1,
        "160x120 keeps every pixel"
    );
    let count = |m: &[bool]| m.iter().filter(|o| **o).count();
    let n = (full.obstacle.len() as f64).sqrt() as i64;
    // Cells of `a` with no cell of `b` within one cell (a voxel's worth of placement).
    let unmatched = |a: &[bool], b: &[bool]| {
        (0..n * n)
            .filter(|&k| a[k as usize])
            .filter(|&k| {
                let (i, j) = (k % n, k / n);
                !(-1..=1).any(|dj| {
                    (-1..=1).any(|di| {
                        let (x, y) = (i + di, j + dj);
                        (0..n).contains(&x) && (0..n).contains(&y) && b[(y * n + x) as usize]
                    })
                })
            })
            .count()
    };
    assert!(count(&full.obstacle) > 100, "the box and the wall are mapped");
    // The same obstacles, each cell within one cell of the other map's.
    assert_eq!(unmatched(&strided.obstacle, &full.obstacle), 0, "obstacle cells only the strided map has");
    assert_eq!(unmatched(&full.obstacle, &strided.obstacle), 0, "obstacle cells the strided map misses");
    let (a, b) = (count(&strided.obstacle) as f64, count(&full.obstacle) as f64);
    assert!((a - b).abs() <= 0.1 * b, "{a} vs {b} obstacle cells");
    assert!(unmatched(&full.observed, &strided.observed) * 100 <= count(&full.observed), "observed cells");
}
