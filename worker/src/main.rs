//! `worker`: computes work items for the coordinator
//! ([`biodyn::ipc::roles::work`]).
//!
//! Reads the run's target store zero-copy from shared memory, then pulls
//! items: "hello" first, then "result of item i" until the coordinator
//! answers "done" or "refused", or closes the worker's stdin.
//! Exit codes: 0 done, 1 error, 2 usage error, 3 refused by the coordinator.

use std::process::ExitCode;
use std::time::Duration;

use biodyn::ipc::roles::{work, WorkerEnd, WorkerOptions};
use biodyn::ipc::run::stdin_closed;
use biodyn::ipc::{RunSpec, PROTOCOL_VERSION};
use clap::Parser;

/// mimalloc, as in the `coordinator` binary (its `ALLOCATOR`, and why).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Exit code of a worker the coordinator refused.
const REFUSED: u8 = 3;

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
    let args = Args::parse();
    let spec = RunSpec {
        prefix: args.prefix,
        capacity: args.capacity,
    };
    let options = WorkerOptions {
        store_timeout: Duration::from_secs(args.store_timeout_s),
        protocol_version: args.protocol_version,
    };
    match work(&spec, &options, &stdin_closed()) {
        Ok(WorkerEnd::Done | WorkerEnd::Stopped) => ExitCode::SUCCESS,
        Ok(WorkerEnd::Refused(reason)) => {
            eprintln!("worker: error: refused by the coordinator: {reason}");
            ExitCode::from(REFUSED)
        }
        Err(e) => {
            eprintln!("worker: error: {:#}", anyhow::Error::from(e));
            ExitCode::from(1)
        }
    }
}
