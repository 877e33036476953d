//! `worker`: computes work items for the coordinator.
//!
//! Reads the run's target store zero-copy from shared memory, then pulls
//! items: "hello" first, then "result of item i" until the coordinator
//! answers "done" or "refused", or closes the worker's stdin.
//! Exit codes: 0 done, 1 error, 2 refused by the coordinator.

use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use biodyn::fit::TargetView;
use biodyn::ipc::ports::{StoreSubscriber, WorkerPorts};
use biodyn::ipc::protocol::{CoordinatorKind, WorkerHeader, WorkerKind};
use biodyn::ipc::run::stdin_closed;
use biodyn::ipc::{RunSpec, PROTOCOL_VERSION};
use clap::Parser;

/// How often a waiting worker checks whether it should stop.
const TICK: Duration = Duration::from_millis(100);

/// Works on items of one run.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// iceoryx2 prefix of the run.
    #[arg(long)]
    prefix: String,
    /// Number of worker slots the services are sized for.
    #[arg(long, default_value_t = 8)]
    capacity: usize,
    /// How long to wait for the target store, seconds.
    #[arg(long, default_value_t = 30)]
    store_timeout_s: u64,
    /// Protocol version to announce; only for testing the version check.
    #[arg(long, hide = true, default_value_t = PROTOCOL_VERSION)]
    protocol_version: u32,
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("worker: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let args = Args::parse();
    let spec = RunSpec {
        prefix: args.prefix,
        capacity: args.capacity,
    };
    let stop = stdin_closed();
    let keep_waiting = || !stop.load(Ordering::Relaxed);
    let node = spec.node()?;
    let subscriber = StoreSubscriber::create(&node, &spec)?;
    let ports = WorkerPorts::create(&node, &spec)?;
    let timeout = Duration::from_secs(args.store_timeout_s);
    let start = Instant::now();
    let store = loop {
        if let Some(store) = subscriber.try_receive()? {
            break store;
        }
        if !keep_waiting() {
            return Ok(ExitCode::SUCCESS);
        }
        if start.elapsed() > timeout {
            bail!(
                "no target store arrived within {timeout:?} (run prefix {})",
                spec.prefix
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    // The targets are read in place from shared memory for the whole run.
    let view = TargetView::from_parts(store.index(), store.data())
        .context("the published targets are unreadable")?;
    let pid = std::process::id();
    let mut header = WorkerHeader::new(WorkerKind::Hello, pid, 0, 0);
    header.version = args.protocol_version;
    let mut payload = Vec::new();
    loop {
        let Some(reply) = ports.call(header, &payload, TICK, &keep_waiting)? else {
            return Ok(ExitCode::SUCCESS);
        };
        let kind = reply
            .header
            .decode(&reply.payload)
            .context("malformed message from the coordinator")?;
        match kind {
            CoordinatorKind::Done => return Ok(ExitCode::SUCCESS),
            CoordinatorKind::Refused => {
                eprintln!(
                    "worker: error: refused by the coordinator: {}",
                    String::from_utf8_lossy(&reply.payload)
                );
                return Ok(ExitCode::from(2));
            }
            CoordinatorKind::Item => {
                let id = reply.header.item_id;
                (header, payload) = match biodyn::fit::handle(&reply.payload, &view) {
                    Ok(result) => (
                        WorkerHeader::new(WorkerKind::Result, pid, id, result.len()),
                        result,
                    ),
                    Err(e) => {
                        let message = e.to_string().into_bytes();
                        (
                            WorkerHeader::new(WorkerKind::Failed, pid, id, message.len()),
                            message,
                        )
                    }
                };
                header.version = args.protocol_version;
            }
        }
    }
}
