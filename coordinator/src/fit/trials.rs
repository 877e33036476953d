//! `coordinator fit` on continuous records (road rides, random
//! vibration): each subject's trials fitted together, and with
//! `--per-trial` every trial alone; also the trials' roads, which
//! `coordinator assess` reads too.

use super::FitArgs;
use crate::shared::{fit_on_pool, write_out, Progress};
use anyhow::Context;
use biodyn::contract::Contract;
use biodyn::fit::assessment::{self, Assessment};
use biodyn::fit::trial_report::{self, TrialFitReport};
use biodyn::fit::{TargetStore, Trials};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// The trials' roads from the dataset's manifest.
pub fn roads_of(dir: &Path) -> anyhow::Result<BTreeMap<String, String>> {
    let manifest = biodyn::dataset::read_manifest(dir)
        .with_context(|| format!("cannot read {}", dir.join("manifest.json").display()))?;
    Ok(assessment::roads(&manifest))
}

/// `coordinator fit` on continuous records (`store`, from `dir`, joined to
/// the model as `contract`): trial by trial.
pub fn run(
    args: &FitArgs,
    dir: &Path,
    store: &TargetStore,
    contract: Contract,
    started: Instant,
) -> anyhow::Result<ExitCode> {
    let plan = args
        .request()
        .trials(&store.view(), args.multi_start())
        .with_context(|| format!("{}", dir.join("manifest.json").display()))?;
    let roads = roads_of(dir)?;
    let before = Assessment::published(&plan, &store.view(), &roads)?;
    let loaded = started.elapsed();
    let progress = Progress::new();
    let fit = Trials {
        plan: &plan,
        per_trial: args.per_trial,
    };
    let fitted = fit_on_pool(&fit, store, args.workers, &progress);
    progress.finish();
    let mut report: TrialFitReport = trial_report::assemble(&plan, &fitted?, before, &roads)?;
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
