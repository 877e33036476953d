//! `coordinator`: the command-line front of `biodyn`.

mod armax;
mod diagnose;
mod fit;
mod inspect;
mod transmissibility;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Identify seated-human biodynamic models from vibration measurements.
#[derive(Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// With no subcommand: fit (the bump study's model on the bundled campaign by default).
    #[command(flatten)]
    fit: fit::FitArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Fit a model to a dataset with worker processes (the default).
    Fit(fit::FitArgs),
    /// Diagnose the gap between a fitted model and the data: where, which effect, how much.
    Diagnose(diagnose::DiagnoseArgs),
    /// Check a wbv-dataset/1 directory and describe it.
    Inspect(inspect::InspectArgs),
    /// Estimate seat-to-head ARMAX models (seed 003) and search their orders with the workers.
    Armax(armax::ArmaxArgs),
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        None => fit::run(&cli.fit),
        Some(Command::Fit(args)) => fit::run(&args),
        Some(Command::Inspect(args)) => inspect::run(&args),
        Some(Command::Diagnose(args)) => diagnose::run(&args),
        Some(Command::Armax(args)) => armax::run(&args),
    }
}

fn main() -> ExitCode {
    // clap exits with 2 on usage errors, 0 for --help.
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
