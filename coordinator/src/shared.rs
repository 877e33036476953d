//! What every subcommand shares: the bundled datasets, progress display,
//! the `--out`/`--force` rule, loading a dataset, and the worker pool with
//! its Ctrl-C handling.

use crate::roles;
use anyhow::Context;
use biodyn::fit::TargetStore;
use biodyn::ipc::{ChildCommand, Pool, PoolEvent, PoolOptions};
use biodyn::preprocess::{Align, PreprocessOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

/// A command line that asks for something impossible (found after clap
/// parsed it): exits 2, like clap's own usage errors.
#[derive(Debug)]
pub struct Usage(pub String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Returns early with a [`Usage`] error: `usage!("--x {}: expected …", v)`.
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err($crate::shared::Usage(format!($($arg)*)).into())
    };
}
pub(crate) use usage;

/// The bundled default campaign (the bump study's).
pub fn default_dataset() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/bump40")
}

/// Progress on a terminal (a bar) or in logs (a line per stage).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    /// A bar when stderr is a terminal, plain lines otherwise.
    pub fn new() -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template("{msg:>18} [{bar:40}] {pos}/{len} items")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Progress { bar }
    }

    /// Shows item progress within a stage.
    pub fn items(&self, done: usize, total: usize) {
        if let Some(b) = &self.bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    }

    /// Reports a finished stage.
    pub fn stage(&self, p: &biodyn::fit::Progress) {
        match &self.bar {
            Some(b) => b.set_message(p.stage.clone()),
            None => eprintln!(
                "{}: {} jobs, {} evaluations so far",
                p.stage, p.jobs, p.evaluations
            ),
        }
    }

    /// Reports a stage by name.
    pub fn note(&self, stage: &str) {
        match &self.bar {
            Some(b) => b.set_message(stage.to_string()),
            None => eprintln!("{stage}"),
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Refuses to overwrite a user's file unless asked: checked before the
/// work starts, and again at the end with `create_new`.
pub fn check_out(out: &Option<PathBuf>, force: bool) -> anyhow::Result<()> {
    if let Some(p) = out {
        if p.exists() && !force {
            anyhow::bail!("{} exists; pass --force to overwrite it", p.display());
        }
    }
    Ok(())
}

/// Writes `text` to `path` (refusing an existing file without `force`).
pub fn write_out(path: &Path, text: &str, force: bool) -> anyhow::Result<()> {
    use std::io::Write;
    let mut f = if force {
        std::fs::File::create(path)
    } else {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
    }
    .with_context(|| format!("cannot write {}", path.display()))?;
    f.write_all(text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Loads and preprocesses a dataset into fit targets (`align`: onset,
/// none, or chosen from the manifest and the data).
/// Clipped samples are reported on stderr, naming trial and channel.
pub fn load_targets(dir: &Path, trials: bool, align: Align) -> anyhow::Result<TargetStore> {
    let opts = PreprocessOptions {
        align,
        ..PreprocessOptions::default()
    };
    load_targets_with(dir, trials, &opts)
}

/// [`load_targets`] with every preprocessing option given.
pub fn load_targets_with(
    dir: &Path,
    trials: bool,
    opts: &PreprocessOptions,
) -> anyhow::Result<TargetStore> {
    let (store, warnings) = TargetStore::load_with(dir, trials, opts)
        .with_context(|| format!("cannot use dataset {}", dir.display()))?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(store)
}

/// The process's Ctrl-C / SIGTERM flag, its handler installed on first use:
/// one for every pool the process starts (a sharded fit starts one per
/// shard, and a second handler cannot be installed).
fn cancel_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = cancel.clone();
        // Best effort: without a handler, Ctrl-C kills the process (and its
        // children by their parent-death signal).
        let _ = ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed));
        cancel
    })
    .clone()
}

/// Starts the worker pool for `store` with `workers` processes and a
/// Ctrl-C handler that cancels the run (the pool then stops its children
/// and removes the run's shared memory). The children are this very
/// executable in its hidden `publisher` and `worker` roles, so the
/// coordinator needs no sibling binaries; what the pool notices goes to
/// stderr.
pub fn start_pool(store: &TargetStore, workers: Option<usize>) -> anyhow::Result<Pool> {
    let me = std::env::current_exe().context("cannot locate the coordinator's own executable")?;
    let mut opts = PoolOptions {
        cancel: Some(cancel_flag()),
        events: Some(Arc::new(|e: &PoolEvent| eprintln!("coordinator: {e}"))),
        ..PoolOptions::new(
            ChildCommand::program(&me, &[roles::PUBLISHER]),
            ChildCommand::program(&me, &[roles::WORKER]),
        )
    };
    if let Some(n) = workers {
        if n == 0 {
            usage!("--workers must be at least 1");
        }
        opts.workers = n;
    }
    Ok(Pool::start(opts, store.to_parts())?)
}

/// A plot error, with the flag that overrides the no-overwrite rule.
pub fn plot_error(e: biodyn::plots::PlotError) -> anyhow::Error {
    match e {
        biodyn::plots::PlotError::Exists(p) => {
            anyhow::anyhow!("{} exists; pass --force to overwrite it", p.display())
        }
        e => e.into(),
    }
}
