//! Rendering geometry: depth where projection says, tops of low obstacles, determinism.

use navid_sim::*;

fn world(extra: &str) -> World {
    let text = format!(
        r#"
name: test_room
kind: indoor
bounds: {{min: [-10, -10], max: [10, 10]}}
materials:
  plaster: {{kind: plaster, color: [0.8, 0.78, 0.7]}}
  bricks: {{kind: bricks, color: [0.6, 0.3, 0.2]}}
  wood: {{kind: wood, color: [0.6, 0.45, 0.3]}}
  tiles: {{kind: tiles, color: [0.7, 0.7, 0.72]}}
floor: {{material: tiles}}
ceiling: {{height: 2.5, material: plaster}}
walls:
  - {{points: [[-9, -9], [9, -9], [9, 9], [-9, 9], [-9, -9]], height: 2.5, material: plaster}}
{extra}
"#
    );
    World::from_yaml(&text, "test").unwrap()
}

fn render(world: &World, camera: CameraConfig, pose: Pose2) -> Frame {
    let geometry = SceneGeometry::new(world);
    let scene = Scene::new(&geometry, Appearance::nominal(&geometry));
    Renderer::new(camera).unwrap().render(&scene, pose, 1)
}

#[test]
fn a_wall_at_a_known_distance_has_that_depth_where_projection_says() {
    // A wall whose face is at x = 4 (thickness 0.2 centred on x = 4.1); camera at x = 0.1.
    let w = world("  - {points: [[4.1, -5], [4.1, 5]], thickness: 0.2, height: 2.5, material: bricks}");
    let cam = CameraConfig::default();
    let f = render(&w, cam, Pose2::new(0.0, 0.0, 0.0));
    let intr = cam.intrinsics();
    let expected = 4.0 - cam.forward_m as f64;
    // Points on the wall face at several heights and lateral offsets, projected.
    for (lateral, z) in [(0.0, 0.5), (1.0, 1.2), (-2.0, 0.2), (2.5, 2.0)] {
        // Optical frame: x right (= -lateral), y down (= camera height - z), z forward.
        let p = [-lateral, cam.height_m as f64 - z, expected];
        let [u, v] = intr.project(&nalgebra::Point3::from(p)).unwrap();
        let (u, v) = (u.round() as usize, v.round() as usize);
        let d = f.depth[v * cam.width as usize + u] as f64;
        assert!((d - expected).abs() / expected < 0.01, "pixel ({u},{v}): depth {d}, expected {expected}");
    }
    // Above the wall top (2.5 m) is the ceiling, which is nearer than the wall for upper rows.
    assert!(f.depth.iter().all(|d| d.is_finite() && *d > 0.0));
}

#[test]
fn pitched_camera_depth_matches_projection() {
    let w = world("  - {points: [[3.1, -5], [3.1, 5]], thickness: 0.2, height: 2.5, material: bricks}");
    let cam = CameraConfig { pitch_deg: 12.0, ..CameraConfig::default() };
    let f = render(&w, cam, Pose2::new(0.0, 0.0, 0.0));
    let intr = cam.intrinsics();
    let p = 12f64.to_radians();
    let wall_x = 3.0 - cam.forward_m as f64;
    for (lateral, z) in [(0.0, 0.6), (1.0, 1.0), (-1.5, 0.1)] {
        // Point in the level camera frame (forward, left, up), rotated into the pitched one.
        let (fwd, up) = (wall_x, z - cam.height_m as f64);
        let (fwd_c, up_c) = (fwd * p.cos() - up * p.sin(), fwd * p.sin() + up * p.cos());
        let optical = [-lateral, -up_c, fwd_c];
        let [u, v] = intr.project(&nalgebra::Point3::from(optical)).unwrap();
        let (u, v) = (u.round() as usize, v.round() as usize);
        let d = f.depth[v * cam.width as usize + u] as f64;
        assert!((d - fwd_c).abs() / fwd_c < 0.015, "pixel ({u},{v}): depth {d}, expected {fwd_c}");
    }
}

#[test]
fn an_obstacle_lower_than_the_camera_shows_its_top() {
    // A 0.3 m high box 1.5..2.5 m ahead; the camera is at 0.5 m.
    let w = world(
        "blocks:\n  - {polygon: [[1.6, -0.5], [2.6, -0.5], [2.6, 0.5], [1.6, 0.5]], height: 0.3, material: wood}",
    );
    let cam = CameraConfig::default();
    let f = render(&w, cam, Pose2::new(0.0, 0.0, 0.0));
    let intr = cam.intrinsics();
    // The top face is seen at a grazing angle, so pick the row whose centre ray meets it exactly:
    // row 67 looks down by (67 - cy) / fy and meets z = 0.3 at this forward distance.
    let fwd = intr.fy * (cam.height_m as f64 - 0.3) / (67.0 - intr.cy);
    assert!((1.6..2.6).contains(&(fwd + cam.forward_m as f64)), "row 67 sees the top face");
    let [u, v] = intr.project(&nalgebra::Point3::new(0.0, cam.height_m as f64 - 0.3, fwd)).unwrap();
    let d = f.depth[v.round() as usize * cam.width as usize + u.round() as usize] as f64;
    assert!((d - fwd).abs() / fwd < 0.02, "top of the box at depth {d}, expected {fwd}");
    // Without the box the same pixel sees the floor, farther away.
    let empty = render(&world(""), cam, Pose2::new(0.0, 0.0, 0.0));
    let floor = empty.depth[v.round() as usize * cam.width as usize + u.round() as usize] as f64;
    assert!(floor > d + 0.5, "floor {floor} vs top {d}");
    // And the near side face is seen just below it, at the face distance.
    let [u, v] =
        intr.project(&nalgebra::Point3::new(0.0, cam.height_m as f64 - 0.15, 1.6 - cam.forward_m as f64)).unwrap();
    let d = f.depth[v.round() as usize * cam.width as usize + u.round() as usize] as f64;
    assert!((d - 1.5).abs() < 0.03, "side face at {d}");
}

#[test]
fn renderer_matches_parry2d_ray_casts_at_the_horizon_row() {
    // Cylinders and a rotated block; the horizon row of a level camera sees them at their
    // 2-D ray distance, which parry2d computes independently.
    let w = world(
        "blocks:\n  - {polygon: [[3, 1], [4, 1.6], [3.4, 2.6], [2.4, 2]], height: 1.5, material: wood}\ncylinders:\n  - {center: [2.5, -1.0], radius: 0.3, height: 1.0, material: bricks}\n  - {center: [5.0, 0.2], radius: 0.2, height: 3.0, material: bricks}",
    );
    let cam = CameraConfig { height: 121, ..CameraConfig::default() };
    let geometry = SceneGeometry::new(&w);
    let f = render(&w, cam, Pose2::new(0.0, 0.0, 0.3));
    let intr = cam.intrinsics();
    let v = intr.cy as usize;
    let origin = [cam.forward_m * 0.3f32.cos(), cam.forward_m * 0.3f32.sin()];
    let mut compared = 0;
    for u in 0..cam.width as usize {
        let left = -((u as f64 - intr.cx) / intr.fx);
        let angle = 0.3 + left.atan();
        let dir = [angle.cos() as f32, angle.sin() as f32];
        let Some(t) = geometry.cast_ray(origin, dir, 50.0) else { continue };
        let depth = t as f64 / (1.0 + left * left).sqrt();
        let ours = f.depth[v * cam.width as usize + u] as f64;
        assert!((ours - depth).abs() / depth < 0.005, "column {u}: ours {ours}, parry2d {depth}");
        compared += 1;
    }
    assert_eq!(compared, cam.width as usize);
}

#[test]
fn the_same_seed_renders_the_same_bytes() {
    let w = world("cylinders:\n  - {center: [2.5, -1.0], radius: 0.3, height: 1.0, material: bricks}");
    let geometry = SceneGeometry::new(&w);
    let cam = CameraConfig { noise_std: 3.0, exposure_jitter: 0.1, blur: 0.3, ..CameraConfig::default() };
    let mut r = Renderer::new(cam).unwrap();
    let a = Scene::new(&geometry, Appearance::randomised(&geometry, &Randomisation::default(), 7));
    let b = Scene::new(&geometry, Appearance::randomised(&geometry, &Randomisation::default(), 7));
    let c = Scene::new(&geometry, Appearance::randomised(&geometry, &Randomisation::default(), 8));
    let pose = Pose2::new(1.0, 0.5, 0.2);
    let fa = r.render(&a, pose, 3);
    assert_eq!(fa, r.render(&b, pose, 3));
    assert_ne!(fa.rgb, r.render(&b, pose, 4).rgb, "noise changes with the frame seed");
    assert_ne!(fa.rgb, r.render(&c, pose, 3).rgb, "appearance changes with the episode seed");
    assert_eq!(fa.depth, r.render(&c, pose, 3).depth, "depth does not depend on appearance");
}

#[test]
fn bad_camera_parameters_are_refused() {
    assert!(Renderer::new(CameraConfig { pitch_deg: 60.0, ..CameraConfig::default() })
        .err()
        .unwrap()
        .contains("pitch"));
    assert!(Renderer::new(CameraConfig { width: 2, ..CameraConfig::default() }).is_err());
}
