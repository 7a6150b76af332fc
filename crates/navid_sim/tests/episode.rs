//! Expert episodes: they reach their goals, write complete bags, and are deterministic.

use navid_bag::Bag;
use navid_sim::episode::{run_episode, EpisodeConfig, WorldContext};
use navid_sim::generate::generate;
use navid_sim::WorldKind;

#[test]
fn an_expert_episode_reaches_its_goal_and_the_bag_is_byte_identical_for_a_seed() {
    let dir = tempfile::tempdir().unwrap();
    let other = tempfile::tempdir().unwrap();
    let config = EpisodeConfig { max_goal_distance_m: 9.0, ..EpisodeConfig::default() };
    let world = WorldContext::new(&generate(WorldKind::Indoor, 5, "indoor_test"), &config);
    let a = run_episode(&world, &config, 0, 42, &dir.path().join("a.mcap")).unwrap();
    // The same file name in another folder: rosbag2's metadata names the file.
    let b = run_episode(&world, &config, 0, 42, &other.path().join("a.mcap")).unwrap();
    assert_eq!(a, b);
    assert!(a.success, "{a:?}");
    assert!(a.images > 10 && a.driven_length_m > 3.0, "{a:?}");
    let bytes_a = std::fs::read(dir.path().join("a.mcap")).unwrap();
    let bytes_b = std::fs::read(other.path().join("a.mcap")).unwrap();
    assert!(bytes_a == bytes_b, "same seed, same bytes ({} vs {} bytes)", bytes_a.len(), bytes_b.len());
    assert!(!dir.path().join("a.mcap.partial").exists());

    let bag = Bag::open(dir.path().join("a.mcap")).unwrap();
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    let report = bag.scan(|channel, _| *counts.entry(channel.topic.clone()).or_default() += 1);
    assert!(report.damage.is_empty(), "{:?}", report.damage);
    let episode = report.metadata.iter().find(|(name, _)| name == "navid_episode").expect("episode metadata");
    assert_eq!(episode.1["success"], "true");
    assert_eq!(episode.1["seed"], "42");
    let count = |topic: &str| counts.get(topic).copied().unwrap_or(0);
    assert_eq!(count("/camera/image_raw/compressed"), a.images);
    assert_eq!(count("/sim/depth"), a.images);
    assert!(count("/odom") > a.images * 2);
    let c = run_episode(&world, &config, 0, 43, &dir.path().join("c.mcap")).unwrap();
    assert_ne!(c.start, a.start, "another seed, another task");
}

#[test]
fn a_perturbed_start_lies_beside_its_route_and_the_expert_drives_back_onto_it() {
    use rand::SeedableRng;
    let mut config = EpisodeConfig { max_goal_distance_m: 7.0, ..EpisodeConfig::default() };
    config.perturbations.start_offset_m = 0.8;
    config.perturbations.start_heading_rad = 0.45;
    let world = WorldContext::new(&generate(WorldKind::Indoor, 5, "indoor_test"), &config);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..10 {
        let (start, _goal, route) = world.sample_task(&config, &mut rng).expect("a task");
        let nearest = route.iter().map(|p| (p[0] - start.x).hypot(p[1] - start.y)).fold(f64::INFINITY, f64::min);
        assert!(nearest > 0.05 && nearest < 0.81, "start {nearest:.3} m from its route");
        let direction = (route[2][1] - route[0][1]).atan2(route[2][0] - route[0][0]);
        let off = navid_sim::pose::wrap_angle(start.yaw - direction).abs();
        assert!(off < 0.45 + 0.35, "start heading {off:.2} rad off the route's");
    }
    let dir = tempfile::tempdir().unwrap();
    let summary = run_episode(&world, &config, 0, 42, &dir.path().join("p.mcap")).unwrap();
    assert!(summary.success, "{summary:?}");
}
