//! `campaign submit`: the batch scripts of a campaign on Slurm — a job
//! array whose tasks run the shards, and a merge job (after all of them)
//! that runs the whole plan, finding every item done, and writes the
//! summary. Calling `sbatch` is the coordinator's part.

use std::path::Path;

/// What the scripts run.
pub struct Scripts<'a> {
    /// The coordinator executable (on a path every node sees).
    pub exe: &'a Path,
    /// The plan (absolute).
    pub plan: &'a Path,
    /// The campaign directory (absolute).
    pub dir: &'a Path,
    /// Directory of Slurm's output files.
    pub output: &'a Path,
    /// Array tasks (shards).
    pub tasks: usize,
    /// CPUs per task (= worker processes per item).
    pub cpus_per_task: usize,
    /// The coordinator's exit code for "items ran, some failed (recorded)",
    /// which still lets the merge run.
    pub some_failed: u8,
}

/// `s` quoted for bash.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

impl Scripts<'_> {
    /// The `campaign run … --dir …` command line, quoted.
    fn run_line(&self) -> String {
        let q = |p: &Path| shell_quote(&p.display().to_string());
        format!(
            "{} campaign run {} --dir {}",
            q(self.exe),
            q(self.plan),
            q(self.dir)
        )
    }

    /// The exit-status lines: exit 0 for `some_failed`, else the status.
    fn tail(&self) -> String {
        format!(
            "rc=$?\n[ \"$rc\" -eq {} ] && exit 0\nexit \"$rc\"\n",
            self.some_failed
        )
    }

    /// The job array: task `$SLURM_ARRAY_TASK_ID` runs that shard.
    pub fn array(&self) -> String {
        format!(
            "#!/bin/bash\n\
             #SBATCH --job-name=biodyn-campaign\n\
             #SBATCH --array=1-{tasks}\n\
             #SBATCH --cpus-per-task={cpus}\n\
             #SBATCH --output={out}/task-%A_%a.out\n\
             #SBATCH --open-mode=append\n\
             #SBATCH --requeue\n\
             {run} --shard \"$SLURM_ARRAY_TASK_ID/{tasks}\" --workers \"$SLURM_CPUS_PER_TASK\"\n\
             {tail}",
            tasks = self.tasks,
            cpus = self.cpus_per_task,
            out = self.output.display(),
            run = self.run_line(),
            tail = self.tail(),
        )
    }

    /// The merge job: the whole plan (every item found done), the summary.
    pub fn merge(&self) -> String {
        format!(
            "#!/bin/bash\n\
             #SBATCH --job-name=biodyn-campaign-merge\n\
             #SBATCH --cpus-per-task={cpus}\n\
             #SBATCH --output={out}/merge-%j.out\n\
             {run} --workers \"$SLURM_CPUS_PER_TASK\"\n\
             {tail}",
            cpus = self.cpus_per_task,
            out = self.output.display(),
            run = self.run_line(),
            tail = self.tail(),
        )
    }
}
