//! `navid topomap build --from-sim` through the real binary: the expert's route is recorded and
//! mapped, its last node (the goal image) at the goal; an unreachable goal and a missing source
//! are clear errors.

use std::process::Command;

fn navid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_navid"))
}

fn repo_file(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

#[test]
fn a_map_is_built_from_an_expert_route_in_the_simulator() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("map");
    let world = repo_file("worlds/eval/indoor_07.yaml");
    let run = navid()
        .args(["topomap", "build", "--from-sim", "--world"])
        .arg(&world)
        .args(["--start", "1.51", "4.94", "0.63", "--goal", "4.89", "7.04", "--dt", "1.0", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{stdout}{}", String::from_utf8_lossy(&run.stderr));
    assert!(out.join("route.mcap").is_file());
    let index = std::fs::read_to_string(out.join("topomap.yaml")).unwrap();
    let map: serde_yaml::Value = serde_yaml::from_str(&index).unwrap();
    let nodes = map["nodes"].as_sequence().expect("a node list").len();
    // A 4 m route at up to 0.5 m/s, a node per second.
    assert!((6..=20).contains(&nodes), "{nodes} nodes\n{index:.400}");
    assert!(out.join("0000.png").is_file());
    // The goal image is where the drive ended, within 0.1 m of the goal (and one 4 Hz frame of
    // the slow final approach), not up to a node spacing short of it.
    let last = &map["nodes"][nodes - 1]["map"];
    let (x, y) = (last[0].as_f64().expect("x"), last[1].as_f64().expect("y"));
    let to_goal = (x - 4.89).hypot(y - 7.04);
    assert!(to_goal < 0.15, "the last node lies {to_goal:.2} m from the goal");

    let unreachable = navid()
        .args(["topomap", "build", "--from-sim", "--world"])
        .arg(&world)
        .args(["--start", "1.51", "4.94", "0.63", "--goal", "100", "7", "--out"])
        .arg(dir.path().join("none"))
        .output()
        .unwrap();
    assert!(!unreachable.status.success());
    assert!(String::from_utf8_lossy(&unreachable.stderr).contains("no route"));

    let no_source = navid().args(["topomap", "build", "--out"]).arg(dir.path().join("x")).output().unwrap();
    assert!(!no_source.status.success());
}
