//! The coordinator's worker pool: spawns the publisher and the workers as
//! child processes (with the commands its caller gives), hands out work
//! items to whichever worker asks, collects the results in item order and
//! survives the loss of workers. What it notices on the way (a rejected
//! message, a lost worker) goes to its caller's event callback.
//!
//! Workers pull: each request carries the previous result and asks for the
//! next item, and the coordinator holds ("parks") the request until it has
//! one. Because results are stored by item index, the output does not
//! depend on the number of workers or on who computed what.
//!
//! A child that dies is replaced, a bounded number of times
//! ([`PoolOptions::restarts`]): a new publisher gets the same store (the
//! pool keeps it), so workers that join later read the same targets; the
//! running workers keep the store they mapped and their items. A new
//! worker takes the place of a dead one, also of one killed while the pool
//! starts; the dead one's item goes back to the queue. Either way the
//! results, keyed by item, are unchanged.
//!
//! - [`supervise`]: the children — start, liveness, restart, timeouts, shutdown.
//! - [`dispatch`]: the work — requests served, items sent, answers collected by index.

mod dispatch;
mod supervise;

use std::fmt;
use std::io;
use std::path::PathBuf;
use std::process::{Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use iceoryx2::prelude::{ipc, Node};

use super::ports::CoordinatorPorts;
use super::{IpcError, RunSpec};
use dispatch::{Peer, Round};
use supervise::{spawn, Leftovers, Proc, Restarted};

/// How long the coordinator sleeps between checks when nothing happens;
/// bounds the delay in noticing a dead child, a timeout or a cancellation.
const TICK: Duration = Duration::from_millis(20);

/// How to start one child of a run, given the run's identity: the caller
/// chooses the program and how the spec reaches it (usually
/// [`RunSpec::args`]). The pool adds the stdin pipe and the process group.
#[derive(Clone)]
pub struct ChildCommand(Arc<dyn Fn(&RunSpec) -> Command + Send + Sync>);

impl ChildCommand {
    /// A command built by `f` for each run.
    pub fn new(f: impl Fn(&RunSpec) -> Command + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }

    /// `program args… --prefix P --capacity N`.
    pub fn program(program: impl Into<PathBuf>, args: &[&str]) -> Self {
        let program = program.into();
        let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
        Self::new(move |spec| {
            let mut c = Command::new(&program);
            c.args(&args).args(spec.args());
            c
        })
    }

    fn command(&self, spec: &RunSpec) -> Command {
        (self.0)(spec)
    }
}

impl fmt::Debug for ChildCommand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("ChildCommand(..)")
    }
}

/// Something the pool noticed and handled; for the caller's log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PoolEvent {
    /// A message was refused and its sender dropped.
    Rejected(Rejection),
    /// A worker exited while the pool ran; its work goes to the others.
    WorkerExited {
        /// Worker pid.
        pid: u32,
        /// Its exit status, as text.
        status: String,
    },
    /// The publisher died and a new one took its place, with the same store.
    PublisherRestarted {
        /// Pid of the publisher that died.
        pid: u32,
        /// Its exit status, as text.
        status: String,
        /// Pid of the new publisher.
        new_pid: u32,
    },
    /// A new worker was started in place of one that exited.
    WorkerReplaced {
        /// Pid of the worker that exited.
        pid: u32,
        /// Pid of the new worker.
        new_pid: u32,
    },
    /// An item could not be sent to a worker that had asked for it.
    SendFailed {
        /// Item index within the run.
        item: usize,
        /// Worker pid.
        pid: u32,
        /// The transport's error.
        error: String,
    },
    /// Nodes of the run were still alive at the end: its shared memory stays.
    LeftoversKept {
        /// Run prefix.
        prefix: String,
    },
    /// Cleaning up the run's shared memory failed.
    CleanupFailed {
        /// Run prefix.
        prefix: String,
        /// Why.
        error: String,
    },
}

impl fmt::Display for PoolEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PoolEvent::Rejected(r) => write!(
                f,
                "rejected a message from worker pid {}: {}",
                r.pid, r.reason
            ),
            PoolEvent::WorkerExited { pid, status } => write!(
                f,
                "worker pid {pid} exited ({status}); its work goes to the others"
            ),
            PoolEvent::PublisherRestarted {
                pid,
                status,
                new_pid,
            } => write!(
                f,
                "the publisher (pid {pid}) exited ({status}); restarted as pid {new_pid}"
            ),
            PoolEvent::WorkerReplaced { pid, new_pid } => {
                write!(
                    f,
                    "worker pid {pid} replaced by a new worker, pid {new_pid}"
                )
            }
            PoolEvent::SendFailed { item, pid, error } => {
                write!(f, "cannot send item {item} to worker pid {pid}: {error}")
            }
            PoolEvent::LeftoversKept { prefix } => write!(
                f,
                "nodes of run {prefix} are still alive; its shared memory stays"
            ),
            PoolEvent::CleanupFailed { prefix, error } => {
                write!(f, "cleaning up run {prefix}: {error}")
            }
        }
    }
}

/// Receives the pool's [`PoolEvent`]s.
pub type EventSink = Arc<dyn Fn(&PoolEvent) + Send + Sync>;

/// Settings of a [`Pool`].
#[derive(Clone)]
pub struct PoolOptions {
    /// Number of worker processes (at least 1).
    pub workers: usize,
    /// Starts the publisher (it reads the store from stdin).
    pub publisher: ChildCommand,
    /// Starts one worker.
    pub worker: ChildCommand,
    /// Receives what the pool noticed; `None`: nobody is told.
    pub events: Option<EventSink>,
    /// iceoryx2 prefix of the run; `None`: unique to this process and moment.
    pub prefix: Option<String>,
    /// How long every worker may take to say hello.
    pub startup_timeout: Duration,
    /// How long one item may take before its worker counts as unresponsive.
    pub item_timeout: Duration,
    /// How long children get to exit on their own at shutdown before being killed.
    pub shutdown_timeout: Duration,
    /// Set to `true` (e.g. by a SIGINT handler) to abort a running `run`.
    pub cancel: Option<Arc<AtomicBool>>,
    /// How many times a dead publisher, and separately a dead worker, is
    /// replaced over the pool's life before the pool gives up on it.
    pub restarts: usize,
}

impl fmt::Debug for PoolOptions {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("PoolOptions")
            .field("workers", &self.workers)
            .field("prefix", &self.prefix)
            .field("startup_timeout", &self.startup_timeout)
            .field("item_timeout", &self.item_timeout)
            .field("shutdown_timeout", &self.shutdown_timeout)
            .field("restarts", &self.restarts)
            .finish_non_exhaustive()
    }
}

impl PoolOptions {
    /// Options for children started by `publisher` and `worker`: one worker
    /// per core, a unique prefix, 30 s to start, 600 s per item, 2 s to
    /// stop, no events, no cancellation, 3 restarts of each kind of child.
    pub fn new(publisher: ChildCommand, worker: ChildCommand) -> Self {
        Self {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            publisher,
            worker,
            events: None,
            prefix: None,
            startup_timeout: Duration::from_secs(30),
            item_timeout: Duration::from_secs(600),
            shutdown_timeout: Duration::from_secs(2),
            cancel: None,
            restarts: 3,
        }
    }
}

/// A failure of the pool.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    /// The transport failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// `workers` was zero.
    #[error("a pool needs at least one worker")]
    NoWorkers,
    /// A child process could not be started.
    #[error("cannot start {}", program.display())]
    Spawn {
        /// The program.
        program: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// The store could not be written to the publisher.
    #[error("cannot hand the target store to the publisher (pid {pid})")]
    SendStore {
        /// Publisher pid.
        pid: u32,
        /// The pipe error.
        source: io::Error,
    },
    /// The publisher exited while the pool was running, with no restart left.
    #[error(
        "the publisher (pid {pid}) exited with {status}, after {restarts} restarts (the limit)"
    )]
    PublisherExited {
        /// Publisher pid.
        pid: u32,
        /// Its exit status.
        status: ExitStatus,
        /// How many publishers had been started in place of dead ones.
        restarts: usize,
    },
    /// A worker exited while the pool started, with no restart left.
    #[error(
        "worker pid {pid} exited with {status} before the pool was ready, with no restart left"
    )]
    WorkerExited {
        /// Worker pid.
        pid: u32,
        /// Its exit status.
        status: ExitStatus,
    },
    /// A worker of this pool was refused (e.g. another protocol version).
    #[error("worker pid {pid} was refused: {reason}")]
    WorkerRefused {
        /// Worker pid.
        pid: u32,
        /// Why.
        reason: String,
    },
    /// Some workers did not say hello in time.
    #[error("workers {missing:?} did not come up within {waited:?}")]
    StartupTimeout {
        /// Pids of the missing workers.
        missing: Vec<u32>,
        /// The startup timeout.
        waited: Duration,
    },
    /// A worker held an item longer than the item timeout.
    #[error("worker pid {pid} has not answered item id {item_id} for {waited:?}")]
    Unresponsive {
        /// Worker pid.
        pid: u32,
        /// Item id (not index: it may belong to an earlier, failed run).
        item_id: u64,
        /// The item timeout.
        waited: Duration,
    },
    /// Every worker died with items left.
    #[error("all workers are gone with {pending} items unfinished")]
    AllWorkersLost {
        /// Items without a result.
        pending: usize,
    },
    /// The job of an item failed in the worker.
    #[error("item {item} failed in worker pid {pid}: {message}")]
    JobFailed {
        /// Item index within the run.
        item: usize,
        /// Worker pid.
        pid: u32,
        /// The worker's error message.
        message: String,
    },
    /// The run was cancelled through [`PoolOptions::cancel`].
    #[error("cancelled")]
    Cancelled,
}

/// A message the pool refused to fold in, kept for inspection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejection {
    /// Pid the sender gave.
    pub pid: u32,
    /// Item id the message named.
    pub item_id: u64,
    /// Why it was rejected.
    pub reason: String,
}

/// A running publisher and set of workers serving one target store.
///
/// Dropping the pool stops the children and removes the run's shared memory.
pub struct Pool {
    // Field order is drop order: requests before ports before the node.
    peers: Vec<Peer>,
    ports: CoordinatorPorts,
    _node: Node<ipc::Service>,
    spec: RunSpec,
    options: PoolOptions,
    publisher: Proc,
    workers: Vec<Proc>,
    /// The target store, kept to hand it to a publisher started in place of a dead one.
    store: (Vec<u8>, Vec<f64>),
    /// Publishers and workers started in place of dead ones so far.
    restarted: Restarted,
    next_item_id: u64,
    rejections: Vec<Rejection>,
    // Last: its drop runs after the node is gone.
    _leftovers: Leftovers,
}

/// Tells the events callback, if any.
fn emit(events: &Option<EventSink>, event: PoolEvent) {
    if let Some(sink) = events {
        sink(&event);
    }
}

impl Pool {
    /// Starts the publisher with the store `(index, data)` and the workers,
    /// and returns once every worker has the store and has said hello.
    pub fn start(options: PoolOptions, store: (Vec<u8>, Vec<f64>)) -> Result<Self, PoolError> {
        if options.workers == 0 {
            return Err(PoolError::NoWorkers);
        }
        let spec = match &options.prefix {
            Some(prefix) => RunSpec {
                prefix: prefix.clone(),
                capacity: options.workers,
            },
            None => RunSpec::unique(options.workers),
        };
        for stale in RunSpec::stale_runs() {
            // Best effort: a run that cannot be removed now is tried next time.
            let _ = stale.remove_leftovers();
        }
        // Declared before the node, so dropped after it on an early error.
        let leftovers = Leftovers(spec.clone(), options.events.clone());
        let node = spec.node()?;
        // A crashed earlier run with this very prefix may have left nodes behind.
        spec.cleanup_dead_nodes()?;
        let ports = CoordinatorPorts::create(&node, &spec)?;
        let publisher = spawn(&options.publisher, &spec)?;
        let mut pool = Self {
            peers: Vec::new(),
            ports,
            _node: node,
            spec,
            publisher,
            workers: Vec::new(),
            store,
            restarted: Restarted::default(),
            next_item_id: 1,
            rejections: Vec::new(),
            _leftovers: leftovers,
            options,
        };
        // From here on, an error drops the pool, which stops what was started.
        pool.send_store()?;
        for _ in 0..pool.options.workers {
            let worker = spawn(&pool.options.worker, &pool.spec)?;
            pool.workers.push(worker);
        }
        pool.await_hellos()?;
        Ok(pool)
    }

    /// The run's iceoryx2 identity (prefix and capacity).
    pub fn spec(&self) -> &RunSpec {
        &self.spec
    }

    /// Pids of the worker processes this pool spawned.
    pub fn worker_pids(&self) -> Vec<u32> {
        self.workers.iter().map(Proc::pid).collect()
    }

    /// Pid of the publisher process.
    pub fn publisher_pid(&self) -> u32 {
        self.publisher.pid()
    }

    /// Messages rejected so far (also sent to the events callback).
    pub fn rejections(&self) -> &[Rejection] {
        &self.rejections
    }

    /// Computes every item on the workers; returns the results in item order.
    ///
    /// `progress(done, total)` is called at the start and after each result.
    pub fn run(
        &mut self,
        items: Vec<Vec<u8>>,
        progress: &dyn Fn(usize, usize),
    ) -> Result<Vec<Vec<u8>>, PoolError> {
        let total = items.len();
        let mut round = Round {
            base: self.next_item_id,
            items: &items,
            results: vec![None; total],
            queue: (0..total).collect(),
            done: 0,
        };
        self.next_item_id += total as u64;
        progress(0, total);
        while round.done < total {
            self.check_cancel()?;
            self.reap_children(Some(&mut round))?;
            let before = round.done;
            self.serve(Some(&mut round))?;
            if round.done > before {
                progress(round.done, total);
            }
            if round.done == total {
                break;
            }
            self.dispatch(&mut round)?;
            self.check_timeouts()?;
            self.ports.wait(TICK)?;
        }
        // Every slot was filled before `done` reached `total`.
        Ok(round.results.into_iter().flatten().collect())
    }

    fn check_cancel(&self) -> Result<(), PoolError> {
        match &self.options.cancel {
            Some(flag) if flag.load(Ordering::Relaxed) => Err(PoolError::Cancelled),
            _ => Ok(()),
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shutdown();
    }
}
