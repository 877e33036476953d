//! What every subcommand shares: the bundled datasets, progress display,
//! the `--out`/`--force` rule and the writing of the outputs, loading a
//! dataset, the worker pool, and cancellation (SIGINT / SIGTERM).

use crate::roles;
use anyhow::Context;
use biodyn::contract::{rename_store, Contract, ContractError, SiteMap};
use biodyn::fit::{ModelSpec, TargetStore};
use biodyn::ipc::{ChildCommand, Pool, PoolError, PoolEvent, PoolOptions};
use biodyn::preprocess::{Align, PreprocessOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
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

/// Refuses to overwrite a user's file unless asked (`--force`): fails
/// naming the first of `paths` that exists. The one no-overwrite rule of
/// every subcommand; checked before the work starts and again by
/// [`Outputs::write`].
pub fn check_new<'a>(
    paths: impl IntoIterator<Item = &'a PathBuf>,
    force: bool,
) -> anyhow::Result<()> {
    match paths.into_iter().find(|p| !force && p.exists()) {
        Some(p) => Err(exists(p)),
        None => Ok(()),
    }
}

/// The refusal of an existing file.
fn exists(path: &Path) -> anyhow::Error {
    anyhow::anyhow!("{} exists; pass --force to overwrite it", path.display())
}

/// [`check_new`] of the `--out` file, if any.
pub fn check_out(out: &Option<PathBuf>, force: bool) -> anyhow::Result<()> {
    check_new(out, force)
}

/// [`check_new`] of the `--out` file and the plot files `files` in the
/// `--plots` directory, if any: before any work.
pub fn check_outputs(
    out: &Option<PathBuf>,
    plots: &Option<PathBuf>,
    files: &[&str],
    force: bool,
) -> anyhow::Result<()> {
    let plot_files = plots.iter().flat_map(|d| files.iter().map(|f| d.join(f)));
    check_new(
        &out.iter().cloned().chain(plot_files).collect::<Vec<_>>(),
        force,
    )
}

/// The files a subcommand writes at its end (the `--out` report, plots):
/// all are checked before any is written, so a refusal leaves nothing
/// half-written.
#[derive(Default)]
pub struct Outputs {
    /// Directories to create first.
    dirs: Vec<PathBuf>,
    /// `(what, path, text)` in the order written.
    files: Vec<(&'static str, PathBuf, String)>,
}

impl Outputs {
    /// Adds the `--out` report.
    pub fn report(&mut self, path: &Path, text: String) {
        self.files.push(("report", path.to_path_buf(), text));
    }

    /// Adds the plot documents `svgs` as files of `dir` (created if missing).
    pub fn svgs(&mut self, dir: &Path, svgs: Vec<biodyn::plots::Svg>) {
        self.dirs.push(dir.to_path_buf());
        for s in svgs {
            self.files.push(("plot", dir.join(s.name), s.text));
        }
    }

    /// Writes every file and says so on stderr; nothing once interrupted
    /// ([`Interrupted`]); without `force`, none if any exists (checked for all first, then again per file with
    /// `create_new`; should a file appear in between, the files this call
    /// created are removed).
    pub fn write(self, force: bool) -> anyhow::Result<()> {
        for (what, path) in self.write_silently(force)? {
            eprintln!("{what} written to {}", path.display());
        }
        Ok(())
    }

    /// [`Outputs::write`] without the messages; returns what was written.
    fn write_silently(self, force: bool) -> anyhow::Result<Vec<(&'static str, PathBuf)>> {
        check_interrupted()?;
        check_new(self.files.iter().map(|(_, p, _)| p), force)?;
        for d in &self.dirs {
            std::fs::create_dir_all(d)
                .with_context(|| format!("cannot create directory {}", d.display()))?;
        }
        let mut created = Vec::new();
        for (_, path, text) in &self.files {
            if let Err(e) = write_file(path, text, force, &mut created) {
                if !force {
                    for p in &created {
                        let _ = std::fs::remove_file(p);
                    }
                }
                return Err(e);
            }
        }
        Ok(self.files.into_iter().map(|(w, p, _)| (w, p)).collect())
    }
}

/// Writes `text` to `path`, without `force` only as a new file; the path
/// goes to `created` once the file exists.
fn write_file(
    path: &Path,
    text: &str,
    force: bool,
    created: &mut Vec<PathBuf>,
) -> anyhow::Result<()> {
    use std::io::Write;
    let file = if force {
        std::fs::File::create(path)
    } else {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
    };
    let mut f = match file {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(exists(path)),
        f => f.with_context(|| format!("cannot write {}", path.display()))?,
    };
    created.push(path.to_path_buf());
    f.write_all(text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes `text` to `path` (refusing an existing file without `force`).
pub fn write_out(path: &Path, text: &str, force: bool) -> anyhow::Result<()> {
    let mut o = Outputs::default();
    o.report(path, text.to_string());
    o.write_silently(force).map(drop)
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

/// The data–model contract of dataset `dir` and model `spec`: `sites`
/// checked against both (a bad map is a usage error naming the manifest),
/// `store` renamed onto the model's sites and masses, and with `place` the
/// placement hint on that target of `store` (published parameters). The
/// warnings go to stderr too.
pub fn join(
    dir: &Path,
    sites: &SiteMap,
    spec: &ModelSpec,
    store: &mut TargetStore,
    place: Option<usize>,
) -> anyhow::Result<Contract> {
    let manifest = read_manifest(dir)?;
    let mut contract = contract_of(dir, &manifest, sites, spec)?;
    if store.index().preprocessing.mode == biodyn::preprocess::Mode::Continuous {
        contract.with_roads(&manifest);
    }
    rename_store(store, sites, &spec.name)?;
    if let Some(target) = place {
        let model = spec.build(&store.view(), target)?;
        contract
            .place(&model, &store.view(), target)
            .with_context(|| format!("{}", dir.join("manifest.json").display()))?;
    }
    for w in &contract.warnings {
        eprintln!("warning: {w}");
    }
    Ok(contract)
}

/// The manifest of dataset `dir`.
pub fn read_manifest(dir: &Path) -> anyhow::Result<biodyn::dataset::Manifest> {
    biodyn::dataset::read_manifest(dir)
        .with_context(|| format!("cannot read {}", dir.join("manifest.json").display()))
}

/// [`Contract::new`], a bad `--sites` a usage error naming the manifest.
pub fn contract_of(
    dir: &Path,
    manifest: &biodyn::dataset::Manifest,
    sites: &SiteMap,
    spec: &ModelSpec,
) -> anyhow::Result<Contract> {
    let at = dir.join("manifest.json");
    Contract::new(sites, manifest, &spec.name, &spec.effects).map_err(|e| match e {
        ContractError::Model(_) | ContractError::Simulation(_) => {
            anyhow::Error::from(e).context(format!("{}, model {}", at.display(), spec.name))
        }
        e => Usage(format!("{}: {e}", at.display())).into(),
    })
}

/// The run was interrupted (SIGINT / SIGTERM): exits 130, writes nothing.
#[derive(Debug)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// The cancellation flag and its handler's installation, once a process.
static CANCEL: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();

/// The process's cancellation flag, set by SIGINT / SIGTERM (the handler
/// is installed on the first call; a process has one).
pub fn cancel_flag() -> anyhow::Result<Arc<AtomicBool>> {
    CANCEL
        .get_or_init(|| {
            let cancel = Arc::new(AtomicBool::new(false));
            let flag = cancel.clone();
            ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
                .map(|()| cancel)
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|e| anyhow::anyhow!("cannot install the SIGINT/SIGTERM handler: {e}"))
}

/// Fails with [`Interrupted`] once SIGINT / SIGTERM came (to a process
/// that installed [`cancel_flag`]'s handler).
pub fn check_interrupted() -> anyhow::Result<()> {
    match CANCEL.get() {
        Some(Ok(flag)) if flag.load(Ordering::Relaxed) => Err(Interrupted.into()),
        _ => Ok(()),
    }
}

/// Whether `e` is a cancellation: [`Interrupted`], or the pool's
/// [`PoolError::Cancelled`] anywhere in its chain of sources.
pub fn is_interrupted(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<Interrupted>() || matches!(c.downcast_ref::<PoolError>(), Some(PoolError::Cancelled))
    })
}

/// Runs the fit `plan` ([`biodyn::fit::run()`]) on the targets of `store`
/// with a pool of `workers` ([`start_pool`]), its progress on `progress`.
/// The pool (its workers and shared memory) is released before the
/// appraisal, which needs only the targets.
pub fn fit_on_pool<P: biodyn::fit::run::Plan>(
    plan: &P,
    store: &TargetStore,
    workers: Option<usize>,
    progress: &Progress,
) -> anyhow::Result<P::Fitted> {
    let view = store.view();
    let fits = {
        let mut pool = start_pool(store, workers)?;
        let mut backend = biodyn::ipc::PoolBackend {
            pool: &mut pool,
            progress: &|done, total| progress.items(done, total),
        };
        plan.fit(&view, &mut backend, &mut |p| progress.stage(p))?
    };
    Ok(plan.appraise(&view, fits)?)
}

/// Starts the worker pool for `store` with `workers` processes, cancelled
/// by SIGINT / SIGTERM ([`cancel_flag`]: the pool then stops its children
/// and removes the run's shared memory). The children are this very
/// executable in its hidden `publisher` and `worker` roles, so the
/// coordinator needs no sibling binaries; what the pool notices goes to
/// stderr.
pub fn start_pool(store: &TargetStore, workers: Option<usize>) -> anyhow::Result<Pool> {
    let me = std::env::current_exe().context("cannot locate the coordinator's own executable")?;
    let mut opts = PoolOptions {
        cancel: Some(cancel_flag()?),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn svg(name: &'static str, text: &str) -> biodyn::plots::Svg {
        biodyn::plots::Svg {
            name,
            text: text.to_string(),
        }
    }

    /// The `--out` report and two plots in `dir/plots`.
    fn outputs(dir: &Path, v: &str) -> Outputs {
        let mut o = Outputs::default();
        o.report(&dir.join("report.json"), format!("report {v}"));
        o.svgs(
            &dir.join("plots"),
            vec![
                svg("a.svg", &format!("a {v}")),
                svg("b.svg", &format!("b {v}")),
            ],
        );
        o
    }

    fn read(dir: &Path) -> [Option<String>; 3] {
        ["report.json", "plots/a.svg", "plots/b.svg"]
            .map(|f| std::fs::read_to_string(dir.join(f)).ok())
    }

    #[test]
    fn no_output_is_written_if_any_exists_without_force() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        outputs(dir, "1").write(false).unwrap();
        let first = read(dir);
        assert_eq!(first[2].as_deref(), Some("b 1"));
        // Only the last plot is left: the report and the first plot are not
        // rewritten either, and the refusal names the existing file.
        std::fs::remove_file(dir.join("report.json")).unwrap();
        std::fs::remove_file(dir.join("plots/a.svg")).unwrap();
        let e = outputs(dir, "2").write(false).unwrap_err().to_string();
        let b = dir.join("plots/b.svg");
        assert_eq!(
            e,
            format!("{} exists; pass --force to overwrite it", b.display())
        );
        assert_eq!(read(dir), [None, None, Some("b 1".to_string())]);
        outputs(dir, "3").write(true).unwrap();
        assert_eq!(
            read(dir),
            ["report 3", "a 3", "b 3"].map(|s| Some(s.to_string()))
        );
    }

    #[test]
    fn a_plot_directory_that_is_a_file_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("plots"), "x").unwrap();
        let e = outputs(tmp.path(), "1").write(false).unwrap_err();
        assert!(format!("{e:#}").contains("plots"), "{e:#}");
        assert!(!tmp.path().join("report.json").exists());
    }

    #[test]
    fn the_pre_check_names_an_existing_plot_file() {
        let tmp = tempfile::tempdir().unwrap();
        let plots = Some(tmp.path().to_path_buf());
        std::fs::write(tmp.path().join("b.svg"), "mine").unwrap();
        let out = Some(tmp.path().join("new.json"));
        let e = check_outputs(&out, &plots, &["a.svg", "b.svg"], false).unwrap_err();
        assert!(e.to_string().contains("b.svg exists"), "{e}");
        check_outputs(&out, &plots, &["a.svg", "b.svg"], true).unwrap();
        check_outputs(&out, &None, &["a.svg", "b.svg"], false).unwrap();
    }
}
