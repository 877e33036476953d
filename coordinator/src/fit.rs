//! `coordinator [fit]`: fits a model of the library to a dataset with the
//! worker processes and prints the report (the bump study's 2-DOF model on
//! the bundled speed-bump campaign by default).

use crate::shared::{
    check_out, check_outputs, default_dataset, join, load_targets, start_pool, usage, Outputs,
    Progress,
};
use anyhow::{bail, Context};
use biodyn::contract::SiteMap;
use biodyn::fit::report::{self, FitReport};
use biodyn::fit::{
    fit_population, Criterion, FitOptions, FitPlan, ModelSpec, MultiStartOptions, Objective,
    TargetKind, TargetStore,
};
use biodyn::ipc::{Pool, PoolBackend};
use biodyn::plots::fit::{self as plots, FitPlotData};
use biodyn::preprocess::Mode;
use biodyn::preprocess::{Align, PreprocessOptions};
use biodyn::targets::TargetStream;
use clap::Args;
use std::collections::BTreeMap;
use std::path::Path;
use std::path::PathBuf;
use std::process::ExitCode;

/// Subjects fitted at a time by default (`--shard-subjects`): the
/// coordinator holds ≈ 2.5 MB per target of a shard in flight (the grid's
/// work items, their scores and the ranking; 4 s trials at 1 kHz, 4 free
/// parameters), so a shard of 25 keeps it near 100 MB.
pub const SHARD_SUBJECTS: usize = 25;

/// Options of a fit.
#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    /// Dataset directory (wbv-dataset/1); default: the bundled speed-bump campaign.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Model of the library.
    #[arg(long, default_value = "bump-2dof")]
    pub model: String,
    /// Effects added to the model (canonical names), in order.
    #[arg(long = "effect")]
    pub effects: Vec<biodyn::model::effects::Effect>,
    /// Free parameters, comma-separated; default: the model's stiffness and damping.
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
    /// Dataset names mapped onto the model's sites and masses,
    /// `NAME=SITE[,…]`: output channels (compared with that site) and
    /// `segments_kg` keys (setting that mass); default: every name its own.
    #[arg(long, default_value = "")]
    pub sites: SiteMap,
    /// Channels scored, with weights: `head=1,trunk=1`; default: every model site the data has, weight 1.
    #[arg(long, value_delimiter = ',')]
    pub weights: Vec<String>,
    /// Criterion maximised: `pcc` (the bump study's) or `rmsd`.
    #[arg(long, default_value = "pcc", value_parser = ["pcc", "rmsd"])]
    pub criterion: String,
    /// Worker processes; default: the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Grid levels.
    #[arg(long, default_value_t = FitOptions::default().levels)]
    pub levels: usize,
    /// Grid points per free parameter and level (odd).
    #[arg(long, default_value_t = FitOptions::default().points_per_axis)]
    pub points: usize,
    /// Best points refined at the next level.
    #[arg(long, default_value_t = FitOptions::default().survivors)]
    pub survivors: usize,
    /// Bounds: default ÷ span to default × span.
    #[arg(long, default_value_t = FitOptions::default().span)]
    pub span: f64,
    /// Nelder–Mead iterations after the grid (0: none).
    #[arg(long, default_value_t = FitOptions::default().polish_iters)]
    pub polish_iters: u64,
    /// Re-centred, widened searches when an optimum ends at a bound (0: none).
    #[arg(long, default_value_t = FitOptions::default().widen_rounds)]
    pub widen_rounds: usize,
    /// Widened bounds never leave default ÷ limit to default × limit.
    #[arg(long, default_value_t = FitOptions::default().limit)]
    pub limit: f64,
    /// Fit to this transmissibility curve instead of a dataset (CSV `freq_hz,magnitude[,phase_deg]`).
    #[arg(long, conflicts_with = "dataset")]
    pub transmissibility: Option<PathBuf>,
    /// With `--transmissibility`: the body site the curve is measured at.
    #[arg(long, requires = "transmissibility", default_value = "head")]
    pub site: String,
    /// With `--transmissibility`: weight of the phase residuals (0 = magnitude only).
    #[arg(long, requires = "transmissibility", default_value_t = 1.0)]
    pub phase_weight: f64,
    /// Trials: `onset` (align on the event and average), `none` (each
    /// trial's whole record) or `auto` (from the manifest and the data).
    #[arg(long, default_value = "auto")]
    pub align: Align,
    /// Continuous records: also fit every trial alone (the parameters'
    /// spread over runs and roads).
    #[arg(long)]
    pub per_trial: bool,
    /// Continuous records: Levenberg–Marquardt starts (the published
    /// values, then Halton points in the bounds).
    #[arg(long, default_value_t = MultiStartOptions::default().starts)]
    pub starts: usize,
    /// Continuous records: accepted Levenberg–Marquardt steps per start at most.
    #[arg(long, default_value_t = MultiStartOptions::default().max_iters)]
    pub max_iters: u64,
    /// Subjects fitted at a time (bounded memory: the trials are read and
    /// preprocessed in passes, each shard's targets published, fitted and
    /// dropped, only its results kept); 0: the whole population in memory
    /// at once. The report is the same bit for bit.
    #[arg(long, default_value_t = SHARD_SUBJECTS)]
    pub shard_subjects: usize,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write SVG plots of the fit into this directory (created if missing):
    /// fit_timeseries.svg (measured ± 2 SE vs fitted, residual beneath) and
    /// fit_transmissibility.svg (model and data H1). Holds the whole
    /// population in memory (as `--shard-subjects 0`).
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Overwrite `--out` and the plot files if they exist.
    #[arg(long)]
    pub force: bool,
}

impl FitArgs {
    /// Every option at its default (as `coordinator fit` with none given).
    pub fn defaults() -> Self {
        Self::parse_from(["fit"])
    }

    /// These options from a command line (`args[0]` the program name).
    pub fn parse_from(args: impl IntoIterator<Item = &'static str>) -> Self {
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            fit: FitArgs,
        }
        <Wrapper as clap::Parser>::parse_from(args).fit
    }

    /// The model fitted: `--model` with `--effect`s.
    pub fn spec(&self) -> ModelSpec {
        ModelSpec {
            name: self.model.clone(),
            effects: self.effects.clone(),
            set: Vec::new(),
        }
    }
}

/// The model, its free parameters with their defaults (the model's built
/// for target `target`) and the objective of a fit: `--free` or the
/// model's stiffness and damping, `--weights` or every model site the data
/// have.
pub fn setup(
    args: &FitArgs,
    store: &TargetStore,
    target: usize,
) -> anyhow::Result<(ModelSpec, Vec<String>, Vec<f64>, Objective)> {
    let spec = args.spec();
    let view = store.view();
    let model = spec.build(&view, target)?;
    let free: Vec<String> = if args.free.is_empty() {
        model
            .free_indices()
            .iter()
            .map(|&i| model.params[i].name.clone())
            .collect()
    } else {
        args.free.clone()
    };
    let defaults = free
        .iter()
        .map(|n| Ok(model.params[model.param_index(n)?].value))
        .collect::<Result<Vec<f64>, biodyn::model::ModelError>>()?;
    let criterion = match args.criterion.as_str() {
        "pcc" => Criterion::Pcc,
        "rmsd" => Criterion::Rmsd,
        other => usage!("--criterion {other}: expected pcc or rmsd"),
    };
    let weights = if args.weights.is_empty() {
        view.index
            .channels
            .iter()
            .filter(|c| model.site_index(c).is_ok())
            .map(|c| (c.clone(), 1.0))
            .collect()
    } else {
        args.weights
            .iter()
            .map(|w| {
                let Some((c, v)) = w.split_once('=') else {
                    usage!("--weights {w}: expected channel=weight");
                };
                let Ok(v) = v.parse::<f64>() else {
                    usage!("--weights {w}: the weight is not a number");
                };
                Ok((c.to_string(), v))
            })
            .collect::<anyhow::Result<Vec<_>>>()?
    };
    if weights.is_empty() {
        bail!(
            "model {} has none of its sites {:?} among the dataset's output channels {:?}",
            args.model,
            model.site_names(),
            view.index.channels
        );
    }
    for (c, _) in &weights {
        if model.site_index(c).is_err() {
            bail!(
                "model {} has no site `{c}` (its sites are {:?})",
                args.model,
                model.site_names()
            );
        }
        if view.channel(c).is_none() {
            bail!(
                "the dataset has no output channel `{c}` (it has {:?})",
                view.index.channels
            );
        }
    }
    Ok((spec, free, defaults, Objective { criterion, weights }))
}

/// Builds the fit plan: population and subject targets, the model's free
/// parameters (or `--free`), its defaults as the centres of the bounds.
pub fn plan(args: &FitArgs, store: &TargetStore) -> anyhow::Result<FitPlan> {
    let view = store.view();
    let targets: Vec<usize> = (0..view.index.targets.len())
        .filter(|&t| view.index.targets[t].kind != TargetKind::Trial)
        .collect();
    let population = targets
        .iter()
        .copied()
        .find(|&t| view.index.targets[t].kind == TargetKind::Population)
        .context("the dataset gave no population average")?;
    let (spec, free, defaults, objective) = setup(args, store, population)?;
    Ok(FitPlan {
        model: spec,
        free,
        defaults,
        targets,
        objective,
        options: FitOptions {
            levels: args.levels,
            points_per_axis: args.points,
            survivors: args.survivors,
            span: args.span,
            block: FitOptions::default().block,
            polish_iters: args.polish_iters,
            widen_rounds: args.widen_rounds,
            limit: args.limit,
        },
    })
}

/// Fits with the pool and builds the report.
pub fn fit_with_pool(
    plan: &FitPlan,
    store: &TargetStore,
    pool: &mut Pool,
    progress: &Progress,
) -> anyhow::Result<FitReport> {
    let mut exec = PoolBackend {
        pool,
        progress: &|done, total| progress.items(done, total),
    };
    let view = store.view();
    let fits = fit_population(plan, &view, None, &mut exec, &mut |p| progress.stage(p))?;
    Ok(report::build(plan, &view, &fits)?)
}

/// The dataset `dir` read for a sharded fit ([`TargetStream`]), or `None`
/// for continuous records (fitted trial by trial, in memory).
fn open_stream(dir: &Path, align: Align) -> anyhow::Result<Option<TargetStream>> {
    let opts = PreprocessOptions {
        align,
        ..PreprocessOptions::default()
    };
    let Some((stream, warnings)) = TargetStream::open(dir, &opts)
        .with_context(|| format!("cannot use dataset {}", dir.display()))?
    else {
        return Ok(None);
    };
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(Some(stream))
}

/// Fits the population and `--shard-subjects` subjects at a time: each
/// shard's targets (the first's with the population's) are published to a
/// pool of their own, fitted, reduced to their target reports and dropped;
/// the report is assembled from those (the same as [`fit_with_pool`]'s on
/// the whole store, bit for bit: every target's search is independent of
/// the others').
pub fn fit_sharded(
    args: &FitArgs,
    dir: &Path,
    stream: &TargetStream,
    progress: &Progress,
) -> anyhow::Result<(FitPlan, FitReport)> {
    let n = stream.subjects().len();
    let shards: Vec<std::ops::Range<usize>> = (0..n.max(1))
        .step_by(args.shard_subjects)
        .map(|a| a..(a + args.shard_subjects).min(n))
        .collect();
    let mut plan = None;
    let mut population = None;
    let mut model = None;
    let mut subjects = BTreeMap::new();
    let mut contract = None;
    for (k, range) in shards.into_iter().enumerate() {
        let mut store = stream.shard(range.clone(), k == 0)?;
        if k == 0 {
            contract = Some(join(dir, &args.sites, &args.spec(), &mut store, Some(0))?);
        } else {
            biodyn::contract::rename_store(&mut store, &args.sites, &args.model)?;
        }
        if k == 0 {
            let p = self::plan(args, &store)?;
            model = Some(p.model.build(&store.view(), 0)?);
            plan = Some(p);
        }
        let Some(base) = &plan else {
            unreachable!("the first shard makes the plan")
        };
        let shard_plan = FitPlan {
            targets: (0..store.index().targets.len()).collect(),
            ..base.clone()
        };
        let mut pool = start_pool(&store, args.workers)?;
        progress.note(&format!(
            "subjects {}–{} of {n}",
            range.start + 1,
            range.end
        ));
        let mut exec = PoolBackend {
            pool: &mut pool,
            progress: &|done, total| progress.items(done, total),
        };
        let view = store.view();
        // Later shards' subjects get the population's optimum as their
        // second start, as in the all-in-memory fit.
        let start = population
            .as_ref()
            .map(|(best, _): &(Vec<f64>, _)| best.as_slice());
        let fits = fit_population(&shard_plan, &view, start, &mut exec, &mut |p| {
            progress.stage(p)
        })?;
        drop(pool);
        for fit in &fits {
            let meta = view.meta(fit.target)?;
            let rep = report::target_report(&shard_plan, &view, fit)?;
            match meta.kind {
                TargetKind::Population => population = Some((fit.best.clone(), rep)),
                _ => {
                    subjects.insert(meta.id.clone(), rep);
                }
            }
        }
    }
    let (Some(plan), Some(model)) = (plan, model) else {
        unreachable!("there is at least one shard")
    };
    let (_, population) = population.context("the dataset gave no population average")?;
    let mut report = report::assemble(&plan, &model, &stream.dataset(), population, subjects)?;
    report.contract = contract.unwrap_or_default();
    Ok((plan, report))
}

/// `coordinator [fit]`.
pub fn run(args: &FitArgs) -> anyhow::Result<ExitCode> {
    if let Some(file) = &args.transmissibility {
        check_out(&args.out, args.force)?;
        return crate::transmissibility::run(args, file);
    }
    check_outputs(&args.out, &args.plots, &plots::FILES, args.force)?;
    let dir = args.dataset.clone().unwrap_or_else(default_dataset);
    let started = std::time::Instant::now();
    let sharded = args.shard_subjects > 0 && args.plots.is_none();
    let stream = if sharded {
        open_stream(&dir, args.align)?
    } else {
        None
    };
    let (report, plan, store) = match stream {
        Some(stream) => {
            let progress = Progress::new();
            let report = fit_sharded(args, &dir, &stream, &progress);
            progress.finish();
            let (plan, report) = report?;
            eprintln!(
                "took {:.2} s: {} subjects in shards of {}",
                started.elapsed().as_secs_f64(),
                stream.subjects().len(),
                args.shard_subjects
            );
            (report, plan, None)
        }
        None => {
            let mut store = load_targets(&dir, false, args.align)?;
            let contract = join(&dir, &args.sites, &args.spec(), &mut store, Some(0))?;
            if store.index().preprocessing.mode == Mode::Continuous {
                return crate::assess::fit_trials(args, &dir, &store, contract, started);
            }
            let plan = plan(args, &store)?;
            let loaded = started.elapsed();
            let mut pool = start_pool(&store, args.workers)?;
            let up = started.elapsed();
            let progress = Progress::new();
            let report = fit_with_pool(&plan, &store, &mut pool, &progress);
            progress.finish();
            let fitted = started.elapsed();
            drop(pool);
            eprintln!(
                "took {:.2} s: load and preprocess {:.2} s, start workers {:.2} s, fit and report {:.2} s",
                started.elapsed().as_secs_f64(),
                loaded.as_secs_f64(),
                (up - loaded).as_secs_f64(),
                (fitted - up).as_secs_f64()
            );
            let mut report = report?;
            report.contract = contract;
            (report, plan, Some(store))
        }
    };
    print!("{}", report.to_table());
    let mut outputs = Outputs::default();
    if let Some(out) = &args.out {
        outputs.report(out, serde_json::to_string_pretty(&report)? + "\n");
    }
    if let (Some(dir), Some(store)) = (&args.plots, &store) {
        let data = FitPlotData::new(&plan, &store.view(), &report)?;
        outputs.svgs(dir, plots::render(&data)?);
    }
    outputs.write(args.force)?;
    Ok(ExitCode::SUCCESS)
}
