//! `coordinator`: the command-line front of `biodyn`.
//!
//! Exit codes: 0 success, 1 failure (the error chain is printed), 2 usage
//! error (clap's and our own checks of the command line), 3 a worker role
//! refused by its pool, 4 a campaign whose items all ran but some failed,
//! 130 an interrupted run (SIGINT / SIGTERM: a fit, diagnosis, ARMAX search,
//! assessment or campaign; nothing is written).

mod armax;
mod assess;
mod campaign;
mod comfort;
mod diagnose;
mod fit;
mod inspect;
mod roles;
mod shared;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// The allocator of every process of a run (the coordinator, and the
/// publisher and workers it re-executes it as): mimalloc instead of
/// glibc's malloc, whose free of every large simulation buffer of a polish
/// step consolidated its bins (allocation and freeing were ≈ 7 % of a
/// campaign's CPU samples; README, "Where the CPU goes").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Exit code of a usage error (clap's own and [`shared::Usage`]).
const USAGE: u8 = 2;
/// Exit code of a campaign whose items all ran but some failed.
pub const SOME_FAILED: u8 = 4;
/// Exit code of an interrupted run (SIGINT / SIGTERM; 128 + SIGINT):
/// [`shared::is_interrupted`].
pub const INTERRUPTED: u8 = 130;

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
    /// Seed 002's assessment of models on ride recordings: published parameters, then fitted.
    Assess(assess::AssessArgs),
    /// Estimate seat-to-head ARMAX models (seed 003) and search their orders with the workers.
    Armax(armax::ArmaxArgs),
    /// ISO 2631-1 / BS 6841 comfort: weighted r.m.s., VDV, MTVV, crest factor per channel.
    Comfort(comfort::ComfortArgs),
    /// Run many (dataset, job) items from a plan, resumably; or submit them to Slurm.
    Campaign(campaign::CampaignArgs),
    /// The publisher role of this coordinator's own worker pool.
    #[command(hide = true, name = roles::PUBLISHER)]
    Publisher(roles::RoleArgs),
    /// The worker role of this coordinator's own worker pool.
    #[command(hide = true, name = roles::WORKER)]
    Worker(roles::RoleArgs),
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        None => fit::run(&cli.fit),
        Some(Command::Fit(args)) => fit::run(&args),
        Some(Command::Inspect(args)) => inspect::run(&args),
        Some(Command::Diagnose(args)) => diagnose::run(&args),
        Some(Command::Armax(args)) => armax::run(&args),
        Some(Command::Comfort(args)) => comfort::run(&args),
        Some(Command::Campaign(args)) => campaign::run(&args),
        Some(Command::Assess(args)) => assess::run(&args),
        Some(Command::Publisher(args)) => roles::publisher(&args),
        Some(Command::Worker(args)) => roles::worker(&args),
    }
}

fn main() -> ExitCode {
    // clap exits with 2 on usage errors, 0 for --help.
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<shared::Usage>().is_some() {
                ExitCode::from(USAGE)
            } else if shared::is_interrupted(&e) {
                ExitCode::from(INTERRUPTED)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pool starts `coordinator publisher|worker --prefix P --capacity N`:
    /// those command lines must parse as the hidden roles.
    #[test]
    fn the_pools_child_command_lines_parse_as_the_hidden_roles() {
        let spec = biodyn::ipc::RunSpec::unique(2);
        for role in [roles::PUBLISHER, roles::WORKER] {
            let line = ["coordinator", role].into_iter().map(String::from);
            let cli = Cli::try_parse_from(line.chain(spec.args())).unwrap();
            assert!(matches!(
                (role, cli.command),
                (roles::PUBLISHER, Some(Command::Publisher(_)))
                    | (roles::WORKER, Some(Command::Worker(_)))
            ));
        }
    }
}
