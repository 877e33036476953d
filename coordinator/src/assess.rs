//! Continuous records (road rides, random vibration): `coordinator fit`
//! trial by trial, and `coordinator assess`, seed 002's assessment of
//! lumped models — PCC and RMSD per model, body segment and road with the
//! published parameters, then with the fitted ones, side by side.

use crate::fit::{setup, FitArgs};
use crate::shared::{check_out, join, load_targets_with, start_pool, write_out, Progress};
use anyhow::{bail, Context};
use biodyn::contract::{Contract, SiteMap};
use biodyn::fit::assess_report::{self, AssessReport};
use biodyn::fit::assessment::{self, Assessment, SEED_002_MODELS};
use biodyn::fit::trial_report::{self, TrialFitReport};
use biodyn::fit::{
    fit_groups, trials, Criterion, GroupFit, ModelSpec, MultiStartOptions, Objective, TargetStore,
    TrialPlan,
};
use biodyn::ipc::{Pool, PoolBackend};
use biodyn::preprocess::{Align, Bias, Mode, PreprocessOptions};
use clap::Args;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Options of `coordinator assess`.
#[derive(Args, Debug, Clone)]
pub struct AssessArgs {
    /// Dataset directory (wbv-dataset/1) of continuous records.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Models, comma-separated; default: seed 002's three.
    #[arg(long, value_delimiter = ',')]
    pub model: Vec<String>,
    /// Dataset names mapped onto the models' sites and masses,
    /// `NAME=SITE[,…]` (as `coordinator fit --sites`).
    #[arg(long, default_value = "")]
    pub sites: SiteMap,
    /// Criterion fitted: `rmsd` (seed 002 eq. 1) or `pcc`.
    #[arg(long, default_value = "rmsd")]
    pub criterion: String,
    /// Worker processes; default: the number of cores.
    #[arg(long)]
    pub workers: Option<usize>,
    /// Levenberg–Marquardt starts per subject.
    #[arg(long, default_value_t = MultiStartOptions::default().starts)]
    pub starts: usize,
    /// Accepted Levenberg–Marquardt steps per start at most.
    #[arg(long, default_value_t = MultiStartOptions::default().max_iters)]
    pub max_iters: u64,
    /// Only the published parameters (no fit).
    #[arg(long)]
    pub no_fit: bool,
    /// Trials: `none` (whole records, the default here), `onset` or `auto`.
    #[arg(long, default_value = "none")]
    pub align: Align,
    /// Continuous records' bias: `mean` (each kept record's) or `highpass:F`, a zero-phase
    /// 2nd-order Butterworth high-pass at F Hz that also removes slow drift.
    #[arg(long, default_value = "mean")]
    pub bias: Bias,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite `--out` if it exists.
    #[arg(long)]
    pub force: bool,
}

/// What [`setup`] gives: the model, its free parameters, their defaults,
/// the objective.
type Setup = (ModelSpec, Vec<String>, Vec<f64>, Objective);

/// The trial plan of a [`setup`] on `store`'s subjects.
fn trial_plan(
    (model, free, defaults, objective): Setup,
    store: &TargetStore,
    options: MultiStartOptions,
) -> TrialPlan {
    TrialPlan {
        model,
        free,
        defaults,
        groups: trials::subject_groups(&store.view()),
        objective,
        options,
    }
}

/// Fits `plan` on the pool (subjects, then with `per_trial` every trial
/// from its subject's optimum).
fn fit_on_pool(
    plan: &TrialPlan,
    store: &TargetStore,
    pool: &mut Pool,
    progress: &Progress,
    per_trial: bool,
) -> anyhow::Result<Vec<GroupFit>> {
    let mut backend = PoolBackend {
        pool,
        progress: &|done, total| progress.items(done, total),
    };
    let mut fits = fit_groups(plan, &mut backend, &mut |p| progress.stage(p))?;
    if per_trial {
        let more = trials::fit_per_trial(plan, &store.view(), &fits, &mut backend, &mut |p| {
            progress.stage(p)
        })?;
        fits.extend(more);
    }
    Ok(fits)
}

/// The trials' roads from the dataset's manifest.
fn roads_of(dir: &Path) -> anyhow::Result<BTreeMap<String, String>> {
    let manifest = biodyn::dataset::read_manifest(dir)
        .with_context(|| format!("cannot read {}", dir.join("manifest.json").display()))?;
    Ok(assessment::roads(&manifest))
}

/// `coordinator fit` on continuous records: trial by trial.
pub fn fit_trials(
    args: &FitArgs,
    dir: &Path,
    store: &TargetStore,
    contract: Contract,
    started: Instant,
) -> anyhow::Result<ExitCode> {
    let first = trials::subject_groups(&store.view())
        .first()
        .and_then(|g| g.targets.first().copied())
        .context("the dataset gave no trial")?;
    let setup = setup(args, store, first)
        .with_context(|| format!("{}", dir.join("manifest.json").display()))?;
    let plan = trial_plan(
        setup,
        store,
        MultiStartOptions {
            starts: args.starts,
            span: args.span,
            max_iters: args.max_iters,
            widen_rounds: args.widen_rounds,
            limit: args.limit,
        },
    );
    let roads = roads_of(dir)?;
    let before = Assessment::published(&plan, &store.view(), &roads)?;
    let loaded = started.elapsed();
    let mut pool = start_pool(store, args.workers)?;
    let progress = Progress::new();
    let fits = fit_on_pool(&plan, store, &mut pool, &progress, args.per_trial);
    progress.finish();
    drop(pool);
    let fits = fits?;
    let mut report: TrialFitReport =
        trial_report::build(&plan, &store.view(), &fits, before, &roads)?;
    report.contract = contract;
    print!("{}", report.to_table());
    eprintln!(
        "took {:.2} s: load, preprocess and published scores {:.2} s, workers and fit {:.2} s",
        started.elapsed().as_secs_f64(),
        loaded.as_secs_f64(),
        (started.elapsed() - loaded).as_secs_f64()
    );
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `coordinator assess`.
pub fn run(args: &AssessArgs) -> anyhow::Result<ExitCode> {
    check_out(&args.out, args.force)?;
    let criterion = match args.criterion.as_str() {
        "rmsd" => Criterion::Rmsd,
        "pcc" => Criterion::Pcc,
        other => bail!("--criterion {other}: expected rmsd or pcc"),
    };
    let models: Vec<String> = if args.model.is_empty() {
        SEED_002_MODELS.iter().map(|m| m.to_string()).collect()
    } else {
        args.model.clone()
    };
    let preprocess = PreprocessOptions {
        align: args.align,
        bias: args.bias,
        ..PreprocessOptions::default()
    };
    let store = load_targets_with(&args.dataset, true, &preprocess)?;
    if store.index().preprocessing.mode != Mode::Continuous {
        bail!(
            "dataset {}: the assessment compares single trials; this one was preprocessed as {} ({})",
            args.dataset.display(),
            store.index().preprocessing.mode,
            store.index().preprocessing.reason
        );
    }
    let roads = roads_of(&args.dataset)?;
    let first = trials::subject_groups(&store.view())
        .first()
        .and_then(|g| g.targets.first().copied())
        .context("the dataset gave no trial")?;
    // Each model gets the store renamed onto its own sites and masses.
    let mut plans = Vec::new();
    let mut report = AssessReport {
        schema: assess_report::SCHEMA,
        dataset: store.index().dataset.clone(),
        preprocessing: store.index().preprocessing.clone(),
        bias: args.bias.to_string(),
        assessments: Vec::new(),
        fitted: BTreeMap::new(),
        contracts: BTreeMap::new(),
    };
    for m in &models {
        let fit_args = FitArgs {
            model: m.clone(),
            criterion: args.criterion.clone(),
            ..FitArgs::defaults()
        };
        let mut joined = store.clone();
        let contract = join(
            &args.dataset,
            &args.sites,
            &fit_args.spec(),
            &mut joined,
            Some(first),
        )?;
        report.contracts.insert(m.clone(), contract);
        let (spec, free, defaults, objective) =
            setup(&fit_args, &joined, first).with_context(|| {
                format!(
                    "{}, model {m}",
                    args.dataset.join("manifest.json").display()
                )
            })?;
        let objective = Objective {
            criterion,
            ..objective
        };
        let plan = trial_plan(
            (spec, free, defaults, objective),
            &joined,
            MultiStartOptions {
                starts: args.starts,
                max_iters: args.max_iters,
                ..MultiStartOptions::default()
            },
        );
        report
            .assessments
            .push(Assessment::published(&plan, &joined.view(), &roads)?);
        plans.push((plan, joined));
    }
    if !args.no_fit {
        let progress = Progress::new();
        for (i, (p, joined)) in plans.iter().enumerate() {
            progress.note(&format!("fitting {}", p.model.name));
            let fits = start_pool(joined, args.workers)
                .and_then(|mut pool| fit_on_pool(p, joined, &mut pool, &progress, false));
            let fits = match fits {
                Ok(f) => f,
                Err(e) => {
                    progress.finish();
                    return Err(e);
                }
            };
            let published = report.assessments[i].clone();
            let mut fitted = trial_report::build(p, &joined.view(), &fits, published, &roads)?;
            fitted.contract = report.contracts[&p.model.name].clone();
            report.add_fit(fitted);
        }
        progress.finish();
    }
    print!("{}", report.to_table());
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
