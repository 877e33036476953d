//! `coordinator`: the command-line front of `biodyn`.

mod inspect;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Identify seated-human biodynamic models from vibration measurements.
#[derive(Parser)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check a wbv-dataset/1 directory and describe it.
    Inspect(inspect::InspectArgs),
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Inspect(args) => inspect::run(&args),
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
