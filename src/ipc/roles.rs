//! The two child roles of a run, as library entry points: the publisher
//! (puts the target store into shared memory and keeps it available) and
//! the worker (reads it zero-copy and computes items until told to stop).
//! The stand-alone `publisher` and `worker` binaries and the coordinator's
//! own hidden roles call these; they do the process's I/O (arguments,
//! stdin, messages, exit codes).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::ports::{StorePublisher, StoreSubscriber, WorkerPorts};
use super::protocol::{CoordinatorKind, ProtocolError, WorkerHeader, WorkerKind};
use super::{IpcError, RunSpec, PROTOCOL_VERSION};
use crate::jobs::handle;
use crate::targets::{TargetError, TargetView};

/// How often a waiting worker checks whether it should stop.
const TICK: Duration = Duration::from_millis(100);

/// Publishes the store `(index, data)` for the run `spec` until `stop` is
/// set, updating connections every `poll` so late workers get it
/// (iceoryx2 delivers history to a late subscriber only then; ICEORYX2.md).
pub fn publish(
    spec: &RunSpec,
    index: &[u8],
    data: &[f64],
    stop: &AtomicBool,
    poll: Duration,
) -> Result<(), IpcError> {
    let node = spec.node()?;
    let publisher = StorePublisher::create(&node, spec, index.len(), data.len())?;
    publisher.publish(index, data)?;
    while !stop.load(Ordering::Relaxed) {
        publisher.update_connections()?;
        std::thread::sleep(poll);
    }
    Ok(())
}

/// Settings of a worker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorkerOptions {
    /// How long to wait for the target store.
    pub store_timeout: Duration,
    /// Protocol version to announce ([`PROTOCOL_VERSION`]; another one only
    /// to test the coordinator's check).
    pub protocol_version: u32,
}

impl Default for WorkerOptions {
    /// 30 s for the store, this build's protocol version.
    fn default() -> Self {
        Self {
            store_timeout: Duration::from_secs(30),
            protocol_version: PROTOCOL_VERSION,
        }
    }
}

/// How a worker's service ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WorkerEnd {
    /// The coordinator said it is done.
    Done,
    /// Told to stop (stdin closed) before the coordinator said done.
    Stopped,
    /// The coordinator refused this worker, saying why.
    Refused(String),
}

/// Why a worker failed.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The transport failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// No target store arrived in time.
    #[error("no target store arrived within {waited:?} (run prefix {prefix})")]
    NoStore {
        /// The store timeout.
        waited: Duration,
        /// Run prefix.
        prefix: String,
    },
    /// The published store does not match its index.
    #[error("the published target store does not match its index")]
    Store(#[source] TargetError),
    /// The coordinator sent a malformed message.
    #[error("malformed message from the coordinator")]
    Message(#[source] ProtocolError),
    /// The worker's thread pool could not be started.
    #[error("cannot start the worker's thread pool")]
    Threads(#[source] rayon::ThreadPoolBuildError),
}

/// Works on the items of run `spec` until the coordinator says done or
/// refuses, or `stop` is set: "hello" first, then each request carries the
/// previous answer (its result, or its error chain as the failure message).
pub fn work(
    spec: &RunSpec,
    options: &WorkerOptions,
    stop: &AtomicBool,
) -> Result<WorkerEnd, WorkerError> {
    let keep_waiting = || !stop.load(Ordering::Relaxed);
    let node = spec.node()?;
    let subscriber = StoreSubscriber::create(&node, spec)?;
    let ports = WorkerPorts::create(&node, spec)?;
    let start = Instant::now();
    let store = loop {
        if let Some(store) = subscriber.try_receive()? {
            break store;
        }
        if !keep_waiting() {
            return Ok(WorkerEnd::Stopped);
        }
        if start.elapsed() > options.store_timeout {
            return Err(WorkerError::NoStore {
                waited: options.store_timeout,
                prefix: spec.prefix.clone(),
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    // Borrows the shared-memory sample for the worker's whole life: no copy.
    let view = TargetView::from_parts(store.index(), store.data()).map_err(WorkerError::Store)?;
    let pid = std::process::id();
    let mut header = WorkerHeader::new(WorkerKind::Hello, pid, 0, 0);
    header.version = options.protocol_version;
    let mut payload = Vec::new();
    let threads = items_pool(spec.capacity)?;
    loop {
        let Some(reply) = ports.call(header, &payload, TICK, &keep_waiting)? else {
            return Ok(WorkerEnd::Stopped);
        };
        match reply
            .header
            .decode(&reply.payload)
            .map_err(WorkerError::Message)?
        {
            CoordinatorKind::Done => return Ok(WorkerEnd::Done),
            CoordinatorKind::Refused => {
                return Ok(WorkerEnd::Refused(
                    String::from_utf8_lossy(&reply.payload).into_owned(),
                ))
            }
            CoordinatorKind::Item => {
                let id = reply.header.item_id;
                (header, payload) = match threads.install(|| handle(&reply.payload, &view)) {
                    Ok(result) => (
                        WorkerHeader::new(WorkerKind::Result, pid, id, result.len()),
                        result,
                    ),
                    Err(e) => {
                        let message = chain(&e).into_bytes();
                        (
                            WorkerHeader::new(WorkerKind::Failed, pid, id, message.len()),
                            message,
                        )
                    }
                };
                header.version = options.protocol_version;
            }
        }
    }
}

/// The thread pool a worker computes its items in: [`threads_per_worker`]
/// threads, unless `RAYON_NUM_THREADS` sets the count.
fn items_pool(capacity: usize) -> Result<rayon::ThreadPool, WorkerError> {
    let threads = if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        0 // rayon reads the variable
    } else {
        threads_per_worker(
            std::thread::available_parallelism().map_or(1, |n| n.get()),
            capacity,
        )
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("biodyn-worker-{i}"))
        .build()
        .map_err(WorkerError::Threads)
}

/// A worker's threads: the `cpus` this process may use shared among the
/// run's `capacity` workers, at least one. On rayon's default pool every
/// worker would start a thread per CPU: with `--workers 2` on 2 cores their
/// 4 threads and the coordinator's took turns on the cores, and the context
/// switches cost more than the parallelism inside an item gained (README,
/// Scale). The results do not depend on it: an item's chunks are combined
/// in order.
fn threads_per_worker(cpus: usize, capacity: usize) -> usize {
    (cpus / capacity.max(1)).max(1)
}

/// An error and its causes, `: `-separated (as `anyhow`'s `{:#}`).
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::threads_per_worker;

    #[test]
    fn workers_share_the_cpus_with_at_least_one_thread_each() {
        assert_eq!(threads_per_worker(2, 2), 1);
        assert_eq!(threads_per_worker(2, 1), 2);
        assert_eq!(threads_per_worker(8, 3), 2);
        assert_eq!(threads_per_worker(1, 4), 1);
        assert_eq!(threads_per_worker(4, 0), 4);
    }
}
