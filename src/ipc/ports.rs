//! The iceoryx2 services of a run and thin wrappers around their ports.
//!
//! Services (names relative to the run prefix):
//! - `biodyn/store`: publish-subscribe `[f64]` + [`StoreHeader`], history 1,
//!   the target store, published once by the publisher.
//! - `biodyn/work`: request-response `[u8]` + [`WorkerHeader`] →
//!   `[u8]` + [`CoordinatorHeader`]; the coordinator is the only server,
//!   because a request reaches every connected server (ICEORYX2.md).
//! - `biodyn/wake/coordinator`, `biodyn/wake/workers`: events that wake the
//!   other side, since request-response wakes nobody by itself.
//!
//! Every role opens services with the same limits (from [`RunSpec`]), so
//! whoever comes first creates them and the checks on open always pass.

use std::time::Duration;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, AllocationStrategy, Node, ServiceName};
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use super::protocol::{pack_index, CoordinatorHeader, StoreHeader, WorkerHeader};
use super::{IpcError, RunSpec};

/// First slice capacity of work messages; larger ones grow the segment
/// (power-of-two reallocation), so any item or result size works.
const INITIAL_WORK_SLICE: usize = 64 * 1024;

/// A request as the coordinator holds it until it answers.
pub type WorkRequest = ActiveRequest<ipc::Service, [u8], WorkerHeader, [u8], CoordinatorHeader>;
type WorkPending = PendingResponse<ipc::Service, [u8], WorkerHeader, [u8], CoordinatorHeader>;
type WorkService =
    request_response::PortFactory<ipc::Service, [u8], WorkerHeader, [u8], CoordinatorHeader>;

fn name(service: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(service).map_err(|e| IpcError::iceoryx("service name", e))
}

fn store_service(
    node: &Node<ipc::Service>,
    spec: &RunSpec,
) -> Result<publish_subscribe::PortFactory<ipc::Service, [f64], StoreHeader>, IpcError> {
    node.service_builder(&name("biodyn/store")?)
        .publish_subscribe::<[f64]>()
        .user_header::<StoreHeader>()
        .history_size(1)
        .subscriber_max_buffer_size(1)
        // Two: a publisher of a crashed run may linger until its cleanup.
        .max_publishers(2)
        .max_subscribers(spec.ports())
        .max_nodes(spec.ports())
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::iceoryx("open service biodyn/store", e))
}

fn work_service(node: &Node<ipc::Service>, spec: &RunSpec) -> Result<WorkService, IpcError> {
    node.service_builder(&name("biodyn/work")?)
        .request_response::<[u8], [u8]>()
        .request_user_header::<WorkerHeader>()
        .response_user_header::<CoordinatorHeader>()
        .max_servers(2)
        .max_clients(spec.ports())
        .max_nodes(spec.ports())
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .open_or_create()
        .map_err(|e| IpcError::iceoryx("open service biodyn/work", e))
}

fn event_service(
    node: &Node<ipc::Service>,
    spec: &RunSpec,
    service: &str,
) -> Result<event::PortFactory<ipc::Service>, IpcError> {
    node.service_builder(&name(service)?)
        .event()
        .max_listeners(spec.ports())
        .max_notifiers(spec.ports())
        .max_nodes(spec.ports())
        .open_or_create()
        .map_err(|e| IpcError::iceoryx(&format!("open service {service}"), e))
}

/// The publisher's side of the store service.
pub struct StorePublisher {
    publisher: Publisher<ipc::Service, [f64], StoreHeader>,
    header: StoreHeader,
}

impl StorePublisher {
    /// Opens the store service with room for one store of the given sizes.
    pub fn create(
        node: &Node<ipc::Service>,
        spec: &RunSpec,
        index_len: usize,
        data_len: usize,
    ) -> Result<Self, IpcError> {
        let header = StoreHeader::new(index_len, data_len);
        let publisher = store_service(node, spec)?
            .publisher_builder()
            .initial_max_slice_len(header.words().max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(|e| IpcError::iceoryx("create store publisher", e))?;
        Ok(Self { publisher, header })
    }

    /// Copies the store into shared memory and sends it (kept as history).
    pub fn publish(&self, index: &[u8], data: &[f64]) -> Result<(), IpcError> {
        if StoreHeader::new(index.len(), data.len()) != self.header {
            return Err(IpcError::StoreSize {
                expected: (self.header.index_len, self.header.data_len),
                got: (index.len() as u64, data.len() as u64),
            });
        }
        let packed: Vec<f64> = pack_index(index).collect();
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.header.words())
            .map_err(|e| IpcError::iceoryx("loan store sample", e))?;
        *sample.user_header_mut() = self.header;
        let words = packed.len();
        let sample = sample.write_from_fn(|i| {
            if i < words {
                packed[i]
            } else {
                data[i - words]
            }
        });
        sample
            .send()
            .map_err(|e| IpcError::iceoryx("send store", e))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last call and hands them
    /// the history: late workers get the store only through this.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(|e| IpcError::iceoryx("update store connections", e))
    }
}

/// A worker's side of the store service.
pub struct StoreSubscriber {
    subscriber: Subscriber<ipc::Service, [f64], StoreHeader>,
}

/// A received store: the shared-memory sample and its unpacked index.
pub struct Store {
    sample: Sample<ipc::Service, [f64], StoreHeader>,
    index: Vec<u8>,
    data_start: usize,
}

impl Store {
    /// The index bytes (JSON, the lead's format).
    pub fn index(&self) -> &[u8] {
        &self.index
    }

    /// The data values, read straight from shared memory.
    pub fn data(&self) -> &[f64] {
        &self.sample.payload()[self.data_start..]
    }
}

impl StoreSubscriber {
    /// Subscribes to the store, asking for the history sample.
    pub fn create(node: &Node<ipc::Service>, spec: &RunSpec) -> Result<Self, IpcError> {
        let subscriber = store_service(node, spec)?
            .subscriber_builder()
            .history_request(1)
            .buffer_size(1)
            .create()
            .map_err(|e| IpcError::iceoryx("create store subscriber", e))?;
        Ok(Self { subscriber })
    }

    /// The store, if it has arrived.
    pub fn try_receive(&self) -> Result<Option<Store>, IpcError> {
        let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| IpcError::iceoryx("receive store", e))?
        else {
            return Ok(None);
        };
        let header = *sample.user_header();
        let (index, data) = header.split(sample.payload())?;
        let data_start = sample.payload().len() - data.len();
        Ok(Some(Store {
            sample,
            index,
            data_start,
        }))
    }
}

/// The coordinator's ports: the single work server and both wake-up events.
pub struct CoordinatorPorts {
    server: Server<ipc::Service, [u8], WorkerHeader, [u8], CoordinatorHeader>,
    woken: Listener<ipc::Service>,
    wake_workers: Notifier<ipc::Service>,
}

impl CoordinatorPorts {
    /// Opens the work services and creates the server.
    pub fn create(node: &Node<ipc::Service>, spec: &RunSpec) -> Result<Self, IpcError> {
        let server = work_service(node, spec)?
            .server_builder()
            .initial_max_slice_len(INITIAL_WORK_SLICE)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| IpcError::iceoryx("create work server", e))?;
        let woken = event_service(node, spec, "biodyn/wake/coordinator")?
            .listener_builder()
            .create()
            .map_err(|e| IpcError::iceoryx("create coordinator listener", e))?;
        let wake_workers = event_service(node, spec, "biodyn/wake/workers")?
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::iceoryx("create worker notifier", e))?;
        Ok(Self {
            server,
            woken,
            wake_workers,
        })
    }

    /// The next request that has arrived, if any.
    pub fn receive(&self) -> Result<Option<WorkRequest>, IpcError> {
        self.server
            .receive()
            .map_err(|e| IpcError::iceoryx("receive work request", e))
    }

    /// Sleeps until a worker signals, a signal interrupts, or `timeout` passes.
    pub fn wait(&self, timeout: Duration) -> Result<(), IpcError> {
        timed_wait(&self.woken, timeout, "wait for workers")
    }

    /// Wakes the workers so they look for their responses.
    pub fn wake_workers(&self) -> Result<(), IpcError> {
        self.wake_workers
            .notify()
            .map(|_| ())
            .map_err(|e| IpcError::iceoryx("wake workers", e))
    }
}

/// Answers a request with a header and payload bytes.
pub fn respond(
    request: &WorkRequest,
    header: CoordinatorHeader,
    payload: &[u8],
) -> Result<(), IpcError> {
    let mut response = request
        .loan_slice_uninit(payload.len())
        .map_err(|e| IpcError::iceoryx("loan response", e))?;
    *response.user_header_mut() = header;
    response
        .write_from_slice(payload)
        .send()
        .map_err(|e| IpcError::iceoryx("send response", e))
}

/// A worker's ports: the work client and both wake-up events.
pub struct WorkerPorts {
    client: Client<ipc::Service, [u8], WorkerHeader, [u8], CoordinatorHeader>,
    wake_coordinator: Notifier<ipc::Service>,
    woken: Listener<ipc::Service>,
}

/// A coordinator response, copied out of shared memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// The header as received (not yet checked; see [`CoordinatorHeader::decode`]).
    pub header: CoordinatorHeader,
    /// The payload bytes.
    pub payload: Vec<u8>,
}

impl WorkerPorts {
    /// Opens the work services and creates the client.
    pub fn create(node: &Node<ipc::Service>, spec: &RunSpec) -> Result<Self, IpcError> {
        let client = work_service(node, spec)?
            .client_builder()
            .initial_max_slice_len(INITIAL_WORK_SLICE)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| IpcError::iceoryx("create work client", e))?;
        let wake_coordinator = event_service(node, spec, "biodyn/wake/coordinator")?
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::iceoryx("create coordinator notifier", e))?;
        let woken = event_service(node, spec, "biodyn/wake/workers")?
            .listener_builder()
            .create()
            .map_err(|e| IpcError::iceoryx("create worker listener", e))?;
        Ok(Self {
            client,
            wake_coordinator,
            woken,
        })
    }

    /// Sends one request and waits for its response.
    ///
    /// Waits in slices of `tick`; before each slice `keep_waiting` is asked,
    /// and `Ok(None)` is returned once it says no (the coordinator went away).
    pub fn call(
        &self,
        header: WorkerHeader,
        payload: &[u8],
        tick: Duration,
        keep_waiting: &dyn Fn() -> bool,
    ) -> Result<Option<Reply>, IpcError> {
        let pending = self.send(header, payload)?;
        loop {
            if let Some(reply) = take_reply(&pending)? {
                return Ok(Some(reply));
            }
            if !pending.is_connected() {
                // The server may drop the request between our receive and
                // this check (ICEORYX2.md): look once more before giving up.
                return match take_reply(&pending)? {
                    Some(reply) => Ok(Some(reply)),
                    // A coordinator that is stopping may close requests.
                    None if !keep_waiting() => Ok(None),
                    None => Err(IpcError::Disconnected),
                };
            }
            if !keep_waiting() {
                return Ok(None);
            }
            timed_wait(&self.woken, tick, "wait for the coordinator")?;
        }
    }

    fn send(&self, header: WorkerHeader, payload: &[u8]) -> Result<WorkPending, IpcError> {
        let mut request = self
            .client
            .loan_slice_uninit(payload.len())
            .map_err(|e| IpcError::iceoryx("loan request", e))?;
        *request.user_header_mut() = header;
        let pending = request
            .write_from_slice(payload)
            .send()
            .map_err(|e| IpcError::iceoryx("send request", e))?;
        self.wake_coordinator
            .notify()
            .map_err(|e| IpcError::iceoryx("wake coordinator", e))?;
        Ok(pending)
    }
}

/// Waits on `listener`; an interrupting signal (EINTR) counts as a wake-up,
/// so the caller's loop can look at its cancel flag.
fn timed_wait(
    listener: &Listener<ipc::Service>,
    timeout: Duration,
    what: &str,
) -> Result<(), IpcError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(IpcError::iceoryx(what, e)),
    }
}

fn take_reply(pending: &WorkPending) -> Result<Option<Reply>, IpcError> {
    Ok(pending
        .receive()
        .map_err(|e| IpcError::iceoryx("receive response", e))?
        .map(|response| Reply {
            header: *response.user_header(),
            payload: response.payload().to_vec(),
        }))
}
