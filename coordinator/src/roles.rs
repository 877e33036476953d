//! The coordinator's own child roles, as hidden subcommands: its worker
//! pool re-executes this very binary as `coordinator publisher …` and
//! `coordinator worker …` (the run's `--prefix P --capacity N` appended),
//! so `cargo run -p coordinator` needs no sibling binaries. Both call the
//! library's entry points ([`biodyn::ipc::roles`]), as the stand-alone
//! `publisher` and `worker` binaries do.

use anyhow::Context;
use biodyn::ipc::protocol::read_store;
use biodyn::ipc::roles::{publish, work, WorkerEnd, WorkerOptions};
use biodyn::ipc::run::stdin_closed;
use biodyn::ipc::RunSpec;
use clap::Args;
use std::process::ExitCode;
use std::time::Duration;

/// Subcommand of the publisher role.
pub const PUBLISHER: &str = "publisher";
/// Subcommand of the worker role.
pub const WORKER: &str = "worker";
/// Exit code of a worker the coordinator refused.
const REFUSED: u8 = 3;

/// The run a child serves (what [`RunSpec::args`] writes).
#[derive(Args, Debug, Clone)]
pub struct RoleArgs {
    /// iceoryx2 prefix of the run.
    #[arg(long)]
    prefix: String,
    /// Number of worker slots the services are sized for.
    #[arg(long)]
    capacity: usize,
}

impl RoleArgs {
    fn spec(&self) -> RunSpec {
        RunSpec {
            prefix: self.prefix.clone(),
            capacity: self.capacity,
        }
    }
}

/// `coordinator publisher`: publishes the store written to stdin until
/// stdin closes.
pub fn publisher(args: &RoleArgs) -> anyhow::Result<ExitCode> {
    let (index, data) =
        read_store(std::io::stdin().lock()).context("reading the target store from stdin")?;
    publish(
        &args.spec(),
        &index,
        &data,
        &stdin_closed(),
        Duration::from_millis(10),
    )?;
    Ok(ExitCode::SUCCESS)
}

/// `coordinator worker`: computes items until the pool says done, refuses
/// it, or closes stdin.
pub fn worker(args: &RoleArgs) -> anyhow::Result<ExitCode> {
    match work(&args.spec(), &WorkerOptions::default(), &stdin_closed())? {
        WorkerEnd::Done | WorkerEnd::Stopped => Ok(ExitCode::SUCCESS),
        WorkerEnd::Refused(reason) => {
            eprintln!("coordinator worker: error: refused by the coordinator: {reason}");
            Ok(ExitCode::from(REFUSED))
        }
    }
}
