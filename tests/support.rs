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

/// The repository root (node parameters name bundled files relative to it).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).expect("tests/ has a parent")
}

/// Start the workspace node `exe` in `domain`, in the repository root, named after the
/// executable without `_node`, with `-p` for each of `params` (`name:=value`); stderr is kept
/// for [`stop_node`].
pub fn start_node(exe: &str, domain: u16, params: &[String]) -> std::process::Child {
    let mut cmd = ros_command(&bin(exe), domain);
    cmd.current_dir(repo_root()).arg("--ros-args").args(["-r", &format!("__node:={}", exe.trim_end_matches("_node"))]);
    for p in params {
        cmd.args(["-p", p]);
    }
    cmd.stderr(std::process::Stdio::piped()).spawn().unwrap_or_else(|e| panic!("{exe}: {e}"))
}

/// Stop a node started by [`start_node`] with SIGINT, as `ros2 run` would on Ctrl-C; fails the
/// test with its log unless it exits cleanly within 20 s. Returns its log.
pub fn stop_node(mut child: std::process::Child, what: &str) -> String {
    signal(&child, libc::SIGINT);
    let status = wait_with_timeout(&mut child, Duration::from_secs(20), what);
    let log = child.stderr.take().map(|e| std::io::read_to_string(e).unwrap_or_default()).unwrap_or_default();
    assert!(status.success(), "{what} failed:\n{log}");
    log
}

/// depth_node → costmap_node → planner_node (point goal in `map`) → controller_node, set up for
/// lockstep runs: reliable inputs, no dropped frames, each depth frame and plan waiting for the
/// odometry and grid of its own stamp, one command per plan (TwistStamped).
pub struct PlanningStack {
    nodes: Vec<(std::process::Child, &'static str)>,
}

impl PlanningStack {
    /// `image_transport`: `raw` or `compressed`; `depth_params`, `planner_params`,
    /// `controller_params`: more `depth_node`, `planner_node` and `controller_node` parameters.
    pub fn start(
        domain: u16,
        goal_in_map: [f64; 2],
        image_transport: &str,
        depth_params: &[&str],
        planner_params: &[&str],
        controller_params: &[&str],
    ) -> PlanningStack {
        let p = |s: &str| s.to_string();
        let transport = format!("image_transport:={image_transport}");
        let mut depth: Vec<String> = vec![transport.clone(), p("image_qos:=reliable"), p("drop_frames:=false")];
        depth.extend(depth_params.iter().map(|s| s.to_string()));
        let costmap = [p("depth_qos:=reliable"), p("drop_frames:=false"), p("pose_tolerance_s:=0.0")];
        let mut planner = vec![
            p("mode:=point_goal"),
            format!("point_goal:=[{}, {}]", goal_in_map[0], goal_in_map[1]),
            p("point_goal_frame:=map"),
            p("grid_sync:=exact"),
            transport,
            p("image_qos:=reliable"),
            p("drop_frames:=false"),
        ];
        planner.extend(planner_params.iter().map(|s| s.to_string()));
        let mut controller = vec![p("answer_plans:=true"), p("cmd_vel_type:=twist_stamped")];
        controller.extend(controller_params.iter().map(|s| s.to_string()));
        let nodes = vec![
            (start_node("depth_node", domain, &depth), "depth_node"),
            (start_node("costmap_node", domain, &costmap), "costmap_node"),
            (start_node("planner_node", domain, &planner), "planner_node"),
            (start_node("controller_node", domain, &controller), "controller_node"),
        ];
        PlanningStack { nodes }
    }

    /// Stop from the controller back to the depth node; their logs, joined.
    pub fn stop(self) -> String {
        let logs: Vec<String> = self.nodes.into_iter().rev().map(|(child, name)| stop_node(child, name)).collect();
        logs.join("\n")
    }
}
