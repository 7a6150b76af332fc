//! Logging for nodes: `[LEVEL] [stamp] [node]: message` lines on stderr (the rclcpp console
//! format) and the same messages on `/rosout` once the node exists.
//!
//! Nodes log with the `tracing` macros. Events of the DDS stack (targets `rustdds`, `ros2_client`)
//! go to stderr at warn and above only, and never to `/rosout`: ros2-client's own rosout writer
//! emits a tracing event per message, which would otherwise loop.

use std::io::Write;
use std::sync::{Mutex, OnceLock};

use ros2_client::log::LogLevel as RosLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::Layer;

use crate::args::LogLevel;
use crate::clock::wall_now;

struct Sink {
    node_name: Mutex<String>,
    rosout: Mutex<Option<NodeLoggingHandle>>,
    level: Level,
    stdout_logs: bool,
    rosout_logs: bool,
}

static SINK: OnceLock<Sink> = OnceLock::new();

fn to_tracing(level: LogLevel) -> Level {
    match level {
        LogLevel::Debug => Level::DEBUG,
        LogLevel::Info => Level::INFO,
        LogLevel::Warn => Level::WARN,
        LogLevel::Error | LogLevel::Fatal => Level::ERROR,
    }
}

/// Install the process-wide logger (once; later calls only rename the node).
pub fn init(node_name: &str, level: LogLevel, stdout_logs: bool, rosout_logs: bool) {
    let sink = SINK.get_or_init(|| Sink {
        node_name: Mutex::new(node_name.to_string()),
        rosout: Mutex::new(None),
        level: to_tracing(level),
        stdout_logs,
        rosout_logs,
    });
    if let Ok(mut n) = sink.node_name.lock() {
        *n = node_name.to_string();
    }
    let subscriber = tracing_subscriber::registry().with(NodeLogLayer);
    let _ = tracing::subscriber::set_global_default(subscriber);
}

/// Start forwarding log messages to `/rosout` through the node's writer.
pub fn attach_rosout(handle: NodeLoggingHandle) {
    if let Some(sink) = SINK.get() {
        if let Ok(mut r) = sink.rosout.lock() {
            *r = Some(handle);
        }
    }
}

struct NodeLogLayer;

fn is_dds_stack(target: &str) -> bool {
    target.starts_with("rustdds") || target.starts_with("ros2_client")
}

/// ros2-client repeats every message it writes to /rosout as a tracing event of this target.
const ROSOUT_ECHO_TARGET: &str = "ros2_client::rosout";

impl<S: Subscriber> Layer<S> for NodeLogLayer {
    fn enabled(&self, meta: &Metadata<'_>, _ctx: Context<'_, S>) -> bool {
        let Some(sink) = SINK.get() else { return false };
        if meta.target() == ROSOUT_ECHO_TARGET {
            return false;
        }
        if is_dds_stack(meta.target()) {
            return *meta.level() <= Level::WARN;
        }
        *meta.level() <= sink.level
    }

    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let Some(sink) = SINK.get() else { return };
        let meta = event.metadata();
        let mut visitor = MessageVisitor(String::new());
        event.record(&mut visitor);
        // One event, one line: multi-line error texts are joined.
        let message = visitor.0.trim_end().replace('\n', " | ");
        let node = sink.node_name.lock().map(|n| n.clone()).unwrap_or_default();
        let stamp = wall_now();
        if sink.stdout_logs {
            let label = match *meta.level() {
                Level::ERROR => "ERROR",
                Level::WARN => "WARN",
                Level::INFO => "INFO",
                Level::DEBUG => "DEBUG",
                Level::TRACE => "TRACE",
            };
            let origin = if is_dds_stack(meta.target()) { format!("{node}.{}", meta.target()) } else { node.clone() };
            let line = format!("[{label}] [{}.{:09}] [{origin}]: {message}\n", stamp.sec, stamp.nanosec);
            let _ = std::io::stderr().lock().write_all(line.as_bytes());
        }
        if sink.rosout_logs && !is_dds_stack(meta.target()) {
            if let Ok(guard) = sink.rosout.lock() {
                if let Some(handle) = guard.as_ref() {
                    let level = match *meta.level() {
                        Level::ERROR => RosLevel::Error,
                        Level::WARN => RosLevel::Warn,
                        Level::INFO => RosLevel::Info,
                        _ => RosLevel::Debug,
                    };
                    let time = ros2_client::builtin_interfaces::Time::from_nanos(stamp.to_nanos());
                    handle.rosout_raw(
                        time,
                        level,
                        &node,
                        &message,
                        meta.file().unwrap_or(""),
                        meta.module_path().unwrap_or(""),
                        meta.line().unwrap_or(0),
                    );
                }
            }
        }
    }
}

struct MessageVisitor(String);

impl Visit for MessageVisitor {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        } else {
            self.0.push_str(&format!(" {}={value:?}", field.name()));
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0 = value.to_string();
        } else {
            self.0.push_str(&format!(" {}={value}", field.name()));
        }
    }
}

/// At most one message per period (wall time; it only paces log output, never a decision).
pub struct Throttle {
    period: std::time::Duration,
    last: Option<std::time::Instant>,
    suppressed: u64,
}

impl Throttle {
    pub fn new(period: std::time::Duration) -> Self {
        Throttle { period, last: None, suppressed: 0 }
    }

    /// Whether to log now; if so, with how many messages were held back since the last one.
    pub fn ready(&mut self) -> Option<u64> {
        let now = std::time::Instant::now();
        if self.last.is_some_and(|t| now.duration_since(t) < self.period) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.suppressed))
    }

    /// Log `message` as a warning when ready.
    pub fn warn(&mut self, message: impl std::fmt::Display) {
        if let Some(held) = self.ready() {
            if held > 0 {
                tracing::warn!("{message} ({held} more like it since the last report)");
            } else {
                tracing::warn!("{message}");
            }
        }
    }
}
