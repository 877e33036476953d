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

use std::collections::VecDeque;
use std::fmt;
use std::io;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueClientId;
use iceoryx2::prelude::{ipc, Node};

use super::ports::{respond, CoordinatorPorts, WorkRequest};
use super::protocol::{write_store, CoordinatorHeader, CoordinatorKind, ProtocolError, WorkerKind};
use super::{IpcError, RunSpec};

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

/// A connected client (worker) as the coordinator sees it.
struct Peer {
    origin: UniqueClientId,
    pid: u32,
    /// Its open request, waiting for an item.
    parked: Option<WorkRequest>,
    /// Item id it works on and since when.
    assigned: Option<(u64, Instant)>,
    /// Refused: every further request is refused too.
    refused: bool,
}

/// A spawned child and the pipe whose closing tells it to stop.
struct Proc {
    child: Child,
    stdin: Option<ChildStdin>,
    exited: Option<ExitStatus>,
    /// When it was started (a worker must say hello within the startup timeout).
    started: Instant,
}

impl Proc {
    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Exit status once the child has exited (checked without blocking).
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait().ok().flatten();
        }
        self.exited
    }
}

/// The items of one `run` and what has come back.
struct Round<'a> {
    /// Item id of item 0; ids are unique over the pool's life, so a late
    /// result of an earlier run is never taken for one of this run.
    base: u64,
    items: &'a [Vec<u8>],
    results: Vec<Option<Vec<u8>>>,
    queue: VecDeque<usize>,
    done: usize,
}

impl Round<'_> {
    fn index_of(&self, item_id: u64) -> Option<usize> {
        let index = usize::try_from(item_id.checked_sub(self.base)?).ok()?;
        (index < self.items.len()).then_some(index)
    }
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

/// Children started in place of dead ones, by kind.
#[derive(Default)]
struct Restarted {
    publisher: usize,
    workers: usize,
}

/// Tells the events callback, if any.
fn emit(events: &Option<EventSink>, event: PoolEvent) {
    if let Some(sink) = events {
        sink(&event);
    }
}

/// Removes the run's remaining shared memory once every port and node of
/// the pool has been dropped.
struct Leftovers(RunSpec, Option<EventSink>);

impl Drop for Leftovers {
    fn drop(&mut self) {
        let prefix = self.0.prefix.clone();
        match self.0.remove_leftovers() {
            Ok(true) => {}
            Ok(false) => emit(&self.1, PoolEvent::LeftoversKept { prefix }),
            Err(e) => emit(
                &self.1,
                PoolEvent::CleanupFailed {
                    prefix,
                    error: e.to_string(),
                },
            ),
        }
    }
}

fn spawn(command: &ChildCommand, spec: &RunSpec) -> Result<Proc, PoolError> {
    let mut command = command.command(spec);
    let mut child = command
        .stdin(Stdio::piped())
        // Own process group: a terminal's Ctrl-C reaches only the
        // coordinator, which then stops the children in order.
        .process_group(0)
        .spawn()
        .map_err(|source| PoolError::Spawn {
            program: PathBuf::from(command.get_program()),
            source,
        })?;
    let stdin = child.stdin.take();
    Ok(Proc {
        child,
        stdin,
        exited: None,
        started: Instant::now(),
    })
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

    /// Writes the store to the publisher's stdin (it publishes it once read).
    fn send_store(&mut self) -> Result<(), PoolError> {
        if let Some(stdin) = self.publisher.stdin.as_mut() {
            write_store(stdin, &self.store.0, &self.store.1).map_err(|source| {
                PoolError::SendStore {
                    pid: self.publisher.child.id(),
                    source,
                }
            })?;
        }
        Ok(())
    }

    fn check_cancel(&self) -> Result<(), PoolError> {
        match &self.options.cancel {
            Some(flag) if flag.load(Ordering::Relaxed) => Err(PoolError::Cancelled),
            _ => Ok(()),
        }
    }

    /// Waits until every living worker has said hello. One that dies
    /// meanwhile (killed before or after its hello) is replaced as during a
    /// run, and its replacement gets the whole startup timeout.
    fn await_hellos(&mut self) -> Result<(), PoolError> {
        loop {
            self.check_cancel()?;
            self.serve(None)?;
            self.reap_children(None)?;
            let missing: Vec<&Proc> = self
                .workers
                .iter()
                .filter(|w| w.exited.is_none())
                .filter(|w| !self.peers.iter().any(|p| p.pid == w.pid() && !p.refused))
                .collect();
            if missing.is_empty() {
                return Ok(());
            }
            let late: Vec<u32> = missing
                .iter()
                .filter(|w| w.started.elapsed() > self.options.startup_timeout)
                .map(|w| w.pid())
                .collect();
            if !late.is_empty() {
                return Err(PoolError::StartupTimeout {
                    missing: late,
                    waited: self.options.startup_timeout,
                });
            }
            self.ports.wait(TICK)?;
        }
    }

    /// Handles every request that has arrived.
    fn serve(&mut self, mut round: Option<&mut Round>) -> Result<(), PoolError> {
        while let Some(request) = self.ports.receive()? {
            self.handle(request, round.as_deref_mut())?;
        }
        Ok(())
    }

    fn handle(&mut self, request: WorkRequest, round: Option<&mut Round>) -> Result<(), PoolError> {
        let header = *request.user_header();
        let origin = request.origin();
        let known = self.peers.iter().position(|p| p.origin == origin);
        let pid = known.map_or(header.pid, |i| self.peers[i].pid);
        if known.is_some_and(|i| self.peers[i].refused) {
            return self.refuse(&request, known, pid, header.item_id, "refused earlier");
        }
        let kind = match header.decode(request.payload()) {
            Ok(kind) => kind,
            Err(e @ ProtocolError::Version { .. }) => {
                let reason = format!("worker pid {pid}: {e}");
                self.refuse(&request, known, pid, header.item_id, &reason)?;
                return if self.is_our_worker(pid) {
                    Err(PoolError::WorkerRefused { pid, reason })
                } else {
                    Ok(())
                };
            }
            Err(e) => {
                let reason = format!("undecodable message: {e}");
                return self.refuse(&request, known, pid, header.item_id, &reason);
            }
        };
        let slot = match (kind, known) {
            (WorkerKind::Hello, Some(i)) => {
                let reason = "second hello from a connected worker";
                return self.refuse(&request, Some(i), pid, header.item_id, reason);
            }
            (WorkerKind::Hello, None) => {
                self.peers.push(Peer {
                    origin,
                    pid,
                    parked: Some(request),
                    assigned: None,
                    refused: false,
                });
                return Ok(());
            }
            (_, None) => {
                let reason = "message from a worker that never said hello";
                return self.refuse(&request, None, pid, header.item_id, reason);
            }
            (_, Some(i)) => i,
        };
        let index = round.as_ref().and_then(|r| r.index_of(header.item_id));
        if self.peers[slot].assigned.map(|(id, _)| id) != Some(header.item_id) {
            let reason = match index {
                Some(_) => format!("item id {} is not assigned to this worker", header.item_id),
                None => format!("unknown item id {}", header.item_id),
            };
            return self.refuse(&request, Some(slot), pid, header.item_id, &reason);
        }
        let failure = (kind == WorkerKind::Failed)
            .then(|| String::from_utf8_lossy(request.payload()).into_owned());
        if let (Some(round), Some(index), None) = (round, index, &failure) {
            if round.results[index].is_none() {
                round.results[index] = Some(request.payload().to_vec());
                round.done += 1;
            }
        }
        // Without a current index, the item belonged to a run that ended
        // with an error: the late answer is dropped, the worker kept.
        let peer = &mut self.peers[slot];
        peer.assigned = None;
        peer.parked = Some(request);
        match (index, failure) {
            (Some(item), Some(message)) => Err(PoolError::JobFailed { item, pid, message }),
            _ => Ok(()),
        }
    }

    fn is_our_worker(&self, pid: u32) -> bool {
        self.workers.iter().any(|w| w.pid() == pid)
    }

    /// Logs and records a rejected message, answers it with `Refused` and
    /// drops the sender from the pool; its item (if any) goes back to
    /// the queue when the round notices (see `requeue_lost`).
    fn refuse(
        &mut self,
        request: &WorkRequest,
        slot: Option<usize>,
        pid: u32,
        item_id: u64,
        reason: &str,
    ) -> Result<(), PoolError> {
        let rejection = Rejection {
            pid,
            item_id,
            reason: reason.to_string(),
        };
        emit(&self.options.events, PoolEvent::Rejected(rejection.clone()));
        self.rejections.push(rejection);
        let header = CoordinatorHeader::new(CoordinatorKind::Refused, 0, reason.len());
        respond(request, header, reason.as_bytes())?;
        self.ports.wake_workers()?;
        match slot {
            Some(i) => self.peers[i].refused = true,
            None => self.peers.push(Peer {
                origin: request.origin(),
                pid,
                parked: None,
                assigned: None,
                refused: true,
            }),
        }
        Ok(())
    }

    /// Hands queued items to workers with a parked request.
    fn dispatch(&mut self, round: &mut Round) -> Result<(), PoolError> {
        requeue_lost(&mut self.peers, round);
        let mut sent = false;
        for peer in &mut self.peers {
            if peer.refused || peer.assigned.is_some() || peer.parked.is_none() {
                continue;
            }
            let Some(index) = round.queue.pop_front() else {
                break;
            };
            let Some(request) = peer.parked.take() else {
                continue;
            };
            let item = &round.items[index];
            let header = CoordinatorHeader::new(
                CoordinatorKind::Item,
                round.base + index as u64,
                item.len(),
            );
            match respond(&request, header, item) {
                Ok(()) => {
                    peer.assigned = Some((header.item_id, Instant::now()));
                    sent = true;
                }
                Err(e) => {
                    // The worker went away between asking and our answer.
                    emit(
                        &self.options.events,
                        PoolEvent::SendFailed {
                            item: index,
                            pid: peer.pid,
                            error: e.to_string(),
                        },
                    );
                    round.queue.push_front(index);
                    peer.refused = true;
                }
            }
        }
        if sent {
            self.ports.wake_workers()?;
        }
        Ok(())
    }

    /// Notices exited children: a dead publisher is restarted; a new
    /// worker takes a dead one's place and, during a run, its item goes
    /// back to the queue (both within [`PoolOptions::restarts`]). Without
    /// a restart left, a dead worker fails the pool's start; a run goes on
    /// with the others.
    fn reap_children(&mut self, round: Option<&mut Round>) -> Result<(), PoolError> {
        if let Some(status) = self.publisher.poll() {
            self.restart_publisher(status)?;
        }
        let mut lost = Vec::new();
        for worker in &mut self.workers {
            let was_running = worker.exited.is_none();
            if worker.poll().is_some() && was_running {
                let pid = worker.pid();
                // A refused worker's exit is expected; any other is a loss.
                let refused = self.peers.iter().any(|p| p.pid == pid && p.refused);
                if let (false, Some(status)) = (refused, worker.exited) {
                    emit(
                        &self.options.events,
                        PoolEvent::WorkerExited {
                            pid,
                            status: status.to_string(),
                        },
                    );
                    lost.push((pid, status));
                }
                for peer in self.peers.iter_mut().filter(|p| p.pid == pid) {
                    peer.refused = true;
                    peer.parked = None;
                }
            }
        }
        for (pid, status) in lost {
            if self.restarted.workers < self.options.restarts {
                self.replace_worker(pid)?;
            } else if round.is_none() {
                return Err(PoolError::WorkerExited { pid, status });
            }
        }
        if let Some(round) = round {
            requeue_lost(&mut self.peers, round);
            // A worker that was started but has not said hello yet counts.
            let starting = self
                .workers
                .iter()
                .any(|w| w.exited.is_none() && !self.peers.iter().any(|p| p.pid == w.child.id()));
            let alive = starting || self.peers.iter().any(|p| !p.refused);
            if !alive && round.done < round.items.len() {
                return Err(PoolError::AllWorkersLost {
                    pending: round.items.len() - round.done,
                });
            }
        }
        Ok(())
    }

    /// Starts a new publisher with the same store in place of a dead one,
    /// or fails once the restarts are used up.
    fn restart_publisher(&mut self, status: ExitStatus) -> Result<(), PoolError> {
        let pid = self.publisher.pid();
        if self.restarted.publisher >= self.options.restarts {
            return Err(PoolError::PublisherExited {
                pid,
                status,
                restarts: self.restarted.publisher,
            });
        }
        self.restarted.publisher += 1;
        // Remove the dead publisher's port first, so that the new one's is
        // the only store a late worker can get. Running workers keep the
        // sample they hold: iceoryx2 keeps a borrowed sample's segment
        // mapped after its sender is gone.
        self.spec.cleanup_dead_nodes()?;
        self.publisher = spawn(&self.options.publisher, &self.spec)?;
        self.send_store()?;
        emit(
            &self.options.events,
            PoolEvent::PublisherRestarted {
                pid,
                status: status.to_string(),
                new_pid: self.publisher.pid(),
            },
        );
        Ok(())
    }

    /// Starts a new worker in place of the dead worker `pid`.
    fn replace_worker(&mut self, pid: u32) -> Result<(), PoolError> {
        self.restarted.workers += 1;
        self.spec.cleanup_dead_nodes()?;
        let worker = spawn(&self.options.worker, &self.spec)?;
        emit(
            &self.options.events,
            PoolEvent::WorkerReplaced {
                pid,
                new_pid: worker.pid(),
            },
        );
        self.workers.push(worker);
        Ok(())
    }

    fn check_timeouts(&self) -> Result<(), PoolError> {
        let starting = self
            .workers
            .iter()
            .filter(|w| w.exited.is_none() && !self.peers.iter().any(|p| p.pid == w.child.id()));
        let missing: Vec<u32> = starting
            .filter(|w| w.started.elapsed() > self.options.startup_timeout)
            .map(Proc::pid)
            .collect();
        if !missing.is_empty() {
            return Err(PoolError::StartupTimeout {
                missing,
                waited: self.options.startup_timeout,
            });
        }
        for peer in &self.peers {
            if let Some((item_id, since)) = peer.assigned {
                if since.elapsed() > self.options.item_timeout {
                    return Err(PoolError::Unresponsive {
                        pid: peer.pid,
                        item_id,
                        waited: self.options.item_timeout,
                    });
                }
            }
        }
        Ok(())
    }

    /// Stops the children: `Done` to waiting workers, closed stdin pipes,
    /// then SIGKILL after the shutdown timeout, then removal of what killed
    /// children left in shared memory.
    fn shutdown(&mut self) {
        for peer in &mut self.peers {
            if let Some(request) = peer.parked.take() {
                let header = CoordinatorHeader::new(CoordinatorKind::Done, 0, 0);
                // A worker that is gone needs no goodbye.
                let _ = respond(&request, header, &[]);
            }
        }
        let _ = self.ports.wake_workers();
        self.peers.clear();
        let procs: Vec<&mut Proc> = std::iter::once(&mut self.publisher)
            .chain(self.workers.iter_mut())
            .collect();
        let deadline = Instant::now() + self.options.shutdown_timeout;
        let mut procs = procs;
        for proc in &mut procs {
            proc.stdin = None;
        }
        while Instant::now() < deadline && procs.iter_mut().any(|p| p.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut killed = false;
        for proc in &mut procs {
            if proc.poll().is_none() {
                let _ = proc.child.kill();
                let _ = proc.child.wait();
                killed = true;
            }
        }
        if killed {
            if let Err(e) = self.spec.cleanup_dead_nodes() {
                emit(
                    &self.options.events,
                    PoolEvent::CleanupFailed {
                        prefix: self.spec.prefix.clone(),
                        error: format!("killed children: {e}"),
                    },
                );
            }
        }
    }
}

/// Puts items of peers that were dropped back at the front of the queue.
fn requeue_lost(peers: &mut [Peer], round: &mut Round) {
    for peer in peers.iter_mut().filter(|p| p.refused) {
        if let Some((id, _)) = peer.assigned.take() {
            if let Some(index) = round.index_of(id).filter(|&i| round.results[i].is_none()) {
                round.queue.push_front(index);
            }
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shutdown();
    }
}
