//! `navid dataset generate`: deterministic for a seed, resumable from its output folder.

use navid::dataset::{generate, GenerateArgs};
use navid_sim::episode::EpisodeConfig;

fn run(out: &std::path::Path, episodes: u64, seed: u64) -> navid::dataset::DatasetReport {
    let worlds = [
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/eval/indoor_07.yaml"),
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds/eval/outdoor_07.yaml"),
    ];
    let config = EpisodeConfig { min_goal_distance_m: 3.0, max_goal_distance_m: 6.0, ..EpisodeConfig::default() };
    generate(GenerateArgs { worlds: &worlds, episodes, seed, out, config, jobs: Some(2), command: "test".into() })
        .unwrap()
}

#[test]
fn datasets_are_deterministic_and_resume_where_they_stopped() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let ra = run(a.path(), 4, 11);
    assert_eq!((ra.episodes, ra.generated_now), (4, 4));
    assert_eq!(ra.worlds, ["indoor_07", "outdoor_07"]);
    run(b.path(), 4, 11);
    for i in 0..4 {
        let name = format!("episode_{i:05}.mcap");
        assert!(std::fs::read(a.path().join(&name)).unwrap() == std::fs::read(b.path().join(&name)).unwrap(), "{name}");
    }
    let csv = std::fs::read_to_string(a.path().join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert!(csv.contains(",outdoor_07,outdoor,"));

    // Lose one episode (and leave a half-written file, as a kill would): only it is redone.
    std::fs::remove_file(a.path().join("episode_00002.mcap")).unwrap();
    std::fs::write(a.path().join("episode_00002.mcap.partial"), b"partial").unwrap();
    let again = run(a.path(), 4, 11);
    assert_eq!((again.episodes, again.generated_now), (4, 1));
    let redone = std::fs::read(a.path().join("episode_00002.mcap")).unwrap();
    assert!(redone == std::fs::read(b.path().join("episode_00002.mcap")).unwrap());
    assert!(!a.path().join("episode_00002.mcap.partial").exists());
}

#[test]
fn a_missing_world_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let worlds = [dir.path().join("nope.yaml")];
    let err = generate(GenerateArgs {
        worlds: &worlds,
        episodes: 1,
        seed: 0,
        out: dir.path(),
        config: EpisodeConfig::default(),
        jobs: Some(1),
        command: String::new(),
    })
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("nope.yaml") && err.contains("no such world"), "{err}");
}
