//! The rviz2 config and the Foxglove layout in viewers/ show topics that a navid closed loop
//! really publishes: every topic they name is one that `navid demo` and `navid eval` record
//! (so a replayed log fills every panel), except /goal_pose, which the viewer itself publishes.

use std::path::Path;

use navid::demo::ClosedLoop;

fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// The recorder's topics of a closed-loop run.
fn recorded_topics() -> Vec<String> {
    let yaml = ClosedLoop {
        duration_s: 1.0,
        planner_params: "mode: explore".into(),
        quiet: true,
        ..ClosedLoop::new(Path::new("w.yaml"), Path::new("run.mcap"))
    }
    .launch_yaml();
    let doc: serde_yaml::Value = serde_yaml::from_str(&yaml).unwrap();
    let nodes = doc["nodes"].as_sequence().unwrap();
    let recorder = nodes.iter().find(|n| n["kind"] == "record").unwrap();
    recorder["params"]["topics"].as_sequence().unwrap().iter().map(|t| t.as_str().unwrap().to_string()).collect()
}

fn check(topics: &[String], file: &str) {
    assert!(topics.len() >= 6, "{file}: found only {topics:?}");
    let recorded = recorded_topics();
    for t in topics {
        assert!(t == "/goal_pose" || recorded.contains(t), "{file} shows {t}, which a navid run does not publish");
    }
}

fn rviz_topics(v: &serde_yaml::Value, out: &mut Vec<String>) {
    match v {
        serde_yaml::Value::Mapping(m) => {
            for (k, child) in m {
                if k == "Topic" {
                    if let Some(t) = child.get("Value").and_then(|t| t.as_str()) {
                        out.push(t.to_string());
                    }
                }
                rviz_topics(child, out);
            }
        }
        serde_yaml::Value::Sequence(s) => s.iter().for_each(|c| rviz_topics(c, out)),
        _ => {}
    }
}

#[test]
fn the_rviz_config_shows_what_navid_publishes() {
    let text = std::fs::read_to_string(repo().join("viewers/navid.rviz")).unwrap();
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    assert_eq!(doc["Visualization Manager"]["Global Options"]["Fixed Frame"], "odom");
    let mut topics = Vec::new();
    rviz_topics(&doc, &mut topics);
    for needed in ["/camera/image_raw", "/depth/image", "/costmap", "/plan/candidates", "/plan", "/odom"] {
        assert!(topics.iter().any(|t| t == needed), "navid.rviz lacks {needed}");
    }
    check(&topics, "navid.rviz");
}

#[test]
fn the_foxglove_layout_shows_what_navid_publishes() {
    let text = std::fs::read_to_string(repo().join("viewers/navid_foxglove.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let panels = doc["configById"].as_object().unwrap();
    let mut topics = Vec::new();
    for (id, panel) in panels {
        if let Some(t) = panel["topics"].as_object() {
            topics.extend(t.keys().cloned());
        }
        for key in ["topicPath"] {
            if let Some(t) = panel[key].as_str() {
                topics.push(t.split('.').next().unwrap().to_string());
            }
        }
        if let Some(t) = panel["imageMode"]["imageTopic"].as_str() {
            topics.push(t.to_string());
        }
        for p in panel["paths"].as_array().into_iter().flatten() {
            topics.push(p["value"].as_str().unwrap().split('.').next().unwrap().to_string());
        }
        assert!(doc["layout"].to_string().contains(id.as_str()), "panel {id} is not in the layout");
    }
    check(&topics, "navid_foxglove.json");
}
