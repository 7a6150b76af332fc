//! A running navid node: parsed `--ros-args`, loaded parameters, the DDS node with its spinner,
//! name resolution for topics, node time, logging and shutdown on SIGINT/SIGTERM.

use std::future::Future;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use navid_msgs::builtin_interfaces::Time;
use navid_msgs::rosgraph_msgs;
use navid_msgs::RosMessage;
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, Publisher, QosProfile, Subscription};
use tokio::sync::watch;

use crate::args::{split_ros_args, ArgsError, LogLevel, RosArgs};
use crate::clock::Clock;
use crate::context::{create_context, ContextError, DdsEnvironment};
use crate::names::{self, NameError};
use crate::params::{self, LoadedParameters, NodeParameters, ParamError};
use crate::{logging, qos};

/// Exit code of a node that could not start because of its configuration (bad parameter,
/// malformed params file, bad `--ros-args`).
pub const EXIT_CONFIG: u8 = 2;

/// How long a node has to finish its work after SIGINT/SIGTERM before it is abandoned.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(10);

#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Args(#[from] ArgsError),
    #[error(transparent)]
    Name(#[from] NameError),
    #[error(transparent)]
    Params(#[from] ParamError),
    #[error(transparent)]
    Context(#[from] ContextError),
    #[error("could not create the node: {0}")]
    Node(String),
}

#[derive(Debug, thiserror::Error)]
pub enum TopicError {
    #[error(transparent)]
    Name(#[from] NameError),
    #[error("topic {topic}: {reason}")]
    Dds { topic: String, reason: String },
}

/// A started node. `P` is its parameter struct.
pub struct RosNode<P> {
    node: ros2_client::Node,
    context: ros2_client::Context,
    /// DDS publisher and subscriber for raw topics, made on first use.
    raw_endpoints: Option<(rustdds::Publisher, rustdds::Subscriber)>,
    name: String,
    namespace: String,
    ros_args: RosArgs,
    params: LoadedParameters<P>,
    clock: Clock,
    own_args: Vec<String>,
    shutdown: watch::Receiver<bool>,
}

/// What `start` needs besides argv.
pub struct StartOptions {
    pub default_name: String,
    /// Fed by the signal handler of [`run_node`]; `true` asks the node to stop.
    pub shutdown: watch::Receiver<bool>,
    /// Domain and loopback settings; `None` reads ROS 2's environment variables.
    pub dds: Option<DdsEnvironment>,
}

impl StartOptions {
    /// Options for a node run in-process (tests, tools): never asked to shut down.
    pub fn in_process(default_name: &str, dds: DdsEnvironment) -> Self {
        let (tx, rx) = watch::channel(false);
        // Keep the sender alive for the life of the process so `changed()` never errors.
        std::mem::forget(tx);
        StartOptions { default_name: default_name.to_string(), shutdown: rx, dds: Some(dds) }
    }
}

impl<P: NodeParameters> RosNode<P> {
    /// Start a node from `argv` (program arguments, without the program name). Must be called
    /// inside a tokio runtime: the DDS spinner is spawned on it.
    pub fn start(argv: Vec<String>, opts: StartOptions) -> Result<Self, StartError> {
        let (own_args, ros_args) = split_ros_args(argv)?;
        let name = ros_args.node_name.clone().unwrap_or(opts.default_name);
        names::validate(&name)?;
        if name.contains('/') || name.starts_with('~') {
            return Err(NameError::Invalid { name, reason: "a node name is a single token" }.into());
        }
        let namespace = names::normalize_namespace(ros_args.namespace.as_deref().unwrap_or("/"))?;
        let fqn = if namespace == "/" { format!("/{name}") } else { format!("{namespace}/{name}") };
        logging::init(&name, ros_args.log_level.unwrap_or(LogLevel::Info), ros_args.stdout_logs, ros_args.rosout_logs);

        let params = params::load::<P>(&fqn, &ros_args.params_files, &ros_args.params)?;
        let dds_env = match opts.dds {
            Some(env) => env,
            None => DdsEnvironment::from_env()?,
        };
        let context = create_context(&dds_env)?;

        // Parameters are read once at start-up; `ros2 param set` is refused with a reason.
        let started = Arc::new(AtomicBool::new(false));
        let started_check = Arc::clone(&started);
        let mut options = NodeOptions::new()
            .enable_rosout(ros_args.rosout_logs)
            .start_parameter_services(true)
            .parameter_validator(Box::new(move |name, _value| {
                if started_check.load(Ordering::SeqCst) {
                    Err(format!(
                        "navid reads '{name}' at start-up; restart the node with -p {name}:=... or --params-file"
                    ))
                } else {
                    Ok(())
                }
            }));
        for (key, value) in &params.flat {
            options = options.declare_parameter(key, params::to_ros_value(value));
        }
        let node_name = NodeName::new(&namespace, &name).map_err(|e| StartError::Node(format!("{e:?}")))?;
        let mut node = context.new_node(node_name, options).map_err(|e| StartError::Node(e.to_string()))?;
        let dds_context = context.clone();
        started.store(true, Ordering::SeqCst);
        // The spinner serves discovery, `ros2 node list` and the parameter services: start it
        // right after the node.
        let spinner = node.spinner().map_err(|e| StartError::Node(e.to_string()))?;
        tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                tracing::error!("DDS spinner stopped: {e}");
            }
        });
        logging::attach_rosout(node.logging_handle());

        let clock = if params.use_sim_time { Clock::simulated() } else { Clock::wall() };
        let mut started_node = RosNode {
            node,
            context: dds_context,
            raw_endpoints: None,
            name,
            namespace,
            ros_args,
            params,
            clock,
            own_args,
            shutdown: opts.shutdown,
        };
        if started_node.clock.is_simulated() {
            started_node.follow_clock().map_err(|e| StartError::Node(e.to_string()))?;
        }
        tracing::debug!(
            "started in domain {} ({}), parameters: {}",
            dds_env.domain_id,
            if dds_env.localhost_only { "localhost only" } else { "all interfaces" },
            started_node.parameters_summary()
        );
        Ok(started_node)
    }

    /// Subscribe `/clock` (rosgraph_msgs/Clock) and feed the node clock from it.
    fn follow_clock(&mut self) -> Result<(), TopicError> {
        let sub = self.subscription::<rosgraph_msgs::Clock>("/clock", &qos::clock())?;
        let clock = self.clock.clone();
        tokio::spawn(async move {
            let stream = sub.async_stream();
            futures::pin_mut!(stream);
            while let Some(item) = stream.next().await {
                match item {
                    Ok((msg, _)) => clock.set_sim_time(msg.clock),
                    Err(e) => tracing::warn!("dropped a malformed /clock message: {e}"),
                }
            }
        });
        Ok(())
    }

    pub fn params(&self) -> &P {
        &self.params.values
    }
}

impl<P> RosNode<P> {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    pub fn fully_qualified_name(&self) -> String {
        self.node.fully_qualified_name()
    }

    /// Program arguments outside the `--ros-args` section.
    pub fn own_args(&self) -> &[String] {
        &self.own_args
    }

    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    pub fn now(&self) -> Time {
        self.clock.now()
    }

    /// Every parameter as `key=value`, sorted (what the node logs at start).
    pub fn parameters_summary(&self) -> String {
        self.params.flat.iter().map(|(k, v)| format!("{k}={}", params::show(v))).collect::<Vec<_>>().join(" ")
    }

    /// The absolute name a topic `name` (relative, `~/private` or absolute) resolves to.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        names::resolve_topic(name, &self.namespace, &self.name, &self.ros_args.remaps)
    }

    fn topic<T: RosMessage>(
        &self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<(String, ros2_client::dds::rustdds::Topic), TopicError> {
        let resolved = self.resolve(name)?;
        let dds = |reason: String| TopicError::Dds { topic: resolved.clone(), reason };
        let ros_name = Name::parse(&resolved).map_err(|e| dds(format!("{e:?}")))?;
        let topic = self
            .node
            .create_topic(&ros_name, MessageTypeName::new(T::PACKAGE, T::NAME), qos)
            .map_err(|e| dds(e.to_string()))?;
        Ok((resolved, topic))
    }

    pub fn publisher<T: RosMessage>(&mut self, name: &str, qos: &QosProfile) -> Result<Publisher<T>, TopicError> {
        let (resolved, topic) = self.topic::<T>(name, qos)?;
        self.node
            .create_publisher(&topic, Some(qos.clone()))
            .map_err(|e| TopicError::Dds { topic: resolved, reason: e.to_string() })
    }

    pub fn subscription<T: RosMessage>(&mut self, name: &str, qos: &QosProfile) -> Result<Subscription<T>, TopicError> {
        let (resolved, topic) = self.topic::<T>(name, qos)?;
        self.node
            .create_subscription(&topic, Some(qos.clone()))
            .map_err(|e| TopicError::Dds { topic: resolved, reason: e.to_string() })
    }

    fn raw_endpoints(&mut self) -> Result<&(rustdds::Publisher, rustdds::Subscriber), TopicError> {
        if self.raw_endpoints.is_none() {
            let dp = self.context.domain_participant();
            let qos = rustdds::QosPolicyBuilder::new().build();
            let err = |e: String| TopicError::Dds { topic: "(raw endpoints)".into(), reason: e };
            let publisher = dp.create_publisher(&qos).map_err(|e| err(e.to_string()))?;
            let subscriber = dp.create_subscriber(&qos).map_err(|e| err(e.to_string()))?;
            self.raw_endpoints = Some((publisher, subscriber));
        }
        Ok(self.raw_endpoints.as_ref().expect("just created"))
    }

    fn raw_topic(&self, name: &str, ros_type: &str, qos: &QosProfile) -> Result<(String, rustdds::Topic), TopicError> {
        let resolved = self.resolve(name)?;
        let dds_name = format!("rt{resolved}");
        let topic = self
            .context
            .domain_participant()
            .create_topic(
                dds_name,
                crate::raw::dds_type_name(ros_type),
                &rustdds::QosPolicies::from(qos),
                rustdds::TopicKind::NoKey,
            )
            .map_err(|e| TopicError::Dds { topic: resolved.clone(), reason: e.to_string() })?;
        Ok((resolved, topic))
    }

    /// A writer of raw CDR on `name`, announced as `ros_type` (`pkg/msg/Name`), any type.
    /// Raw endpoints are DDS entities of this process but not listed under the node in
    /// `ros2 node info` (ros2-client keeps that list private); `ros2 topic info` shows them.
    pub fn raw_publisher(
        &mut self,
        name: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<crate::raw::RawWriter, TopicError> {
        let (resolved, topic) = self.raw_topic(name, ros_type, qos)?;
        let (publisher, _) = self.raw_endpoints()?;
        publisher
            .create_datawriter_no_key::<crate::raw::RawPayload, crate::raw::RawAdapter>(
                &topic,
                Some(rustdds::QosPolicies::from(qos)),
            )
            .map_err(|e| TopicError::Dds { topic: resolved, reason: e.to_string() })
    }

    /// A reader of raw CDR on `name` of type `ros_type` (see [`RosNode::raw_publisher`]).
    pub fn raw_subscription(
        &mut self,
        name: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<crate::raw::RawReader, TopicError> {
        let (resolved, topic) = self.raw_topic(name, ros_type, qos)?;
        let (_, subscriber) = self.raw_endpoints()?;
        subscriber
            .create_simple_datareader_no_key::<crate::raw::RawPayload, crate::raw::RawAdapter>(
                &topic,
                Some(rustdds::QosPolicies::from(qos)),
            )
            .map_err(|e| TopicError::Dds { topic: resolved, reason: e.to_string() })
    }

    /// Remote publishers seen on the DDS network, with the QoS they offer.
    pub fn discovered_publishers(&self) -> Vec<DiscoveredPublisher> {
        use rustdds::policy::{Durability, Reliability};
        let mut out: Vec<DiscoveredPublisher> = self
            .context
            .domain_participant()
            .discovered_writers()
            .into_iter()
            .filter_map(|w| {
                let data = w.publication_topic_data;
                let topic = data.topic_name.strip_prefix("rt")?.to_string();
                Some(DiscoveredPublisher {
                    ros_type: ros_type_name(&data.type_name)?,
                    topic,
                    reliable: matches!(data.reliability, Some(Reliability::Reliable { .. })),
                    transient_local: matches!(data.durability, Some(Durability::TransientLocal)),
                })
            })
            .collect();
        out.sort_by(|a, b| (&a.topic, &a.ros_type).cmp(&(&b.topic, &b.ros_type)));
        out
    }

    /// The underlying ros2-client node, for what navid_ros does not wrap.
    pub fn inner(&mut self) -> &mut ros2_client::Node {
        &mut self.node
    }

    /// A handle that tells when SIGINT or SIGTERM arrived: the node should finish and return.
    pub fn shutdown(&self) -> Shutdown {
        Shutdown(self.shutdown.clone())
    }

    pub fn is_shutting_down(&self) -> bool {
        *self.shutdown.borrow()
    }
}

/// A publisher another participant announced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiscoveredPublisher {
    pub topic: String,
    pub ros_type: String,
    pub reliable: bool,
    pub transient_local: bool,
}

/// `sensor_msgs::msg::dds_::Image_` → `sensor_msgs/msg/Image`.
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => Some(format!("{pkg}/{kind}/{}", name.strip_suffix('_').unwrap_or(name))),
        _ => None,
    }
}

/// Shutdown requests of a node (SIGINT/SIGTERM). Cheap to clone.
#[derive(Clone, Debug)]
pub struct Shutdown(watch::Receiver<bool>);

impl Shutdown {
    /// Resolves once shutdown is requested, at once if it already was. Each call is a new,
    /// cancel-safe future, so it can sit in a `select!` inside a loop.
    pub async fn wait(&mut self) {
        while !*self.0.borrow_and_update() {
            if self.0.changed().await.is_err() {
                // The signal handler is gone: no request can come any more.
                return std::future::pending().await;
            }
        }
    }

    pub fn is_requested(&self) -> bool {
        *self.0.borrow()
    }
}

/// Run a node binary: parse argv, start the node (a configuration error prints one line and
/// exits 2), run `body` on a multi-thread tokio runtime, and stop cleanly on SIGINT/SIGTERM.
///
/// `body` should return soon after [`RosNode::shutdown`] reports a request; an error it returns
/// is printed with its causes and the exit code is 1.
pub fn run_node<P, F, Fut, E>(default_name: &str, body: F) -> ExitCode
where
    P: NodeParameters + Send + 'static,
    F: FnOnce(RosNode<P>) -> Fut,
    Fut: Future<Output = Result<(), E>>,
    E: std::fmt::Display,
{
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("[FATAL] [{default_name}]: could not start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    runtime.block_on(async move {
        let (tx, rx) = watch::channel(false);
        let node = match RosNode::<P>::start(
            argv,
            StartOptions { default_name: default_name.to_string(), shutdown: rx, dds: None },
        ) {
            Ok(node) => node,
            Err(e) => {
                eprintln!("[FATAL] [{default_name}]: {e}");
                return ExitCode::from(EXIT_CONFIG);
            }
        };
        let name = node.name().to_string();
        let signals = tokio::spawn(async move {
            let signal = crate::signals::shutdown_signal().await;
            tracing::info!("{signal} received, shutting down");
            let _ = tx.send(true);
        });
        let body = body(node);
        futures::pin_mut!(body);
        let result = tokio::select! {
            r = &mut body => r,
            _ = async {
                // After a signal, give the body SHUTDOWN_GRACE to return by itself.
                while !signals.is_finished() { tokio::time::sleep(Duration::from_millis(50)).await; }
                tokio::time::sleep(SHUTDOWN_GRACE).await;
            } => {
                eprintln!("[ERROR] [{name}]: did not stop within {SHUTDOWN_GRACE:?} of the shutdown signal");
                return ExitCode::FAILURE;
            }
        };
        match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("[ERROR] [{name}]: {e:#}");
                ExitCode::FAILURE
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn shutdown_wait_can_be_awaited_again_after_the_request() {
        let (tx, rx) = watch::channel(false);
        let mut shutdown = Shutdown(rx);
        assert!(!shutdown.is_requested());
        let pending = tokio::time::timeout(Duration::from_millis(50), shutdown.wait()).await;
        assert!(pending.is_err(), "no request yet");
        tx.send(true).unwrap();
        for _ in 0..3 {
            tokio::time::timeout(Duration::from_millis(50), shutdown.wait()).await.expect("resolves every time");
        }
        assert!(shutdown.is_requested());
    }
}
