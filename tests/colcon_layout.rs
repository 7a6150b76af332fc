//! `colcon build` (colcon-ros-cargo) installs every node package in the layout `ros2 run` uses:
//! `install/<pkg>/lib/<pkg>/<executable>` and the ament index marker of the package.
//!
//! Needs the PyPI packages colcon-core, colcon-cargo, colcon-ros-cargo and cargo-ament-build
//! (`.ci/run` installs them). Without colcon on PATH the test is skipped, except in CI
//! (`CI=true`), where a missing colcon is a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

use navid_e2e::ros_command;

/// `(package, executables)` of every ament_cargo package under nodes/, read from its files.
fn node_packages(repo: &Path) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(repo.join("nodes")).unwrap() {
        let dir = entry.unwrap().path();
        let Ok(xml) = std::fs::read_to_string(dir.join("package.xml")) else { continue };
        let cargo = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        let name = between(&xml, "<name>", "</name>");
        assert!(xml.contains("<package format=\"3\">"), "{}: package.xml must be format 3", dir.display());
        assert!(
            xml.contains("<build_type>ament_cargo</build_type>"),
            "{}: build_type must be ament_cargo",
            dir.display()
        );
        assert!(
            cargo.contains(&format!("name = \"{name}\"")),
            "{}: crate and package must share the name {name}",
            dir.display()
        );
        let exes =
            cargo.split("[[bin]]").skip(1).map(|section| between(section, "name = \"", "\"")).collect::<Vec<_>>();
        assert!(!exes.is_empty(), "{name} declares no [[bin]]");
        out.push((name, exes));
    }
    out.sort();
    out
}

fn between(text: &str, start: &str, end: &str) -> String {
    let from = text.find(start).map(|i| i + start.len()).expect(start);
    let to = text[from..].find(end).expect(end) + from;
    text[from..to].trim().to_string()
}

/// colcon-ros-cargo gives each package `--target-dir <build-base>/<pkg>`, so every node package
/// would compile all its dependencies again. Point each package's folder at the cargo target
/// folder this test suite was built in: navid_workspace_hack gives every package's standalone
/// build the workspace's feature set (scripts/test checks that), so colcon reuses the suite's
/// artifacts instead of compiling the dependency tree once per package.
fn share_the_suites_cargo_target(build_base: &Path, packages: &[(String, Vec<String>)]) {
    let target = suite_target_dir();
    std::fs::create_dir_all(build_base).unwrap();
    for (package, _) in packages {
        std::os::unix::fs::symlink(&target, build_base.join(package)).unwrap();
    }
}

/// The cargo target folder of this test executable (`<target>/<profile>/deps/<test>`).
fn suite_target_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.ancestors().nth(3).expect("test executable under <target>/<profile>/deps").to_path_buf()
}

#[test]
fn colcon_installs_every_node_where_ros2_run_finds_it() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    let packages = node_packages(&repo);
    assert!(!packages.is_empty());
    if Command::new("colcon").arg("--help").output().is_err() {
        assert!(std::env::var("CI").is_err(), "colcon is not installed, and CI=true requires this test to run");
        eprintln!(
            "colcon not on PATH: skipping (pip install colcon-core colcon-cargo colcon-ros-cargo cargo-ament-build)"
        );
        return;
    }
    // colcon-ros-cargo writes .cargo/config.toml into its working folder: use a scratch one.
    let scratch = tempfile::tempdir().unwrap();
    let build_base = scratch.path().join("build");
    share_the_suites_cargo_target(&build_base, &packages);
    // scripts/colcon: colcon with a line limit that fits the workspace's `cargo metadata`.
    let out = Command::new("python3")
        .arg(repo.join("scripts/colcon"))
        .current_dir(scratch.path())
        // Sequential: the packages share one cargo target folder, which cargo locks.
        .args([
            "--log-base",
            "log",
            "build",
            "--executor",
            "sequential",
            "--event-handlers",
            "console_direct-",
            "--base-paths",
        ])
        .arg(repo.join("nodes"))
        .arg("--build-base")
        .arg(&build_base)
        .args(["--install-base", "install"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "colcon build failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );

    let install = scratch.path().join("install");
    for (package, exes) in &packages {
        let marker = install.join(package).join("share/ament_index/resource_index/packages").join(package);
        assert!(marker.is_file(), "missing ament index marker {}", marker.display());
        assert!(install.join(package).join("share").join(package).join("package.xml").is_file());
        for exe in exes {
            let path = install.join(package).join("lib").join(package).join(exe);
            assert!(path.is_file(), "missing {}", path.display());
            // The installed binary runs: a bad parameter is reported with exit code 2.
            let run = ros_command(&path, 20).args(["--ros-args", "-p", "no_such_parameter:=1"]).output().unwrap();
            assert_eq!(run.status.code(), Some(2), "{}: {}", path.display(), String::from_utf8_lossy(&run.stderr));
        }
    }
}
