//! `navid bench all --quick` runs every benchmark and writes one Markdown report. Only its shape
//! is checked here — every stage the report promises has a row with figures, at both camera
//! sizes — never the figures themselves: the machines are shared and noisy.

use std::process::Command;

use navid_e2e::{bin, bin_dir, repo_root};

/// The p50 cell of the summary row for `stage` at `input`, as a number of milliseconds.
fn p50_ms(report: &str, stage: &str, input: &str) -> f64 {
    let row = report
        .lines()
        .find(|l| l.starts_with(&format!("| {stage} | {input} |")))
        .unwrap_or_else(|| panic!("no row for {stage} at {input}:\n{report}"));
    let cell = row.split('|').nth(3).unwrap().trim();
    cell.strip_suffix(" ms").and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("not a time: {row}"))
}

#[test]
fn the_report_has_every_stage_at_both_sizes_and_every_throughput() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.md");
    let out = Command::new(bin("navid"))
        .current_dir(repo_root())
        .env("NAVID_BIN_DIR", bin_dir())
        .args(["bench", "all", "--quick", "--domain-id", "200", "--out"])
        .arg(&path)
        .output()
        .unwrap();
    let log = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{log}");
    let report = std::fs::read_to_string(&path).unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim_end(), report.trim_end(), "what it prints is what it writes");
    assert!(report.contains("- Machine: ") && report.contains("- Command: `navid bench all --quick"), "{report}");
    for size in ["160x120", "640x480"] {
        for stage in
            ["image decode (JPEG)", "depth (160x120 network input)", "TSDF integration", "cost grid (240x240 cells)"]
        {
            assert!(p50_ms(&report, stage, size) >= 0.0);
        }
        let camera = format!("{size} at 30 Hz");
        assert!(p50_ms(&report, "camera → /plan (end to end, node processes)", &camera) > 0.0);
        let rate = report
            .lines()
            .find(|l| l.starts_with(&format!("| /plan frequency | {size} camera at 30 Hz |")))
            .unwrap_or_else(|| panic!("no /plan rate at {size}:\n{report}"));
        assert!(rate.contains(" of 60 frames planned"), "2 s at 30 Hz: {rate}");
    }
    for stage in ["encoders", "guided sampling", "selection", "cycle"] {
        for mode in ["image goal", "point goal"] {
            assert!(p50_ms(&report, &format!("{stage} ({mode})"), "96x96 policy input") >= 0.0);
        }
    }
    assert!(p50_ms(&report, "control (one controller tick)", "a plan") >= 0.0);
    for size in ["160x120", "640x480", "1280x720"] {
        assert!(report.contains(&format!("| DDS images, two processes, reliable | {size} rgb8 |")), "{report}");
    }
    assert!(report.contains("| MCAP read (replay) | 640x480 rgb8 sensor_msgs/Image |"), "{report}");
    assert!(!report.contains("NaN"), "every figure is a number:\n{report}");
    for section in [
        "Perception",
        "Planner (image_goal)",
        "Planner (point_goal)",
        "Camera → /plan",
        "DDS image transport",
        "MCAP logs",
    ] {
        assert!(report.contains(&format!("\n### {section}\n")), "section {section}:\n{report}");
    }
}
