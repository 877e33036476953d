//! Supervision of the pool's children: starting the publisher and the
//! workers, noticing exits, replacing dead ones within the restart limit,
//! the startup and item timeouts, and the ordered shutdown.

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use super::dispatch::{requeue_lost, Round};
use super::{emit, ChildCommand, EventSink, Pool, PoolError, PoolEvent, TICK};
use crate::ipc::ports::respond;
use crate::ipc::protocol::{write_store, CoordinatorHeader, CoordinatorKind};
use crate::ipc::RunSpec;

/// A spawned child and the pipe whose closing tells it to stop.
pub(super) struct Proc {
    child: Child,
    stdin: Option<ChildStdin>,
    exited: Option<ExitStatus>,
    /// When it was started (a worker must say hello within the startup timeout).
    started: Instant,
}

impl Proc {
    pub(super) fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Exit status once the child has exited (checked without blocking).
    pub(super) fn poll(&mut self) -> Option<ExitStatus> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait().ok().flatten();
        }
        self.exited
    }
}

/// Children started in place of dead ones, by kind.
#[derive(Default)]
pub(super) struct Restarted {
    publisher: usize,
    workers: usize,
}

/// Removes the run's remaining shared memory once every port and node of
/// the pool has been dropped.
pub(super) struct Leftovers(pub(super) RunSpec, pub(super) Option<EventSink>);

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

pub(super) fn spawn(command: &ChildCommand, spec: &RunSpec) -> Result<Proc, PoolError> {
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
    /// Writes the store to the publisher's stdin (it publishes it once read).
    pub(super) fn send_store(&mut self) -> Result<(), PoolError> {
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

    /// Waits until every living worker has said hello. One that dies
    /// meanwhile (killed before or after its hello) is replaced as during a
    /// run, and its replacement gets the whole startup timeout.
    pub(super) fn await_hellos(&mut self) -> Result<(), PoolError> {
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

    /// Notices exited children: a dead publisher is restarted; a new
    /// worker takes a dead one's place and, during a run, its item goes
    /// back to the queue (both within [`PoolOptions::restarts`]). Without
    /// a restart left, a dead worker fails the pool's start; a run goes on
    /// with the others.
    pub(super) fn reap_children(&mut self, round: Option<&mut Round>) -> Result<(), PoolError> {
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

    pub(super) fn check_timeouts(&self) -> Result<(), PoolError> {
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
    pub(super) fn shutdown(&mut self) {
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
