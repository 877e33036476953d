//! Process transport of the identification service: the coordinator hands
//! opaque work items to worker processes and collects opaque results, while
//! a publisher process shares the target store with all workers through
//! iceoryx2 shared memory (zero-copy reads). The science never sees this
//! module; it only provides the bytes.
//!
//! - [`protocol`]: message headers, [`PROTOCOL_VERSION`], validation.
//! - [`run`]: per-run prefix, `Config`, node creation and dead-node cleanup.
//! - [`ports`]: the run's services and wrappers around their ports.
//! - [`pool`]: the coordinator's worker pool ([`Pool`]), starting the
//!   children with the commands its caller gives.
//! - [`roles`]: the publisher and worker roles, for whichever binary runs them.
//! - [`PoolBackend`]: the fit's batch backend on a pool.
//!
//! Protocol (version [`PROTOCOL_VERSION`] in every header):
//! 1. The coordinator creates a run prefix and the work services, spawns the
//!    publisher (store written to its stdin) and N workers (with the
//!    commands it is given, usually `… --prefix P --capacity N`), each in its
//!    own process group with a stdin pipe whose closing tells it to stop.
//! 2. The publisher sends the store once (history 1) and keeps updating
//!    connections so late workers get it; a worker reads it zero-copy.
//! 3. A worker sends `Hello`; afterwards each request carries the previous
//!    answer (`Result` bytes or `Failed` message) and asks for more. The
//!    coordinator (the single server) answers `Item(id, job bytes)`,
//!    `Done`, or `Refused(reason)`; it keeps a request open while it has
//!    nothing to hand out.
//! 4. Results for an unknown id, for an item not assigned to the sender, or
//!    with a broken header are refused and recorded ([`Rejection`]); the
//!    sender is dropped and its item handed to another worker.
//!
//! Built on iceoryx2 0.10 (`shared/notes/ICEORYX2.md` lists the measured
//! behaviour this design relies on).

mod backend;
pub mod pool;
pub mod ports;
pub mod protocol;
pub mod roles;
pub mod run;

pub use backend::PoolBackend;
pub use pool::{ChildCommand, EventSink, Pool, PoolError, PoolEvent, PoolOptions, Rejection};
pub use protocol::{ProtocolError, PROTOCOL_VERSION};
pub use run::RunSpec;

/// A failure of the shared-memory transport.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: cannot {what}: {detail}")]
    Iceoryx {
        /// What was attempted.
        what: String,
        /// The iceoryx2 error.
        detail: String,
    },
    /// A run prefix that iceoryx2 cannot use as a file-name prefix.
    #[error("invalid run prefix '{0}': expected 1 to 64 characters of [A-Za-z0-9_]")]
    Prefix(String),
    /// A store of other sizes than the publisher was created for.
    #[error(
        "store has (index bytes, values) = {got:?}, the publisher was created for {expected:?}"
    )]
    StoreSize {
        /// Sizes the publisher was created for.
        expected: (u64, u64),
        /// Sizes offered.
        got: (u64, u64),
    },
    /// A message broke the protocol.
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// The coordinator closed a request without answering it.
    #[error("the coordinator closed the request without answering")]
    Disconnected,
}

impl IpcError {
    fn iceoryx(what: &str, detail: impl std::fmt::Debug) -> Self {
        Self::Iceoryx {
            what: what.to_string(),
            detail: format!("{detail:?}"),
        }
    }
}
