//! `navid eval` end to end on the smallest protocol: one basic point-goal trial in one world,
//! one method, closed loop through the node processes; then the same command again, which must
//! find the trial done and leave its result as it was (resumable from the output folder).
//! `navid compare` then steps through the run's planning cycles. The same trial in one process
//! (`--stack in_process`, the default) must drive the same run, and a folder whose runs a build
//! drives differently must be refused.

use navid_e2e::{bin, bin_dir, repo_root, ros_command};

fn eval_on(stack: &str, out: &std::path::Path) -> std::process::Output {
    ros_command(&bin("navid"), 0)
        .current_dir(repo_root())
        .env("NAVID_BIN_DIR", bin_dir())
        .args(["eval", "--worlds", "worlds/eval/indoor_07.yaml", "--tasks", "basic", "--goals", "point"])
        .args(["--methods", "guided", "--trials", "1", "--domain-id", "72", "--stack", stack, "--out"])
        .arg(out)
        .output()
        .unwrap()
}

fn eval(out: &std::path::Path) -> std::process::Output {
    eval_on("nodes", out)
}

fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn one_trial_runs_through_the_nodes_is_scored_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let first = eval(&out);
    let log = |o: &std::process::Output| {
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
    };
    assert!(first.status.success(), "{}", log(&first));
    let trial = std::fs::read_dir(out.join("trials")).unwrap().next().unwrap().unwrap().path();
    let result_path = trial.join("guided.json");
    let result: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result_path).unwrap()).unwrap();
    let report = &result["report"];
    assert!(report["plans"].as_u64().unwrap() > 10, "the planner drove the run: {report}");
    assert!(report["sim_time_s"].as_f64().unwrap() > 5.0, "{report}");
    assert!(trial.join("guided.mcap").is_file() && trial.join("guided.log").is_file());
    let table = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(table.contains("| point | navid (guided) | "), "{table}");
    let csv = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "a header and one run:\n{csv}");
    assert!(out.join("success_collisions.svg").is_file());
    assert!(out.join("trajectories/point_basic_indoor_07_guided.png").is_file());
    assert!(!log(&first).contains("[planner]"), "node output goes to the run's log, not the terminal");

    // `navid compare` on the run's log: frames, the page that steps through them, the summary.
    let cmp = dir.path().join("compare");
    let shown = ros_command(&bin("navid"), 0)
        .args(["compare", "--every", "5", "--out"])
        .arg(&cmp)
        .arg(trial.join("guided.mcap"))
        .arg(trial.join("guided.mcap"))
        .output()
        .unwrap();
    assert!(shown.status.success(), "{}", log(&shown));
    let frames = std::fs::read_dir(cmp.join("frames")).unwrap().count();
    let plans = report["plans"].as_u64().unwrap() as usize;
    // Every 5th cycle with candidates (a stop plan at the goal has none).
    assert!(frames >= 1 && frames <= plans.div_ceil(5).min(60), "{frames} frames of {plans} plans");
    let html = std::fs::read_to_string(cmp.join("index.html")).unwrap();
    assert_eq!(html.matches("data:image/png;base64,").count(), frames, "the page carries every frame");
    let frame = image::open(cmp.join("frames/0000.png")).unwrap();
    assert!(frame.height() > 700, "two runs stacked: {}x{}", frame.width(), frame.height());
    assert!(cmp.join("summary.png").is_file());

    // `navid costmap score` of the run's log against the world.yaml beside it: the cost map
    // through depth_node and costmap_node on a held-out world.
    let scores = dir.path().join("scores.json");
    let scored = ros_command(&bin("navid"), 0)
        .current_dir(repo_root())
        .args(["costmap", "score", "--json"])
        .arg(&scores)
        .arg(trial.join("guided.mcap"))
        .output()
        .unwrap();
    assert!(scored.status.success(), "{}", log(&scored));
    assert!(String::from_utf8_lossy(&scored.stdout).contains("| **all 1 logs** |"), "{}", log(&scored));
    let s = &read_json(&scores)[0];
    let share = |k: &str| s["score"][k].as_f64().unwrap();
    assert!(s["score"]["true_obstacle_cells"].as_u64().unwrap() > 100, "{s}");
    assert!(share("detected_share") > 0.5 && share("false_share") < 0.9, "{s}");
    let kept = s["kept_pixels"].as_f64().unwrap() / s["depth_pixels"].as_f64().unwrap();
    assert!(kept > 0.3 && kept <= 1.0, "{s}");

    let before = std::fs::read(&result_path).unwrap();
    let again = eval(&out);
    assert!(again.status.success(), "{}", log(&again));
    assert_eq!(std::fs::read(&result_path).unwrap(), before, "a finished run is not run again");
    assert!(String::from_utf8_lossy(&again.stdout).contains("1 runs"), "{}", log(&again));

    // The same trial in one process: the same run. Through DDS a frame can still come late (a
    // loaded machine, sim_node's 2 s lockstep timeout) and nudge the path, so lengths may differ
    // by a little; the outcome may not.
    let one = dir.path().join("in_process");
    let ran = eval_on("in_process", &one);
    assert!(ran.status.success(), "{}", log(&ran));
    let one_result = one.join("trials").join(trial.file_name().unwrap()).join("guided.json");
    let in_process = read_json(&one_result)["report"].clone();
    let both = format!("in one process {in_process}, through the nodes {report}");
    for key in ["goal_reached", "declared_reached", "collisions"] {
        assert_eq!(in_process[key], report[key], "{key}: {both}");
    }
    let number = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    let length = (number(&in_process, "path_length_m") - number(report, "path_length_m")).abs();
    assert!(length <= 0.5, "path lengths {length:.3} m apart: {both}");
    let plans = (number(&in_process, "plans") - number(report, "plans")).abs();
    assert!(plans <= 3.0, "{both}");

    // A run another build drives differently is found before anything is added to the folder.
    let mut altered = read_json(&one_result);
    altered["build"] = "navid 0.0.0 (commit 0000000)".into();
    altered["report"]["path_length_m"] = (in_process["path_length_m"].as_f64().unwrap() + 0.01).into();
    std::fs::write(&one_result, serde_json::to_string_pretty(&altered).unwrap()).unwrap();
    let refused = eval_on("in_process", &one);
    assert!(!refused.status.success(), "{}", log(&refused));
    assert!(log(&refused).contains("drives differently"), "{}", log(&refused));
}
