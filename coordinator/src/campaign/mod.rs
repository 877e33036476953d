//! `coordinator campaign run | status | submit`: many (dataset, analysis) items
//! from a plan (`biodyn::campaign`), each run as a `coordinator <analysis>`
//! process of its own, journalled so that a rerun resumes; `submit` runs
//! the same as a Slurm job array and a merge job.
//!
//! An item runs as a child process so that a failing or crashing analysis is
//! recorded and the others go on; the child dies with the campaign
//! (`PR_SET_PDEATHSIG`: SIGTERM, so it stops its own workers).
//!
//! Files: the command line and `status` here, `run` ([`run`]: items as
//! child processes, the journal), the directory lock ([`lock`]), progress
//! ([`progress`]), `submit` ([`submit`]: sbatch). What the items are, the
//! status table, the summary and the Slurm scripts are `biodyn::campaign`'s.

mod lock;
mod progress;
mod run;
mod submit;

use anyhow::{bail, Context};
use biodyn::campaign::items::{self, ItemList};
use biodyn::campaign::journal::Journal;
use biodyn::campaign::plan::Plan;
use biodyn::campaign::status::CampaignStatus;
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::SystemTime;

/// `coordinator campaign`.
#[derive(Args, Debug)]
pub struct CampaignArgs {
    #[command(subcommand)]
    command: CampaignCommand,
}

#[derive(Subcommand, Debug)]
enum CampaignCommand {
    /// Run (or resume) the plan's items into DIR, then write the summary.
    Run(RunArgs),
    /// Show each item of DIR's campaign: done, running, failed or pending.
    Status(StatusArgs),
    /// Submit the plan to Slurm: a job array of shards and a merge job.
    Submit(SubmitArgs),
}

#[derive(Args, Debug)]
struct RunArgs {
    /// The campaign plan (TOML).
    plan: PathBuf,
    /// Campaign directory: reports, journal, logs, summary.
    #[arg(long)]
    dir: PathBuf,
    /// Worker processes per item; default: the plan's, else the number of cores.
    #[arg(long)]
    workers: Option<usize>,
    /// Run only shard I of N (`I/N`, 1-based) and write no summary.
    #[arg(long)]
    shard: Option<String>,
}

#[derive(Args, Debug)]
struct StatusArgs {
    /// Campaign directory.
    #[arg(long)]
    dir: PathBuf,
}

#[derive(Args, Debug)]
struct SubmitArgs {
    /// The campaign plan (TOML).
    plan: PathBuf,
    /// Campaign directory, on a filesystem every node sees.
    #[arg(long)]
    dir: PathBuf,
    /// Slurm partition; default: the cluster's default.
    #[arg(long)]
    partition: Option<String>,
    /// CPUs per array task (= worker processes per item).
    #[arg(long, default_value_t = 2)]
    cpus_per_task: usize,
    /// Array tasks (shards of items); default: one per item.
    #[arg(long)]
    tasks: Option<usize>,
}

/// `coordinator campaign …`.
pub fn run(args: &CampaignArgs) -> anyhow::Result<ExitCode> {
    match &args.command {
        CampaignCommand::Run(a) => run::run_items(a),
        CampaignCommand::Status(a) => status(a),
        CampaignCommand::Submit(a) => submit::submit(a),
    }
}

/// Loads the plan and checks every analysis option against its command
/// line, so a bad option is refused with its line before any work.
pub(super) fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let plan = Plan::load(path)?;
    let refusal = |argv: &[String]| {
        crate::Cli::try_parse_from(argv).err().map(|e| {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or("");
            first.trim_start_matches("error: ").to_string()
        })
    };
    for spec in &plan.analyses {
        let name = spec.analysis.name();
        let base: Vec<String> = ["coordinator", name, "--dataset", "."]
            .map(String::from)
            .to_vec();
        if let Some(why) = refusal(&base) {
            bail!(
                "{}:{}: analysis `{name}` is not available in this coordinator \
                 (`coordinator {name}`: {why}); expected an analysis it has",
                plan.file.display(),
                spec.line
            );
        }
        for o in &spec.options {
            let mut argv = base.clone();
            argv.extend(items::option_args(o));
            if let Some(why) = refusal(&argv) {
                bail!(
                    "{}:{}: option `{}` of analysis `{name}`: {why} \
                     (expected an option of `coordinator {name} --help`)",
                    plan.file.display(),
                    o.line,
                    o.key
                );
            }
        }
    }
    Ok(plan)
}

pub(super) fn now_unix() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn status(args: &StatusArgs) -> anyhow::Result<ExitCode> {
    let dir = &args.dir;
    let path = dir.join("items.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{} holds no campaign (no items.json: run `coordinator campaign run` first)",
            dir.display()
        )
    })?;
    let list: ItemList = serde_json::from_str(&text)
        .with_context(|| format!("{}: expected a campaign's item list", path.display()))?;
    let journal = Journal::read_dir(dir)?;
    let live = |lock: &Path| lock::live_holder(lock).is_some();
    print!(
        "{}",
        CampaignStatus::new(dir, &list, &journal, now_unix(), &live).to_table()
    );
    Ok(ExitCode::SUCCESS)
}
