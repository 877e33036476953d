//! `coordinator campaign submit` on a Slurm cluster: a job array of shards
//! and a merge job; one running task cancelled and the campaign
//! resubmitted, or one running task requeued by Slurm; either way the
//! merged result is byte-identical to `campaign run` on one host.
//!
//! Needs a reachable cluster (`scripts/slurm-cluster.sh start BASE`, then
//! `SLURM_CONF=BASE/etc/slurm.conf`): the tests are ignored by the plain
//! test command and run by `.ci/run` with `-- --ignored` on the cluster it
//! starts. Run without `BIODYN_SLURM` or `SLURM_CONF` set, or without a
//! cluster answering `sinfo`, they fail saying so.

mod campaign_support;
mod ipc_support;

use campaign_support::*;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Panics, saying what is missing, unless `BIODYN_SLURM` or `SLURM_CONF`
/// is set and a cluster answers `sinfo`.
fn require_cluster() {
    assert!(
        std::env::var_os("BIODYN_SLURM").is_some() || std::env::var_os("SLURM_CONF").is_some(),
        "neither BIODYN_SLURM nor SLURM_CONF is set: these tests need a Slurm cluster \
         (scripts/slurm-cluster.sh start BASE, then SLURM_CONF=BASE/etc/slurm.conf BIODYN_SLURM=1)"
    );
    let up = Command::new("sinfo")
        .arg("-h")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        up,
        "no Slurm cluster answers `sinfo` (start one with scripts/slurm-cluster.sh start BASE and set SLURM_CONF=BASE/etc/slurm.conf)"
    );
}

/// Submits the plan; returns (array id, merge id).
fn submit(plan: &Path, dir: &Path) -> (String, String) {
    let out = campaign(&[
        &"submit",
        &plan,
        &"--dir",
        &dir,
        &"--cpus-per-task",
        &"1",
        &"--tasks",
        &"2",
    ])
    .output()
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    // "array ID (2 tasks, 4 items), merge ID"
    let words: Vec<&str> = text.split_whitespace().collect();
    (words[1].to_string(), words.last().unwrap().to_string())
}

/// Waits until Slurm no longer lists `jobs`.
fn wait_gone(jobs: &[&str], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    loop {
        let out = Command::new("squeue")
            .args(["-h", "-j", &jobs.join(",")])
            .output()
            .unwrap();
        if String::from_utf8_lossy(&out.stdout).trim().is_empty() {
            return;
        }
        assert!(Instant::now() < deadline, "jobs {jobs:?} still queued");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn done_in(dir: &Path, journal: &str) -> usize {
    std::fs::read_to_string(dir.join(journal))
        .map(|t| {
            t.lines()
                .filter(|l| l.contains("\"status\":\"done\""))
                .count()
        })
        .unwrap_or(0)
}

/// Two tiny datasets × two models (four items) run on one host into
/// `root/local`; returns the plan.
fn plan_run_locally(root: &Path) -> std::path::PathBuf {
    tiny_dataset(root, "pop-a", 1);
    tiny_dataset(root, "pop-b", 2);
    let plan = write_plan(
        root,
        &format!(
            "datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\", \"wei-griffin-2dof\"]\n{FAST_FIT}"
        ),
    );
    let out = run(&plan, &root.join("local"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    plan
}

/// Waits until task 2's journal has a finished item (of two).
fn await_first_item_of_task_2(dir: &Path) {
    let deadline = Instant::now() + Duration::from_secs(300);
    while done_in(dir, SHARD_2) == 0 {
        assert!(Instant::now() < deadline, "task 2 finished no item");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Task 2's journal.
const SHARD_2: &str = "journal.shard-2-of-2.log";

#[test]
#[ignore = "needs a Slurm cluster: .ci/run starts one"]
fn slurm_array_with_a_cancelled_task_resubmitted_merges_byte_identical() {
    require_cluster();
    let tmp = tempfile::tempdir().unwrap();
    let plan = plan_run_locally(tmp.path());
    let local = tmp.path().join("local");

    let dir = tmp.path().join("slurm");
    let (array, merge) = submit(&plan, &dir);
    // Cancel task 2 once it has finished its first item (of two).
    await_first_item_of_task_2(&dir);
    let st = Command::new("scancel")
        .arg(format!("{array}_2"))
        .status()
        .unwrap();
    assert!(st.success());
    wait_gone(&[&array, &merge], Duration::from_secs(300));
    assert_eq!(done_in(&dir, SHARD_2), 1, "the cancel came too late");
    assert!(
        !dir.join("summary.json").exists(),
        "the merge ran after a cancelled task"
    );
    let before = mtimes(&dir);

    // Resubmitted: task 2 redoes its one unfinished item, task 1 nothing.
    let (array, merge) = submit(&plan, &dir);
    wait_gone(&[&array, &merge], Duration::from_secs(300));
    assert_eq!(done_in(&dir, SHARD_2), 2);
    assert_eq!(done_in(&dir, "journal.shard-1-of-2.log"), 2);
    let after = mtimes(&dir);
    assert_not_rewritten(&before, &after);
    assert!(dir.join("summary.json").exists(), "the merge did not run");
    assert_eq!(results(&dir), results(&local));
}

/// `scontrol requeue` of a running task: Slurm kills it and runs it again
/// (the merge waits for it); the second run redoes only the item the first
/// did not finish, and the merge's result is byte-identical.
#[test]
#[ignore = "needs a Slurm cluster: .ci/run starts one"]
fn slurm_requeued_task_redoes_only_its_unfinished_item_and_merges_byte_identical() {
    require_cluster();
    let tmp = tempfile::tempdir().unwrap();
    let plan = plan_run_locally(tmp.path());
    let dir = tmp.path().join("slurm");
    let (array, merge) = submit(&plan, &dir);
    await_first_item_of_task_2(&dir);
    let before = mtimes(&dir);
    let st = Command::new("scontrol")
        .args(["requeue", &format!("{array}_2")])
        .status()
        .unwrap();
    assert!(st.success());
    wait_gone(&[&array, &merge], Duration::from_secs(300));
    // One done line per item: the requeued task did not redo its first one.
    assert_eq!(done_in(&dir, SHARD_2), 2, "the requeue came too late");
    assert_eq!(done_in(&dir, "journal.shard-1-of-2.log"), 2);
    assert_not_rewritten(&before, &mtimes(&dir));
    // Both runs of task 2 appended to its output: the second had one item to run.
    let log = std::fs::read_to_string(dir.join(format!("slurm/task-{array}_2.out"))).unwrap();
    let counts: Vec<&str> = log
        .lines()
        .filter_map(|l| l.rsplit_once(" to run").map(|(before, _)| before))
        .filter_map(|before| before.rsplit(' ').next())
        .collect();
    assert_eq!(counts, ["2", "1"], "{log}");
    assert!(dir.join("summary.json").exists(), "the merge did not run");
    assert_eq!(results(&dir), results(&tmp.path().join("local")));
}
