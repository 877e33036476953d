//! A fit of averages (the population's and each subject's): in memory, or
//! `--shard-subjects` subjects at a time with bounded memory; the same
//! report either way.

use super::FitArgs;
use crate::shared::{fit_on_pool, join, Outputs, Progress};
use anyhow::Context;
use biodyn::contract::Contract;
use biodyn::fit::appraisal::AveragesAppraisal;
use biodyn::fit::report::{self, FitReport};
use biodyn::fit::{Averages, FitPlan, TargetStore};
use biodyn::plots::fit::{self as plots, FitPlotData};
use biodyn::targets::TargetStream;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// The fit of averages in memory (`store`, joined to the model as
/// `contract`).
pub fn in_memory(
    args: &FitArgs,
    store: &TargetStore,
    contract: Contract,
    started: Instant,
) -> anyhow::Result<ExitCode> {
    let plan = args.request().averages(&store.view(), args.grid())?;
    let loaded = started.elapsed();
    let progress = Progress::new();
    let fit = Averages {
        plan: &plan,
        population: None,
    };
    let fitted = fit_on_pool(&fit, store, args.workers, &progress);
    progress.finish();
    let report = fitted.and_then(|f| Ok(report::assemble(&plan, &f)?));
    eprintln!(
        "took {:.2} s: load and preprocess {:.2} s, fit and report {:.2} s",
        started.elapsed().as_secs_f64(),
        loaded.as_secs_f64(),
        (started.elapsed() - loaded).as_secs_f64()
    );
    let mut report = report?;
    report.contract = contract;
    write(args, &plan, &report, Some(store))
}

/// Fits the population and `--shard-subjects` subjects at a time: each
/// shard's targets (the first's with the population's) are published to a
/// pool of their own, fitted, appraised and dropped; the report is
/// assembled from the appraisals (the same as [`in_memory`]'s, bit for bit:
/// every target's search is independent of the others').
pub fn sharded(
    args: &FitArgs,
    dir: &Path,
    stream: &TargetStream,
    started: Instant,
) -> anyhow::Result<ExitCode> {
    let progress = Progress::new();
    let fitted = fit_shards(args, dir, stream, &progress);
    progress.finish();
    let (plan, fitted, contract) = fitted?;
    eprintln!(
        "took {:.2} s: {} subjects in shards of {}",
        started.elapsed().as_secs_f64(),
        stream.subjects().len(),
        args.shard_subjects
    );
    let mut report = report::assemble(&plan, &fitted)?;
    report.contract = contract;
    write(args, &plan, &report, None)
}

/// The shards' fits, appraised and merged, with the plan and the contract
/// made on the first shard.
fn fit_shards(
    args: &FitArgs,
    dir: &Path,
    stream: &TargetStream,
    progress: &Progress,
) -> anyhow::Result<(FitPlan, AveragesAppraisal, Contract)> {
    let n = stream.subjects().len();
    let mut store = stream.shard(0..args.shard_subjects.min(n), true)?;
    let contract = join(dir, &args.sites, &args.spec(), &mut store, Some(0))?;
    let plan = args.request().averages(&store.view(), args.grid())?;
    let mut first = Some(store);
    let mut all: Option<AveragesAppraisal> = None;
    for a in (0..n.max(1)).step_by(args.shard_subjects) {
        let range = a..(a + args.shard_subjects).min(n);
        let store = match first.take() {
            Some(store) => store,
            None => {
                let mut store = stream.shard(range.clone(), false)?;
                biodyn::contract::rename_store(&mut store, &args.sites, &args.spec().name)?;
                store
            }
        };
        let shard_plan = FitPlan {
            targets: (0..store.index().targets.len()).collect(),
            ..plan.clone()
        };
        progress.note(&format!(
            "subjects {}–{} of {n}",
            range.start + 1,
            range.end
        ));
        // Later shards' subjects get the population's optimum as their
        // second start, as in the all-in-memory fit.
        let start = all
            .as_ref()
            .and_then(|a| a.population.as_ref())
            .map(|p| p.fit.best.clone());
        let fit = Averages {
            plan: &shard_plan,
            population: start.as_deref(),
        };
        let shard = fit_on_pool(&fit, &store, args.workers, progress)?;
        match &mut all {
            Some(all) => all.merge(shard),
            None => all = Some(shard),
        }
    }
    let mut all = all.context("the dataset gave no population average")?;
    all.dataset = stream.dataset();
    Ok((plan, all, contract))
}

/// Prints the report and writes it (`--out`) and its plots (`--plots`,
/// from the targets in `store`).
fn write(
    args: &FitArgs,
    plan: &FitPlan,
    report: &FitReport,
    store: Option<&TargetStore>,
) -> anyhow::Result<ExitCode> {
    print!("{}", report.to_table());
    let mut outputs = Outputs::default();
    if let Some(out) = &args.out {
        outputs.report(out, serde_json::to_string_pretty(report)? + "\n");
    }
    if let (Some(dir), Some(store)) = (&args.plots, store) {
        let data = FitPlotData::new(plan, &store.view(), report)?;
        outputs.svgs(dir, plots::render(&data)?);
    }
    outputs.write(args.force)?;
    Ok(ExitCode::SUCCESS)
}
