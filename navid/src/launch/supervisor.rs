//! Runs a launch config: one process per node, output prefixed with the node's label,
//! optional respawn, and a clean stop of everything (SIGINT, then SIGKILL after a grace
//! period) on Ctrl-C / SIGTERM or when a required node exits.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::{ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::process::Command;
use tokio::sync::mpsc;

use super::config::{LaunchConfig, LaunchNode};
use crate::executables::{locate, NotFound};

/// Time the nodes get to exit after SIGINT before they are killed.
pub const STOP_GRACE: Duration = Duration::from_secs(10);

#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error(transparent)]
    NotFound(#[from] NotFound),
    #[error("could not start {label} ({exe}): {source}")]
    Spawn { label: String, exe: PathBuf, source: std::io::Error },
}

/// How a launch ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Every node exited by itself; `failed` names those that exited with a non-zero status
    /// (label, how it exited).
    AllExited { failed: Vec<(String, String)> },
    /// A required node exited (`status`: how); the others were stopped.
    RequiredExited { label: String, status: String, success: bool },
    /// SIGINT or SIGTERM; every node was stopped.
    Signal(&'static str),
}

impl Outcome {
    pub fn exit_code(&self) -> u8 {
        match self {
            Outcome::AllExited { failed } if failed.is_empty() => 0,
            Outcome::RequiredExited { success: true, .. } => 0,
            Outcome::AllExited { .. } | Outcome::RequiredExited { .. } => 1,
            Outcome::Signal(_) => 130,
        }
    }
}

/// The launch's last line: which node ended it and how.
impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outcome::AllExited { failed } if failed.is_empty() => write!(f, "every node exited cleanly"),
            Outcome::AllExited { failed } => {
                let names: Vec<String> = failed.iter().map(|(label, how)| format!("{label} ({how})")).collect();
                write!(f, "every node exited; failed: {}", names.join(", "))
            }
            Outcome::RequiredExited { label, status, success: true } => {
                write!(f, "required node {label} finished ({status}); the others were stopped")
            }
            Outcome::RequiredExited { label, status, success: false } => {
                write!(f, "required node {label} failed ({status}); the others were stopped")
            }
            Outcome::Signal(name) => write!(f, "{name} received; every node was stopped"),
        }
    }
}

struct Exited {
    index: usize,
    status: Option<ExitStatus>,
    /// True when the node will not be started again.
    final_exit: bool,
}

/// Process ids of running nodes, so that a stop can reach them.
type Running = Arc<Mutex<BTreeMap<usize, u32>>>;

/// Where the nodes' output and the launch's own messages go.
#[derive(Clone, Default)]
pub enum Output {
    /// stdout/stderr, each line prefixed with the node's label.
    #[default]
    Terminal,
    /// One file for everything, prefixed the same way (`navid eval` keeps a log per run).
    File(Arc<Mutex<std::fs::File>>),
}

impl Output {
    fn write(&self, text: &str, is_stderr: bool) {
        let _ = match self {
            Output::Terminal if is_stderr => std::io::stderr().lock().write_all(text.as_bytes()),
            Output::Terminal => std::io::stdout().lock().write_all(text.as_bytes()),
            Output::File(f) => match f.lock() {
                Ok(mut f) => f.write_all(text.as_bytes()),
                Err(_) => Ok(()),
            },
        };
    }
}

pub async fn run(config: LaunchConfig) -> Result<Outcome, LaunchError> {
    run_with_output(config, Output::Terminal).await
}

pub async fn run_with_output(config: LaunchConfig, output: Output) -> Result<Outcome, LaunchError> {
    // Resolve every executable before starting anything.
    let mut exes = Vec::new();
    for node in &config.nodes {
        exes.push(locate(node.kind)?);
    }
    let running: Running = Arc::default();
    let stopping = Arc::new(AtomicBool::new(false));
    let (tx, mut rx) = mpsc::unbounded_channel::<Exited>();
    for (index, (node, exe)) in config.nodes.iter().zip(exes).enumerate() {
        let child = spawn(node, &exe, &config.env, &output)?;
        announce(&output, &node.label, &format!("started {} (pid {})", exe.display(), child.id().unwrap_or(0)));
        tokio::spawn(supervise(
            index,
            node.clone(),
            exe,
            config.env.clone(),
            child,
            Arc::clone(&running),
            Arc::clone(&stopping),
            tx.clone(),
            output.clone(),
        ));
    }
    drop(tx);

    let mut alive = config.nodes.len();
    let mut failed: Vec<(String, String)> = Vec::new();
    let signal = crate::launch::shutdown_signal();
    tokio::pin!(signal);
    let outcome = loop {
        tokio::select! {
            name = &mut signal => break Outcome::Signal(name),
            event = rx.recv() => {
                let Some(event) = event else { break Outcome::AllExited { failed } };
                let node = &config.nodes[event.index];
                let success = event.status.is_some_and(|s| s.success());
                let status = announce_exit(&output, &node.label, event.status);
                if event.final_exit {
                    alive -= 1;
                    if !success {
                        failed.push((node.label.clone(), status.clone()));
                    }
                }
                if node.required {
                    break Outcome::RequiredExited { label: node.label.clone(), status, success };
                }
                if alive == 0 {
                    break Outcome::AllExited { failed };
                }
            }
        }
    };
    stopping.store(true, Ordering::SeqCst);
    stop_all(&config, &running, &mut rx, &output).await;
    Ok(outcome)
}

fn spawn(
    node: &LaunchNode,
    exe: &PathBuf,
    env: &BTreeMap<String, String>,
    output: &Output,
) -> Result<tokio::process::Child, LaunchError> {
    let mut cmd = Command::new(exe);
    cmd.args(node.command_args())
        .envs(env)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        // Own process group: a terminal's Ctrl-C reaches only `navid launch`, which then stops
        // each node in order, and a stop also reaches whatever a node started.
        .process_group(0)
        .kill_on_drop(true);
    let mut child =
        cmd.spawn().map_err(|source| LaunchError::Spawn { label: node.label.clone(), exe: exe.clone(), source })?;
    if let Some(out) = child.stdout.take() {
        tokio::spawn(forward(node.label.clone(), out, false, output.clone()));
    }
    if let Some(err) = child.stderr.take() {
        tokio::spawn(forward(node.label.clone(), err, true, output.clone()));
    }
    Ok(child)
}

#[allow(clippy::too_many_arguments)]
async fn supervise(
    index: usize,
    node: LaunchNode,
    exe: PathBuf,
    env: BTreeMap<String, String>,
    mut child: tokio::process::Child,
    running: Running,
    stopping: Arc<AtomicBool>,
    tx: mpsc::UnboundedSender<Exited>,
    output: Output,
) {
    loop {
        if let (Some(pid), Ok(mut r)) = (child.id(), running.lock()) {
            r.insert(index, pid);
        }
        let status = child.wait().await.ok();
        let again = node.respawn && !node.required && !stopping.load(Ordering::SeqCst);
        // Sent under the lock: whoever sees the node gone from `running` finds its exit queued
        // (stop_all stops waiting once `running` is empty and then drains the queue).
        {
            let mut guard = running.lock();
            if let Ok(r) = guard.as_mut() {
                r.remove(&index);
            }
            let _ = tx.send(Exited { index, status, final_exit: !again });
        }
        if !again {
            return;
        }
        tokio::time::sleep(Duration::from_secs_f64(node.respawn_delay_s)).await;
        if stopping.load(Ordering::SeqCst) {
            return;
        }
        match spawn(&node, &exe, &env, &output) {
            Ok(c) => {
                announce(&output, &node.label, &format!("respawned (pid {})", c.id().unwrap_or(0)));
                child = c;
            }
            Err(e) => {
                announce(&output, &node.label, &format!("respawn failed: {e}"));
                let _ = tx.send(Exited { index, status: None, final_exit: true });
                return;
            }
        }
    }
}

/// SIGINT every running node's process group, wait up to [`STOP_GRACE`], then SIGKILL.
async fn stop_all(config: &LaunchConfig, running: &Running, rx: &mut mpsc::UnboundedReceiver<Exited>, output: &Output) {
    let signal_all = |sig: i32| {
        if let Ok(r) = running.lock() {
            for pid in r.values() {
                // SAFETY: kill(2) on a process group we created; no memory is involved.
                unsafe { libc::kill(-(*pid as i32), sig) };
            }
        }
    };
    signal_all(libc::SIGINT);
    let deadline = tokio::time::Instant::now() + STOP_GRACE;
    while running.lock().map(|r| !r.is_empty()).unwrap_or(false) {
        tokio::select! {
            event = rx.recv() => {
                let Some(event) = event else { break };
                announce_exit(output, &config.nodes[event.index].label, event.status);
            }
            _ = tokio::time::sleep_until(deadline) => {
                announce(output, "launch", &format!("nodes still running after {STOP_GRACE:?}: killing them"));
                signal_all(libc::SIGKILL);
                break;
            }
        }
    }
    // Exits queued while the loop saw `running` empty: every node's exit is announced.
    while let Ok(event) = rx.try_recv() {
        announce_exit(output, &config.nodes[event.index].label, event.status);
    }
}

async fn forward(label: String, stream: impl AsyncRead + Unpin, is_stderr: bool, output: Output) {
    let mut lines = BufReader::new(stream).lines();
    while let Ok(Some(line)) = lines.next_line().await {
        output.write(&format!("[{label}] {line}\n"), is_stderr);
    }
}

fn announce(output: &Output, label: &str, what: &str) {
    output.write(&format!("[launch] {label}: {what}\n"), true);
}

/// `[launch] <label>: exited (<how>)`; returns how.
fn announce_exit(output: &Output, label: &str, status: Option<ExitStatus>) -> String {
    let how = describe(status);
    announce(output, label, &format!("exited ({how})"));
    how
}

fn describe(status: Option<ExitStatus>) -> String {
    use std::os::unix::process::ExitStatusExt;
    match status {
        Some(s) => match (s.code(), s.signal()) {
            (Some(code), _) => format!("exit code {code}"),
            (None, Some(sig)) => format!("signal {sig}"),
            _ => "unknown status".into(),
        },
        None => "status unavailable".into(),
    }
}
