//! Scale and shift of a relative-disparity image recovered from the floor: level and pitched
//! cameras, with obstacles in the lower image, noise, and a view without floor (fallback).

mod scenes;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use navid_core::camera::{body_from_optical, planar};
use navid_core::depth_scale::{disparity_scale, fit_ground_scale, GroundFitConfig, ScaleSource};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use scenes::{camera, camera_pose, render, Aabb};

fn pitched(pitch: f64) -> Isometry3<f64> {
    planar(0.0, 0.0, 0.0)
        * Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.5),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch),
        )
        * body_from_optical()
}

fn disparity_of(depth: &[f32], a: f32, b: f32, noise: f32, seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = Normal::new(0.0f32, 1.0).unwrap();
    depth.iter().map(|z| if z.is_finite() { (a / z + b) * (1.0 + noise * n.sample(&mut rng)) } else { b }).collect()
}

fn scene() -> Vec<Aabb> {
    vec![
        Aabb { min: [1.5, -0.6, 0.0], max: [1.9, 0.1, 0.6] }, // a box on the floor, low in the image
        Aabb { min: [7.0, -20.0, 0.0], max: [7.3, 20.0, 3.0] },
    ]
}

#[test]
fn level_camera_recovers_scale_and_shift_despite_an_obstacle() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let depth = render(&cam, &pose, &scene(), true);
    let disp = disparity_of(&depth, 2.5, 0.1, 0.01, 1);
    let s = fit_ground_scale(&disp, &cam, &pose, &GroundFitConfig::default()).unwrap();
    assert!((s.a - 2.5).abs() < 0.05 && (s.b - 0.1).abs() < 0.02, "{s:?}");
    assert!(matches!(s.source, ScaleSource::GroundFit { .. }));
    let mut errs: Vec<f32> =
        depth.iter().zip(&disp).filter(|(z, _)| z.is_finite()).map(|(z, d)| (s.depth(*d) - z).abs() / z).collect();
    errs.sort_by(f32::total_cmp);
    assert!(errs[errs.len() / 2] < 0.02, "median relative error {}", errs[errs.len() / 2]);
}

#[test]
fn pitched_camera_uses_its_mounting() {
    let cam = camera();
    let pose = pitched(0.25);
    let depth = render(&cam, &pose, &scene(), true);
    let disp = disparity_of(&depth, 0.8, 0.03, 0.0, 2);
    let s = fit_ground_scale(&disp, &cam, &pose, &GroundFitConfig::default()).unwrap();
    assert!((s.a - 0.8).abs() < 0.01 && (s.b - 0.03).abs() < 0.005, "{s:?}");
    // The same image read as if the camera were level gives wrong depth.
    let median_error = |scale: &navid_core::depth_scale::DisparityScale| {
        let mut e: Vec<f32> = depth
            .iter()
            .zip(&disp)
            .filter(|(z, _)| z.is_finite())
            .map(|(z, d)| (scale.depth(*d) - z).abs() / z)
            .collect();
        e.sort_by(f32::total_cmp);
        e[e.len() / 2]
    };
    assert!(median_error(&s) < 0.01);
    let (wrong, _) = disparity_scale(&disp, &cam, &camera_pose(0.0, 0.0, 0.0), &GroundFitConfig::default());
    eprintln!("level assumption: {wrong:?}, median error {}", median_error(&wrong));
    assert!(median_error(&wrong) > 0.1);
}

#[test]
fn without_floor_the_fixed_scale_is_used_and_says_why() {
    let cam = camera();
    let pose = camera_pose(0.0, 0.0, 0.0);
    let nothing = vec![f32::NAN; (cam.width * cam.height) as usize];
    let config = GroundFitConfig { fixed_scale: 3.0, ..GroundFitConfig::default() };
    let (s, why) = disparity_scale(&nothing, &cam, &pose, &config);
    assert_eq!((s.a, s.b, s.source), (3.0, 0.0, ScaleSource::Fixed));
    assert!(why.unwrap().contains("floor pixels"));
    assert!(s.depth(1.5).is_finite() && s.depth(0.0).is_nan() && s.depth(f32::NAN).is_nan());
    // A wall filling the whole view is not a floor either.
    let wall = render(&cam, &pose, &[Aabb { min: [0.6, -20.0, -1.0], max: [0.9, 20.0, 5.0] }], false);
    let (_, why) = disparity_scale(&disparity_of(&wall, 1.0, 0.0, 0.0, 3), &cam, &pose, &config);
    assert!(why.is_some(), "a wall must not pass as floor");
}
