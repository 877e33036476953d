//! `coordinator assess`: seed 002's assessment of lumped models on
//! continuous records (road rides, random vibration) — PCC and RMSD per
//! model, body segment and road with the published parameters, then with
//! the fitted ones, side by side.

use crate::fit::args::criteria;
use crate::fit::trials::roads_of;
use crate::shared::{check_out, fit_on_pool, join, load_targets_with, write_out, Progress};
use anyhow::{bail, Context};
use biodyn::contract::SiteMap;
use biodyn::fit::assess_report::{self, AssessReport};
use biodyn::fit::assessment::{Assessment, SEED_002_MODELS};
use biodyn::fit::trial_report;
use biodyn::fit::{
    Criterion, FitRequest, ModelSpec, MultiStartOptions, TargetStore, TrialPlan, Trials,
};
use biodyn::preprocess::{Align, Bias, Mode, PreprocessOptions};
use clap::Args;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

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
    #[arg(long, default_value = "rmsd", value_parser = criteria())]
    pub criterion: Criterion,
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

/// The dataset of `args`, preprocessed as continuous records (refused
/// otherwise).
fn load(args: &AssessArgs) -> anyhow::Result<TargetStore> {
    let preprocess = PreprocessOptions {
        align: args.align,
        bias: args.bias,
        ..PreprocessOptions::default()
    };
    let store = load_targets_with(&args.dataset, true, &preprocess)?;
    let p = &store.index().preprocessing;
    if p.mode != Mode::Continuous {
        bail!(
            "dataset {}: the assessment compares single trials; this one was preprocessed as {} ({})",
            args.dataset.display(),
            p.mode,
            p.reason
        );
    }
    Ok(store)
}

/// Model `m`'s trial plan on `store`, renamed onto the model's sites and
/// masses (the contract goes into `report`), and its published-parameter
/// assessment (into `report` too).
fn plan_model(
    args: &AssessArgs,
    m: &str,
    store: &TargetStore,
    roads: &BTreeMap<String, String>,
    report: &mut AssessReport,
) -> anyhow::Result<(TrialPlan, TargetStore)> {
    let request = FitRequest {
        model: ModelSpec::named(m),
        free: Vec::new(),
        weights: Vec::new(),
        criterion: args.criterion,
    };
    let first = biodyn::fit::trials::subject_groups(&store.view())
        .first()
        .and_then(|g| g.targets.first().copied())
        .context("the dataset gave no trial")?;
    let mut joined = store.clone();
    let contract = join(
        &args.dataset,
        &args.sites,
        &request.model,
        &mut joined,
        Some(first),
    )?;
    report.contracts.insert(m.to_string(), contract);
    let options = MultiStartOptions {
        starts: args.starts,
        max_iters: args.max_iters,
        ..MultiStartOptions::default()
    };
    let plan = request.trials(&joined.view(), options).with_context(|| {
        format!(
            "{}, model {m}",
            args.dataset.join("manifest.json").display()
        )
    })?;
    report
        .assessments
        .push(Assessment::published(&plan, &joined.view(), roads)?);
    Ok((plan, joined))
}

/// Fits every plan (model) and adds its fitted assessment to `report`.
fn fit_models(
    args: &AssessArgs,
    plans: &[(TrialPlan, TargetStore)],
    roads: &BTreeMap<String, String>,
    report: &mut AssessReport,
    progress: &Progress,
) -> anyhow::Result<()> {
    for (i, (plan, joined)) in plans.iter().enumerate() {
        progress.note(&format!("fitting {}", plan.model.name));
        let fit = Trials {
            plan,
            per_trial: false,
        };
        let fitted = fit_on_pool(&fit, joined, args.workers, progress)?;
        let published = report.assessments[i].clone();
        let mut fitted = trial_report::assemble(plan, &fitted, published, roads)?;
        fitted.contract = report.contracts[&plan.model.name].clone();
        report.add_fit(fitted);
    }
    Ok(())
}

/// `coordinator assess`.
pub fn run(args: &AssessArgs) -> anyhow::Result<ExitCode> {
    check_out(&args.out, args.force)?;
    let models: Vec<String> = if args.model.is_empty() {
        SEED_002_MODELS.iter().map(|m| m.to_string()).collect()
    } else {
        args.model.clone()
    };
    let store = load(args)?;
    let roads = roads_of(&args.dataset)?;
    let mut report = AssessReport {
        schema: assess_report::SCHEMA,
        dataset: store.index().dataset.clone(),
        preprocessing: store.index().preprocessing.clone(),
        bias: args.bias.to_string(),
        assessments: Vec::new(),
        fitted: BTreeMap::new(),
        contracts: BTreeMap::new(),
    };
    // Each model gets the store renamed onto its own sites and masses.
    let plans = models
        .iter()
        .map(|m| plan_model(args, m, &store, &roads, &mut report))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if !args.no_fit {
        let progress = Progress::new();
        let fitted = fit_models(args, &plans, &roads, &mut report, &progress);
        progress.finish();
        fitted?;
    }
    print!("{}", report.to_table());
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
