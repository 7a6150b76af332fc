//! /diagnostics for nodes that process frames on a worker thread: the worker reports results,
//! problems (logged at most once a second) and its latest status; the DDS loop publishes the
//! status periodically as `diagnostic_msgs/DiagnosticArray`.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use navid_msgs::builtin_interfaces::Time;
use navid_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use navid_msgs::std_msgs::Header;
use ros2_client::Publisher;

use crate::frame_queue::FrameQueue;
use crate::logging::Throttle;
use crate::node::{RosNode, TopicError};
use crate::qos;

/// What a worker sends back to its node's DDS loop.
pub enum WorkerOutput<T> {
    /// Something to publish.
    Result(Box<T>),
    /// A frame that could not be used, and why.
    Problem(String),
    Status(DiagnosticStatus),
}

/// Input frames a node could not use, counted by reason: a short, stable snake_case name per
/// kind of problem (`no_pose`, `encoding`, …), so a dashboard can tell a missing transform from
/// a malformed image without parsing the log.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RejectionCounts(BTreeMap<&'static str, u64>);

impl RejectionCounts {
    pub fn add(&mut self, reason: &'static str) {
        *self.0.entry(reason).or_default() += 1;
    }

    pub fn total(&self) -> u64 {
        self.0.values().sum()
    }

    pub fn get(&self, reason: &str) -> u64 {
        self.0.get(reason).copied().unwrap_or(0)
    }

    /// `<prefix>.<reason>` for every reason seen, in name order (after the total the node
    /// reports as `<prefix>`).
    pub fn key_values(&self, prefix: &str) -> Vec<KeyValue> {
        self.0.iter().map(|(reason, n)| KeyValue::new(format!("{prefix}.{reason}"), n)).collect()
    }
}

pub struct StatusPublisher {
    publisher: Publisher<DiagnosticArray>,
    latest: Option<DiagnosticStatus>,
    problems: Throttle,
}

impl StatusPublisher {
    pub fn new<P>(node: &mut RosNode<P>) -> Result<Self, TopicError> {
        Ok(StatusPublisher {
            publisher: node.publisher::<DiagnosticArray>("/diagnostics", &qos::reliable(10))?,
            latest: None,
            problems: Throttle::new(Duration::from_secs(1)),
        })
    }

    /// Take a worker output: a result is handed back, the rest is kept or logged.
    pub fn take<T>(&mut self, out: WorkerOutput<T>) -> Option<T> {
        match out {
            WorkerOutput::Result(r) => return Some(*r),
            WorkerOutput::Problem(why) => self.problems.warn(why),
            WorkerOutput::Status(s) => self.latest = Some(s),
        }
        None
    }

    /// Publish the latest status (best effort: diagnostics never stop a node).
    pub fn publish(&self, now: Time) {
        if let Some(s) = &self.latest {
            let msg = DiagnosticArray { header: Header::new(now, ""), status: vec![s.clone()] };
            let _ = self.publisher.publish(msg);
        }
    }
}

/// A node's processing thread: what it does with each queued item, and its status.
pub trait FrameWorker {
    type Frame;
    type Other;
    type Output;
    /// Outputs for one item (none, one, or several when held frames are released).
    fn handle(&mut self, item: crate::frame_queue::Item<Self::Frame, Self::Other>) -> Vec<WorkerOutput<Self::Output>>;
    fn status(&self, dropped: u64) -> DiagnosticStatus;
}

/// Run `worker` on `queue` until the queue is closed and drained (or `send` reports that nobody
/// listens). After each item, and at least every 200 ms, it sends the worker's status.
pub fn run_worker<W: FrameWorker>(
    mut worker: W,
    queue: &crate::frame_queue::FrameQueue<W::Frame, W::Other>,
    mut send: impl FnMut(WorkerOutput<W::Output>) -> bool,
) {
    loop {
        let outputs = match queue.pop(Duration::from_millis(200)) {
            Some(item) => worker.handle(item),
            None if queue.is_closed() => return,
            None => Vec::new(),
        };
        if !send(WorkerOutput::Status(worker.status(queue.dropped()))) {
            return;
        }
        for o in outputs {
            if !send(o) {
                return;
            }
        }
    }
}

/// A [`FrameWorker`] on its own thread, fed by a frame queue, reporting over a channel the
/// node's async loop reads.
pub struct WorkerThread<W: FrameWorker> {
    name: String,
    queue: Arc<FrameQueue<W::Frame, W::Other>>,
    outputs: tokio::sync::mpsc::UnboundedReceiver<WorkerOutput<W::Output>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The worker thread ended while its node still ran (a panic): the node must exit non-zero
/// rather than live on publishing nothing.
#[derive(Debug, thiserror::Error)]
#[error("the {name} worker thread stopped: {why}")]
pub struct WorkerStopped {
    pub name: String,
    pub why: String,
}

/// How long [`WorkerThread::finish`] waits for the worker to drain its queue at shutdown.
pub const FINISH_WAIT: Duration = Duration::from_secs(5);

/// The text of a panic payload (`&*payload` of what `catch_unwind` or `join` returns).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".into()
    }
}

impl<W> WorkerThread<W>
where
    W: FrameWorker + Send + 'static,
    W::Frame: Send + 'static,
    W::Other: Send + 'static,
    W::Output: Send + 'static,
{
    /// Start `worker` on a thread named `name`; `drop_frames` as for [`FrameQueue::new`].
    pub fn spawn(name: &str, worker: W, drop_frames: bool) -> std::io::Result<Self> {
        let queue = Arc::new(FrameQueue::new(drop_frames));
        let (tx, outputs) = tokio::sync::mpsc::unbounded_channel();
        let thread = {
            let queue = queue.clone();
            std::thread::Builder::new()
                .name(name.into())
                .spawn(move || run_worker(worker, &queue, |o| tx.send(o).is_ok()))?
        };
        Ok(WorkerThread { name: name.into(), queue, outputs, thread: Some(thread) })
    }

    /// The worker's input (shared, so the loop can feed it while awaiting [`Self::next`]).
    pub fn queue(&self) -> Arc<FrameQueue<W::Frame, W::Other>> {
        self.queue.clone()
    }

    /// The next output, or why the worker stopped (it only stops on its own by panicking:
    /// until [`Self::finish`] closes the queue it waits for more).
    pub async fn next(&mut self) -> Result<WorkerOutput<W::Output>, WorkerStopped> {
        match self.outputs.recv().await {
            Some(out) => Ok(out),
            None => Err(self.stopped()),
        }
    }

    fn stopped(&mut self) -> WorkerStopped {
        // The channel closes as the thread unwinds, so the join returns at once.
        let why = match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Err(panic)) => format!("panicked: {}", panic_message(panic.as_ref())),
            Some(Ok(())) => "it returned while the node was running".into(),
            None => "it had already stopped".into(),
        };
        WorkerStopped { name: self.name.clone(), why }
    }

    /// Stop after the items already queued and return the results still unpublished: nothing
    /// the worker was given is lost at shutdown. A worker still busy after [`FINISH_WAIT`] is
    /// left behind (it ends with the process), so shutdown never hangs on it.
    pub fn finish(mut self) -> Vec<W::Output> {
        self.queue.close();
        if let Some(thread) = self.thread.take() {
            let deadline = std::time::Instant::now() + FINISH_WAIT;
            while !thread.is_finished() && std::time::Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            if thread.is_finished() {
                if let Err(panic) = thread.join() {
                    tracing::error!("the {} worker thread panicked: {}", self.name, panic_message(panic.as_ref()));
                }
            } else {
                tracing::error!("the {} worker thread did not finish within {FINISH_WAIT:?}; leaving it", self.name);
            }
        }
        let mut results = Vec::new();
        while let Ok(out) = self.outputs.try_recv() {
            if let WorkerOutput::Result(r) = out {
                results.push(*r);
            }
        }
        results
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame_queue::{FrameQueue, Item};

    struct Doubler {
        seen: u64,
    }

    impl FrameWorker for Doubler {
        type Frame = u32;
        type Other = ();
        type Output = u32;
        fn handle(&mut self, item: Item<u32, ()>) -> Vec<WorkerOutput<u32>> {
            self.seen += 1;
            match item {
                Item::Frame(f) => vec![WorkerOutput::Result(Box::new(2 * f))],
                Item::Other(()) => vec![WorkerOutput::Problem("other".into())],
            }
        }
        fn status(&self, dropped: u64) -> DiagnosticStatus {
            DiagnosticStatus { message: format!("{} seen, {dropped} dropped", self.seen), ..Default::default() }
        }
    }

    #[test]
    fn the_worker_drains_the_queue_then_stops_and_reports_status_after_each_item() {
        let queue = FrameQueue::new(false);
        queue.push_frame(1);
        queue.push_other(());
        queue.push_frame(5);
        queue.close();
        let mut got = Vec::new();
        run_worker(Doubler { seen: 0 }, &queue, |o| {
            got.push(match o {
                WorkerOutput::Result(v) => format!("r{v}"),
                WorkerOutput::Problem(p) => p,
                WorkerOutput::Status(s) => s.message,
            });
            true
        });
        assert_eq!(got, ["1 seen, 0 dropped", "r2", "2 seen, 0 dropped", "other", "3 seen, 0 dropped", "r10"]);
    }

    /// Panics on a frame of 0; sleeps `frame` seconds on any other frame above 100.
    struct Fragile;

    impl FrameWorker for Fragile {
        type Frame = u32;
        type Other = ();
        type Output = u32;
        fn handle(&mut self, item: Item<u32, ()>) -> Vec<WorkerOutput<u32>> {
            match item {
                Item::Frame(0) => panic!("a frame of zero"),
                Item::Frame(f) if f > 100 => {
                    std::thread::sleep(Duration::from_secs(u64::from(f)));
                    Vec::new()
                }
                Item::Frame(f) => vec![WorkerOutput::Result(Box::new(f))],
                Item::Other(()) => Vec::new(),
            }
        }
        fn status(&self, _dropped: u64) -> DiagnosticStatus {
            DiagnosticStatus::default()
        }
    }

    #[test]
    fn a_worker_that_panics_is_reported_as_stopped_with_its_message() {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        rt.block_on(async {
            let mut worker = WorkerThread::spawn("fragile", Fragile, false).unwrap();
            worker.queue().push_frame(7);
            let mut results = Vec::new();
            loop {
                match worker.next().await {
                    Ok(WorkerOutput::Result(r)) => {
                        results.push(*r);
                        worker.queue().push_frame(0);
                    }
                    Ok(_) => {}
                    Err(stopped) => {
                        assert_eq!(stopped.to_string(), "the fragile worker thread stopped: panicked: a frame of zero");
                        break;
                    }
                }
            }
            assert_eq!(results, [7]);
        });
    }

    #[test]
    fn finish_does_not_wait_for_a_worker_stuck_in_a_frame() {
        let worker = WorkerThread::spawn("stuck", Fragile, false).unwrap();
        worker.queue().push_frame(3600);
        std::thread::sleep(Duration::from_millis(100));
        let t = std::time::Instant::now();
        assert!(worker.finish().is_empty());
        assert!(t.elapsed() < FINISH_WAIT + Duration::from_secs(5), "{:?}", t.elapsed());
    }
}

#[cfg(test)]
mod rejection_tests {
    use super::RejectionCounts;

    #[test]
    fn rejections_are_counted_by_reason_and_reported_in_name_order() {
        let mut counts = RejectionCounts::default();
        assert!(counts.key_values("frames_rejected").is_empty());
        for reason in ["no_pose", "encoding", "no_pose"] {
            counts.add(reason);
        }
        assert_eq!((counts.total(), counts.get("no_pose"), counts.get("image")), (3, 2, 0));
        let kv: Vec<(String, String)> =
            counts.key_values("frames_rejected").into_iter().map(|k| (k.key, k.value)).collect();
        assert_eq!(
            kv,
            [("frames_rejected.encoding".to_string(), "1".to_string()), ("frames_rejected.no_pose".into(), "2".into())]
        );
    }
}
