//! `publisher`: puts one target store into the run's shared memory and keeps
//! it available to workers that connect later.
//!
//! Started by the coordinator, which writes the store to its stdin
//! (`biodyn::ipc::protocol::write_store`) and closes stdin to stop it.
//! Stand-alone, `publisher --dataset DIR --prefix P` loads and preprocesses
//! the dataset itself and publishes until Ctrl-C; workers started with
//! `worker --prefix P` then read it.
//! iceoryx2 delivers history to a late subscriber only when the publisher
//! updates its connections, hence the polling loop (ICEORYX2.md).

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use biodyn::fit::TargetStore;
use biodyn::ipc::protocol::read_store;
use biodyn::ipc::roles::publish;
use biodyn::ipc::run::stdin_closed;
use biodyn::ipc::RunSpec;
use clap::Parser;

/// Publishes a target store for the workers of one run.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// iceoryx2 prefix of the run.
    #[arg(long)]
    prefix: String,
    /// Number of worker slots the services are sized for.
    #[arg(long, default_value_t = 8)]
    capacity: usize,
    /// Load and preprocess this dataset instead of reading a store from stdin.
    #[arg(long)]
    dataset: Option<std::path::PathBuf>,
    /// With --dataset: publish single trials too, not only the averages.
    #[arg(long)]
    trials: bool,
    /// With --dataset: `onset` (align and average), `none` (whole records)
    /// or `auto` (from the manifest and the data).
    #[arg(long, default_value = "auto")]
    align: biodyn::preprocess::Align,
    /// Interval between connection updates for late workers, milliseconds.
    #[arg(long, default_value_t = 10)]
    poll_ms: u64,
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("publisher: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let spec = RunSpec {
        prefix: args.prefix,
        capacity: args.capacity,
    };
    let poll = Duration::from_millis(args.poll_ms);
    let Some(dir) = &args.dataset else {
        let (index, data) =
            read_store(std::io::stdin().lock()).context("reading the target store from stdin")?;
        return Ok(publish(&spec, &index, &data, &stdin_closed(), poll)?);
    };
    let (store, warnings) = TargetStore::load(dir, args.trials, args.align)
        .with_context(|| format!("cannot use dataset {}", dir.display()))?;
    for w in warnings {
        eprintln!("publisher: warning: {w}");
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("cannot install the Ctrl-C handler")?;
    eprintln!(
        "publisher: serving {} for run prefix {}; Ctrl-C stops",
        dir.display(),
        spec.prefix
    );
    let (index, data) = store.to_parts();
    drop(store);
    publish(&spec, &index, &data, &stop, poll)?;
    // Stand-alone, this process owns the run: remove what iceoryx2 leaves
    // of it (the coordinator does this for the runs it starts).
    spec.remove_leftovers()?;
    Ok(())
}
