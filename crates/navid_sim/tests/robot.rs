//! Kinematics and collisions.

use navid_sim::robot::arc;
use navid_sim::*;

fn room() -> SceneGeometry {
    let w = World::from_yaml(
        r#"
name: box
kind: indoor
bounds: {min: [-5, -5], max: [5, 5]}
materials: {m: {kind: solid, color: [0.5, 0.5, 0.5]}}
floor: {material: m}
ceiling: {height: 2.5, material: m}
walls:
  - {points: [[2.0, -3], [2.0, 3]], thickness: 0.2, height: 2.5, material: m}
"#,
        "box",
    )
    .unwrap();
    SceneGeometry::new(&w)
}

#[test]
fn odometry_integrates_a_known_velocity_profile_exactly() {
    let scene = room();
    let config = RobotConfig { max_linear_accel_mps2: 100.0, max_angular_accel_rps2: 100.0, ..RobotConfig::default() };
    let mut robot = Robot::new(config, Pose2::new(-3.0, -1.0, 0.3), 1);
    // 2 s straight at 0.3 m/s, then 3 s on an arc (0.2 m/s, 0.25 rad/s), then 1 s turning in place.
    let profile = [(0.3, 0.0, 2.0), (0.2, 0.25, 3.0), (0.0, -0.4, 1.0)];
    let mut expected = Pose2::default();
    for (v, w, t) in profile {
        robot.advance(&scene, v, w, t);
        expected = arc(expected, v, w, t);
    }
    let tol = 1e-9;
    assert!(
        (robot.odom.x - expected.x).abs() < tol && (robot.odom.y - expected.y).abs() < tol,
        "{:?} vs {expected:?}",
        robot.odom
    );
    assert!((robot.odom.yaw - expected.yaw).abs() < tol);
    // Closed form of the first leg, independent of `arc`.
    let mut r2 = Robot::new(config, Pose2::new(-3.0, -1.0, 0.3), 1);
    r2.advance(&scene, 0.3, 0.0, 2.0);
    assert!(
        (r2.pose.x - (-3.0 + 0.6 * 0.3f64.cos())).abs() < 1e-9
            && (r2.pose.y - (-1.0 + 0.6 * 0.3f64.sin())).abs() < 1e-9
    );
    assert_eq!(robot.collisions, 0);
}

#[test]
fn limits_clamp_commands_and_acceleration() {
    let scene = room();
    let mut robot = Robot::new(RobotConfig::default(), Pose2::new(-3.0, -2.0, 0.0), 1);
    robot.step(&scene, 5.0, 5.0);
    assert!((robot.v - 0.01).abs() < 1e-12 && (robot.w - 0.02).abs() < 1e-12, "1 m/s^2 and 2 rad/s^2 limits");
    robot.advance(&scene, 5.0, 5.0, 2.0);
    assert_eq!((robot.v, robot.w), (0.5, 0.4));
    robot.advance(&scene, f64::NAN, f64::INFINITY, 1.0);
    assert_eq!((robot.v, robot.w), (0.0, 0.0), "non-finite commands mean stop");
}

#[test]
fn driving_into_a_wall_stops_and_counts_one_collision_per_contact() {
    let scene = room();
    let mut robot = Robot::new(RobotConfig::default(), Pose2::new(0.0, 0.0, 0.0), 1);
    // Wall face at x = 1.9, robot radius 0.2: contact at x = 1.7.
    robot.advance(&scene, 0.5, 0.0, 8.0);
    assert!((robot.pose.x - 1.7).abs() < 0.01, "stopped at the wall: {:?}", robot.pose);
    assert_eq!(robot.collisions, 1, "one contact, one event, however long it pushes");
    assert!(robot.in_contact);
    // Drive away, come back: a second event.
    // The bumper reports the touched point of the wall's face, straight ahead.
    let touched = robot.contact_point.expect("a contact point while touching");
    assert!((touched[0] - 1.9).abs() < 0.005 && touched[1].abs() < 0.005, "{touched:?}");
    let in_base = messages::bumper_contact(Default::default(), robot.pose, touched);
    assert_eq!(in_base.header.frame_id, "base_link");
    assert!((in_base.point.x - 0.2).abs() < 0.005 && in_base.point.y.abs() < 0.005, "{:?}", in_base.point);
    robot.advance(&scene, -0.5, 0.0, 2.0);
    assert!(!robot.in_contact && robot.pose.x < 1.2);
    assert_eq!(robot.contact_point, None, "no contact, no bumper point");
    robot.advance(&scene, 0.5, 0.0, 4.0);
    assert_eq!(robot.collisions, 2);
    // Turning in place while touching is allowed and does not add events.
    robot.advance(&scene, 0.0, 0.4, 2.0);
    assert_eq!(robot.collisions, 2);
    assert!(robot.pose.yaw > 0.7);
}

/// Far from the origin, f32 rounding makes the contact found by the blocked step's bisection
/// flicker between touching and not as the footprint's pose changes: a round robot pressed
/// against a wall must still turn in place (and back away).
#[test]
fn a_round_robot_pressed_against_a_wall_far_from_the_origin_still_turns() {
    let w = World::from_yaml(
        r#"
name: far
kind: indoor
bounds: {min: [0, 0], max: [80, 80]}
materials: {m: {kind: solid, color: [0.5, 0.5, 0.5]}}
floor: {material: m}
ceiling: {height: 2.5, material: m}
walls:
  - {points: [[47.9, 30.0], [47.0, 50.0]], thickness: 0.2, height: 2.5, material: m}
"#,
        "far",
    )
    .unwrap();
    let scene = SceneGeometry::new(&w);
    for start_yaw in [0.0, 0.1, -0.2, 0.3] {
        let mut robot = Robot::new(RobotConfig::default(), Pose2::new(46.0, 39.9, start_yaw), 1);
        robot.advance(&scene, 0.5, 0.05, 8.0);
        assert!(robot.in_contact, "pressed against the wall");
        let yaw = robot.pose.yaw;
        robot.advance(&scene, 0.0, 0.4, 2.0);
        let turned = navid_sim::pose::wrap_angle(robot.pose.yaw - yaw);
        assert!(turned > 0.6, "turned {turned} rad in 2 s at 0.4 rad/s (start yaw {start_yaw})");
        let (x, y) = (robot.pose.x, robot.pose.y);
        robot.advance(&scene, -0.3, 0.0, 1.0);
        let moved = (robot.pose.x - x).hypot(robot.pose.y - y);
        assert!(moved > 0.15, "backs {moved} m in 1 s at 0.3 m/s");
    }
}
