//! `coordinator [fit]`: fits a model of the library to a dataset with the
//! worker processes and prints the report (the bump study's 2-DOF model on
//! the bundled speed-bump campaign by default).
//!
//! The data decide how, once ([`open`]): a transmissibility curve is
//! fitted in-process ([`curve`]); averages are fitted a shard of subjects
//! at a time when they can be streamed, else in memory ([`averages`]);
//! continuous records trial by trial ([`trials`]).

pub mod args;
mod averages;
mod curve;
pub mod trials;

pub use args::FitArgs;

use crate::shared::{check_out, check_outputs, default_dataset, join, load_targets};
use anyhow::Context;
use biodyn::contract::Contract;
use biodyn::fit::TargetStore;
use biodyn::plots::fit as plots;
use biodyn::preprocess::{Align, Mode, PreprocessOptions};
use biodyn::targets::TargetStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// The data of a fit, by kind.
enum Data {
    /// A transmissibility curve (`--transmissibility`).
    Curve(PathBuf),
    /// Averages read a shard of subjects at a time (`--shard-subjects`).
    Shards(Box<TargetStream>),
    /// Averages in memory, joined to the model.
    Averages(TargetStore, Contract),
    /// Continuous records in memory, joined to the model.
    Trials(TargetStore, Contract),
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

/// The outputs checked (none overwritten without `--force`), then the data
/// of the fit `args` asks for, read from `dir`.
fn open(args: &FitArgs, dir: &Path) -> anyhow::Result<Data> {
    if let Some(file) = &args.transmissibility {
        check_out(&args.out, args.force)?;
        return Ok(Data::Curve(file.clone()));
    }
    check_outputs(&args.out, &args.plots, &plots::FILES, args.force)?;
    if args.shard_subjects > 0 && args.plots.is_none() {
        if let Some(stream) = open_stream(dir, args.align)? {
            return Ok(Data::Shards(Box::new(stream)));
        }
    }
    let mut store = load_targets(dir, false, args.align)?;
    let contract = join(dir, &args.sites, &args.spec(), &mut store, Some(0))?;
    Ok(match store.index().preprocessing.mode {
        Mode::Continuous => Data::Trials(store, contract),
        _ => Data::Averages(store, contract),
    })
}

/// `coordinator [fit]`.
pub fn run(args: &FitArgs) -> anyhow::Result<ExitCode> {
    let dir = args.dataset.clone().unwrap_or_else(default_dataset);
    let started = Instant::now();
    match open(args, &dir)? {
        Data::Curve(file) => curve::run(args, &file),
        Data::Shards(stream) => averages::sharded(args, &dir, &stream, started),
        Data::Averages(store, contract) => averages::in_memory(args, &store, contract, started),
        Data::Trials(store, contract) => trials::run(args, &dir, &store, contract, started),
    }
}
