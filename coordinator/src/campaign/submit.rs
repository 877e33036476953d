//! `coordinator campaign submit`: the plan as a Slurm job array of shards
//! and a merge job (`biodyn::campaign::slurm`'s scripts), by `sbatch`.

use super::{load_plan, SubmitArgs};
use crate::SOME_FAILED as EXIT_SOME_FAILED;
use anyhow::{bail, Context};
use biodyn::campaign::journal::write_atomic;
use biodyn::campaign::slurm::Scripts;
use std::path::Path;
use std::process::{Command, ExitCode};

/// Runs `sbatch --parsable` on `script` with `extra` options; returns the job id.
fn sbatch(script: &Path, extra: &[String]) -> anyhow::Result<String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(extra)
        .arg(script)
        .output()
        .context("cannot run sbatch (is Slurm installed and SLURM_CONF set?)")?;
    if !out.status.success() {
        bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    Ok(text.trim().split(';').next().unwrap_or("").to_string())
}

pub(super) fn submit(args: &SubmitArgs) -> anyhow::Result<ExitCode> {
    let plan = load_plan(&args.plan)?;
    let items = plan.items().len();
    let tasks = args.tasks.unwrap_or(items).clamp(1, items.max(1));
    if args.cpus_per_task == 0 {
        bail!("--cpus-per-task must be at least 1");
    }
    std::fs::create_dir_all(&args.dir)
        .with_context(|| format!("cannot create {}", args.dir.display()))?;
    let dir = std::fs::canonicalize(&args.dir)?;
    let plan_path = std::fs::canonicalize(&args.plan)?;
    let slurm = dir.join("slurm");
    std::fs::create_dir_all(&slurm)?;
    let exe = std::env::current_exe()?;
    let scripts = Scripts {
        exe: &exe,
        plan: &plan_path,
        dir: &dir,
        output: &slurm,
        tasks,
        cpus_per_task: args.cpus_per_task,
        some_failed: EXIT_SOME_FAILED,
    };
    let (array_sh, merge_sh) = (slurm.join("array.sh"), slurm.join("merge.sh"));
    write_atomic(&array_sh, scripts.array().as_bytes())?;
    write_atomic(&merge_sh, scripts.merge().as_bytes())?;
    let part: Vec<String> = args
        .partition
        .iter()
        .map(|p| format!("--partition={p}"))
        .collect();
    let array_id = sbatch(&array_sh, &part)?;
    let mut extra = part.clone();
    extra.push(format!("--dependency=afterok:{array_id}"));
    extra.push("--kill-on-invalid-dep=yes".to_string());
    let merge_id = sbatch(&merge_sh, &extra)?;
    println!("array {array_id} ({tasks} tasks, {items} items), merge {merge_id}");
    Ok(ExitCode::SUCCESS)
}
