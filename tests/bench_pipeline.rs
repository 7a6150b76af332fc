//! `navid bench pipeline` runs camera → depth_node → costmap_node → planner_node over DDS and
//! matches every /plan to its frame. Only that it works is checked here (plans arrive and are
//! counted against frames); its figures are for the README, never a pass/fail check.

use std::process::Command;

use navid_e2e::{bin, bin_dir, repo_root};

#[test]
fn the_pipeline_bench_reports_plans_for_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("pipeline.md");
    let out = Command::new(bin("navid"))
        .current_dir(repo_root())
        .env("NAVID_BIN_DIR", bin_dir())
        .args(["bench", "pipeline", "--size", "160x120", "--seconds", "2", "--domain-id", "71"])
        .arg("--out")
        .arg(&table)
        .output()
        .unwrap();
    let log = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{log}");
    let text = std::fs::read_to_string(&table).unwrap();
    let row = text.lines().find(|l| l.starts_with("| 160x120 |")).unwrap_or_else(|| panic!("no row:\n{text}"));
    // | 160x120 | 30 Hz | R Hz | N of M | ...
    let planned = row.split('|').nth(4).unwrap().trim().to_string();
    let (n, m) = planned.split_once(" of ").unwrap_or_else(|| panic!("{row}"));
    let (n, m): (usize, usize) = (n.parse().unwrap(), m.parse().unwrap());
    assert_eq!(m, 60, "2 s at 30 Hz: {row}");
    assert!(n > 0 && n <= m, "plans for the measured frames: {row}\n{log}");
    assert!(!row.contains("NaN"), "every column has figures: {row}");
}
