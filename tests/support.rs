//! Helpers for the end-to-end tests: locating the built executables, and starting them in a DDS
//! domain of their own that never leaves loopback.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The folder holding the workspace's executables for the profile these tests were built with.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>-<hash>
    exe.parent().and_then(Path::parent).expect("target/<profile>").to_path_buf()
}

/// Path of a workspace executable; panics with the build command when it is missing.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.is_file(),
        "{} is not built; run `cargo build --workspace --bins` first (scripts/test does)",
        path.display()
    );
    path
}

/// A command for `exe` restricted to loopback in `domain_id`, as every navid test must be.
pub fn ros_command(exe: &Path, domain_id: u16) -> Command {
    let mut cmd = Command::new(exe);
    cmd.env("ROS_DOMAIN_ID", domain_id.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("NAVID_BIN_DIR");
    cmd
}

/// The in-process equivalent of [`ros_command`]'s environment.
pub fn loopback_env(domain_id: u16) -> [(&'static str, String); 3] {
    [
        ("ROS_DOMAIN_ID", domain_id.to_string()),
        ("ROS_LOCALHOST_ONLY", "1".into()),
        ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST".into()),
    ]
}

/// Wait for a child with a deadline; kill it (and fail) if it outlives it.
pub fn wait_with_timeout(child: &mut std::process::Child, limit: Duration, what: &str) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Send a signal to a child process.
pub fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
}
