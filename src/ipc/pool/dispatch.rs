//! Dispatch of the pool's work: serving the workers' requests, sending
//! queued items to parked requests, refusing what breaks the protocol and
//! storing answers by item index, so the results come back in item order.

use std::collections::VecDeque;
use std::time::Instant;

use iceoryx2::identifiers::UniqueClientId;

use super::{emit, Pool, PoolError, PoolEvent, Rejection};
use crate::ipc::ports::{respond, WorkRequest};
use crate::ipc::protocol::{CoordinatorHeader, CoordinatorKind, ProtocolError, WorkerKind};

/// A connected client (worker) as the coordinator sees it.
pub(super) struct Peer {
    origin: UniqueClientId,
    pub(super) pid: u32,
    /// Its open request, waiting for an item.
    pub(super) parked: Option<WorkRequest>,
    /// Item id it works on and since when.
    pub(super) assigned: Option<(u64, Instant)>,
    /// Refused: every further request is refused too.
    pub(super) refused: bool,
}

/// The items of one `run` and what has come back.
pub(super) struct Round<'a> {
    /// Item id of item 0; ids are unique over the pool's life, so a late
    /// result of an earlier run is never taken for one of this run.
    pub(super) base: u64,
    pub(super) items: &'a [Vec<u8>],
    pub(super) results: Vec<Option<Vec<u8>>>,
    pub(super) queue: VecDeque<usize>,
    pub(super) done: usize,
}

impl Round<'_> {
    fn index_of(&self, item_id: u64) -> Option<usize> {
        let index = usize::try_from(item_id.checked_sub(self.base)?).ok()?;
        (index < self.items.len()).then_some(index)
    }
}

impl Pool {
    /// Handles every request that has arrived.
    pub(super) fn serve(&mut self, mut round: Option<&mut Round>) -> Result<(), PoolError> {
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
    pub(super) fn dispatch(&mut self, round: &mut Round) -> Result<(), PoolError> {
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
}

/// Puts items of peers that were dropped back at the front of the queue.
pub(super) fn requeue_lost(peers: &mut [Peer], round: &mut Round) {
    for peer in peers.iter_mut().filter(|p| p.refused) {
        if let Some((id, _)) = peer.assigned.take() {
            if let Some(index) = round.index_of(id).filter(|&i| round.results[i].is_none()) {
                round.queue.push_front(index);
            }
        }
    }
}
