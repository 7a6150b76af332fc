//! The bundled episode bag is exactly what its documented command produces.

use navid_bag::Bag;
use navid_sim::episode::{run_episode, EpisodeConfig, WorldContext};
use navid_sim::World;

fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn messages(path: &std::path::Path) -> Vec<(String, u64, Vec<u8>)> {
    let bag = Bag::open(path).unwrap();
    let mut out = Vec::new();
    let report = bag.scan(|channel, m| out.push((channel.topic.clone(), m.log_time, m.data.to_vec())));
    assert!(report.damage.is_empty(), "{:?}", report.damage);
    out
}

/// Regenerates episode `index` of `navid dataset generate --seed 2026` with `config` in `world`
/// and compares it with the committed `bag`, message for message.
fn regenerates_message_for_message(bag: &str, config: &str, world: &str, index: u64) {
    let repo = repo();
    let text = std::fs::read_to_string(repo.join(config)).unwrap();
    let config: EpisodeConfig = serde_yaml::from_str(&text).unwrap();
    let world = World::load(repo.join(world)).unwrap();
    let ctx = WorldContext::new(&world, &config);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(format!("episode_{index:05}.mcap"));
    let summary = run_episode(&ctx, &config, index, navid::dataset::episode_seed(2026, index), &out).unwrap();
    assert!(summary.success);
    let ours = messages(&out);
    let bundled = messages(&repo.join(bag));
    assert_eq!(ours.len(), bundled.len());
    for (i, (a, b)) in ours.iter().zip(&bundled).enumerate() {
        assert!(a == b, "message {i} differs: {} at {} vs {} at {}", a.0, a.1, b.0, b.1);
    }
}

#[test]
fn bundled_episode_regenerates_message_for_message() {
    regenerates_message_for_message(
        "bags/sim_indoor_episode.mcap",
        "bags/sim_indoor_episode.episode.yaml",
        "worlds/train/indoor_01.yaml",
        1,
    );
}

#[test]
fn held_out_episode_regenerates_message_for_message() {
    regenerates_message_for_message(
        "bags/sim_heldout_indoor_episode.mcap",
        "bags/sim_heldout_indoor_episode.episode.yaml",
        "worlds/eval/indoor_07.yaml",
        0,
    );
}
