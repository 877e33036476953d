//! `coordinator comfort`: ISO 2631-1 / BS 6841 comfort metrics of every
//! channel of a dataset (`biodyn::comfort`), as a table and JSON.

use crate::shared::{check_out, write_out};
use anyhow::Context;
use biodyn::comfort::{self, WeightingChoice};
use biodyn::dataset;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `coordinator comfort`.
#[derive(Args, Debug, Clone)]
pub struct ComfortArgs {
    /// Dataset directory (wbv-dataset/1).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Frequency weighting per channel, comma-separated CHANNEL=WEIGHTING
    /// (Wb, Wc, Wd, We, Wf, Wj, Wk); default: Wd for backrest, Wk otherwise.
    #[arg(long, value_delimiter = ',')]
    pub weighting: Vec<String>,
    /// Write the JSON report here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite `--out` if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `coordinator comfort`.
pub fn run(args: &ComfortArgs) -> anyhow::Result<ExitCode> {
    check_out(&args.out, args.force)?;
    let choices = args
        .weighting
        .iter()
        .map(|s| s.parse::<WeightingChoice>())
        .collect::<Result<Vec<_>, _>>()
        .context("--weighting")?;
    let dir = &args.dataset;
    let manifest = dataset::read_manifest(dir)
        .with_context(|| format!("cannot load dataset {}", dir.display()))?;
    let weightings = comfort::channel_weightings(&manifest, &choices)
        .with_context(|| format!("cannot assess dataset {}", dir.display()))?;
    let ds =
        dataset::read(dir).with_context(|| format!("cannot load dataset {}", dir.display()))?;
    let report = comfort::assess_dataset(&ds, &weightings)
        .map_err(|(at, e)| anyhow::anyhow!("{}: {at}: {e}", dir.display()))?;
    print!("{}", report.to_table());
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
