//! `coordinator diagnose`: the sim-to-real gap diagnosis of a dataset
//! (`biodyn::diagnose`), every fit on the worker processes.

use crate::shared::{
    check_outputs, contract_of, default_dataset, start_pool, usage, Outputs, Progress,
};
use anyhow::Context;
use biodyn::contract::{rename_manifest, Contract, SiteMap};
use biodyn::dataset;
use biodyn::diagnose::{self, DiagnoseError, DiagnoseOptions, Reference};
use biodyn::fit::ModelSpec;
use biodyn::fit::TargetStore;
use biodyn::ipc::PoolBackend;
use biodyn::key::Key;
use biodyn::model::effects::Effect;
use biodyn::plots::diagnosis as plots;
use biodyn::preprocess::{preprocess, Align, Mode, PreprocessOptions, Preprocessed};
use biodyn::work::Backend;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of a diagnosis.
#[derive(Args, Debug, Clone)]
pub struct DiagnoseArgs {
    /// Dataset directory (wbv-dataset/1); default: the bundled speed-bump campaign.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Base model of the library.
    #[arg(long, default_value = "bump-2dof")]
    pub model: String,
    /// Dataset names mapped onto the model's sites and masses,
    /// `NAME=SITE[,…]` (as `coordinator fit --sites`).
    #[arg(long, default_value = "")]
    pub sites: SiteMap,
    /// Candidate effects, comma-separated; default: the whole catalogue.
    #[arg(long, value_delimiter = ',')]
    pub candidates: Vec<Effect>,
    /// Worker processes; default: the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Bootstrap replicates (random re-splits) of the gap test's null distribution.
    #[arg(long, default_value_t = DiagnoseOptions::default().null_splits)]
    pub null_splits: usize,
    /// Nelder–Mead iterations of the nonlinear candidates (RK4: the dearest fits).
    #[arg(long, default_value_t = DiagnoseOptions::default().nonlinear_polish_iters)]
    pub nonlinear_polish_iters: u64,
    /// Validation only: a generated set's answer key (wbv-key/1); its effect
    /// is refitted from the true values after the diagnosis and reported
    /// beside the verdict (which never reads it).
    #[arg(long)]
    pub reference_key: Option<PathBuf>,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write SVG plots of the diagnosis into this directory (created if
    /// missing): residual_map.svg, spectra.svg, timeseries.svg.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Trials: `onset` (align on the event and average: the transient
    /// diagnosis), `none` (each trial's whole record: held out by runs) or
    /// `auto` (from the manifest and the data).
    #[arg(long, default_value = "auto")]
    pub align: Align,
    /// Overwrite `--out` and the plot files if they exist.
    #[arg(long)]
    pub force: bool,
}

/// `coordinator diagnose`.
pub fn run(args: &DiagnoseArgs) -> anyhow::Result<ExitCode> {
    check_outputs(&args.out, &args.plots, &plots::FILES, args.force)?;
    let prepared = prepare(args)?;
    let opts = options(args)?;
    if prepared.pre.header.mode.mode == Mode::Continuous {
        return run_continuous(args, prepared, &opts);
    }
    let Prepared {
        dir,
        ds,
        pre,
        contract,
        started,
    } = prepared;
    let mut design = diagnose::design(&ds, &pre, opts.null_splits)
        .with_context(|| format!("cannot diagnose {}", dir.display()))?;
    let store = design.store.clone();
    let mut report = on_pool(&store, args.workers, &dir, |exec, progress| {
        diagnose::diagnose(&mut design, exec, &opts, progress)
    })?;
    report.contract = contract;
    let json = serde_json::to_string_pretty(&report)?;
    let mut outputs = printed(args, &report.to_table(), json, started);
    if let Some(dir) = &args.plots {
        outputs.svgs(dir, plots::render(&report)?);
    }
    outputs.write(args.force)?;
    Ok(ExitCode::SUCCESS)
}

/// A dataset read, renamed onto the model and preprocessed.
struct Prepared {
    /// Its directory.
    dir: PathBuf,
    /// The dataset, its names mapped onto the model's.
    ds: dataset::Dataset,
    /// Its trials preprocessed.
    pre: Preprocessed,
    /// How the data were joined to the model.
    contract: Contract,
    /// When the command started.
    started: std::time::Instant,
}

/// Reads, renames and preprocesses the dataset of `args`.
fn prepare(args: &DiagnoseArgs) -> anyhow::Result<Prepared> {
    let dir = args.dataset.clone().unwrap_or_else(default_dataset);
    let started = std::time::Instant::now();
    let mut ds =
        dataset::read(&dir).with_context(|| format!("cannot load dataset {}", dir.display()))?;
    let contract = contract_of(
        &dir,
        &ds.manifest,
        &args.sites,
        &ModelSpec::named(&args.model),
    )?;
    rename_manifest(&mut ds.manifest, &args.sites, &args.model)?;
    let pre = preprocess(
        &ds,
        &PreprocessOptions {
            align: args.align,
            ..PreprocessOptions::default()
        },
    )
    .with_context(|| format!("cannot preprocess {}", dir.display()))?;
    Ok(Prepared {
        dir,
        ds,
        pre,
        contract,
        started,
    })
}

/// The diagnosis's settings from `args`; usage errors for a null too
/// small, a `none` candidate.
fn options(args: &DiagnoseArgs) -> anyhow::Result<DiagnoseOptions> {
    let mut opts = DiagnoseOptions {
        model: args.model.clone(),
        null_splits: args.null_splits,
        nonlinear_polish_iters: args.nonlinear_polish_iters,
        ..DiagnoseOptions::default()
    };
    if args.null_splits < 100 {
        usage!("--null-splits must be at least 100 (the critical value is a tail quantile)");
    }
    if args.candidates.contains(&Effect::None) {
        usage!("--candidates: `none` is not a candidate");
    }
    if !args.candidates.is_empty() {
        opts.candidates = args.candidates.clone();
    }
    opts.reference = match &args.reference_key {
        Some(p) => read_key(p)?,
        None => None,
    };
    Ok(opts)
}

/// Prints the report's `table` and the time since `started`; the outputs
/// to write: the JSON report `json` for `--out`.
fn printed(args: &DiagnoseArgs, table: &str, json: String, started: std::time::Instant) -> Outputs {
    print!("{table}");
    eprintln!("diagnosis took {:.2} s", started.elapsed().as_secs_f64());
    let mut outputs = Outputs::default();
    if let Some(out) = &args.out {
        outputs.report(out, json + "\n");
    }
    outputs
}

/// Runs `run` on a worker pool for `store` (`workers` processes), its
/// stages and items shown on stderr; errors name the dataset `dir`.
fn on_pool<T>(
    store: &TargetStore,
    workers: Option<usize>,
    dir: &Path,
    run: impl FnOnce(&mut dyn Backend, &mut dyn FnMut(&str)) -> Result<T, DiagnoseError>,
) -> anyhow::Result<T> {
    let mut pool = start_pool(store, workers)?;
    let progress = Progress::new();
    let report = {
        let mut exec = PoolBackend {
            pool: &mut pool,
            progress: &|done, total| progress.items(done, total),
        };
        run(&mut exec, &mut |stage| progress.note(stage))
    };
    progress.finish();
    drop(pool);
    report.with_context(|| format!("diagnosis of {} failed", dir.display()))
}

/// The diagnosis of continuous records (held out by runs): the JSON report
/// and the table; no plots (they show onset-aligned averages).
fn run_continuous(
    args: &DiagnoseArgs,
    prepared: Prepared,
    opts: &DiagnoseOptions,
) -> anyhow::Result<ExitCode> {
    let Prepared {
        dir,
        ds,
        pre,
        mut contract,
        started,
    } = prepared;
    if args.plots.is_some() {
        usage!(
            "--plots: the diagnosis plots show onset-aligned averages; these records are \
             continuous ({}); drop --plots, or pass --align onset for a transient set",
            pre.header.mode.reason
        );
    }
    if args.reference_key.is_some() {
        usage!("--reference-key: not supported on continuous records (held out by runs)");
    }
    contract.with_roads(&ds.manifest);
    let design = diagnose::continuous::continuous_design(&ds, &pre, opts.null_splits)
        .with_context(|| format!("cannot diagnose {}", dir.display()))?;
    let mut report = on_pool(&design.store, args.workers, &dir, |exec, progress| {
        diagnose::continuous::diagnose_continuous(&design, exec, opts, progress)
    })?;
    report.contract = contract;
    let json = serde_json::to_string_pretty(&report)?;
    printed(args, &report.to_table(), json, started).write(args.force)?;
    Ok(ExitCode::SUCCESS)
}

/// The reference of an answer key (`wbv-key/1`): its first effect and every
/// subject's true values; `None` for a key without an effect (`none`).
/// The library's seat stiffness `k1` is the tangent at the static operating
/// point (`Spring::Hardening`); a key that states the foam's own coefficient
/// as `k1` and the tangent as `k1_tangent` (the independent generator) gives
/// the tangent.
fn read_key(path: &Path) -> anyhow::Result<Option<Reference>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read key {}", path.display()))?;
    let key = Key::from_json(&text).with_context(|| format!("key {}", path.display()))?;
    Ok(key.truth().map(|(effect, mut subjects)| {
        for values in subjects.values_mut() {
            if let Some(&tangent) = values.get("k1_tangent") {
                values.insert("k1".to_string(), tangent);
            }
        }
        Reference { effect, subjects }
    }))
}
