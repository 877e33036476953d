//! `coordinator campaign submit` on a Slurm cluster: a job array of shards
//! and a merge job; one running task cancelled, the campaign resubmitted,
//! and the merged result byte-identical to `campaign run` on one host.
//!
//! Needs a reachable cluster (`scripts/slurm-cluster.sh start BASE`, then
//! `SLURM_CONF=BASE/etc/slurm.conf`); skips with a message otherwise, unless
//! `BIODYN_SLURM=1` requires it (as `.ci/run` does).

mod campaign_support;
mod ipc_support;

use campaign_support::*;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Whether `sinfo` answers; panics if not and `BIODYN_SLURM=1`.
fn cluster() -> bool {
    let up = Command::new("sinfo")
        .arg("-h")
        .output()
        .is_ok_and(|o| o.status.success());
    if !up {
        assert!(
            std::env::var("BIODYN_SLURM").as_deref() != Ok("1"),
            "BIODYN_SLURM=1 but no Slurm cluster answers `sinfo` (start one with scripts/slurm-cluster.sh start BASE and set SLURM_CONF)"
        );
        eprintln!(
            "skipped: no Slurm cluster reachable (sinfo failed); set BIODYN_SLURM=1 to require one"
        );
    }
    up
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

#[test]
fn slurm_array_with_a_cancelled_task_resubmitted_merges_byte_identical() {
    if !cluster() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    tiny_dataset(tmp.path(), "pop-b", 2);
    let plan = write_plan(
        tmp.path(),
        &format!(
            "datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\", \"wei-griffin-2dof\"]\n{FAST_FIT}"
        ),
    );
    let local = tmp.path().join("local");
    let out = run(&plan, &local);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let dir = tmp.path().join("slurm");
    let (array, merge) = submit(&plan, &dir);
    // Cancel task 2 once it has finished its first item (of two).
    let shard2 = "journal.shard-2-of-2.log";
    let deadline = Instant::now() + Duration::from_secs(300);
    while done_in(&dir, shard2) == 0 {
        assert!(Instant::now() < deadline, "task 2 finished no item");
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = Command::new("scancel")
        .arg(format!("{array}_2"))
        .status()
        .unwrap();
    assert!(st.success());
    wait_gone(&[&array, &merge], Duration::from_secs(300));
    assert_eq!(done_in(&dir, shard2), 1, "the cancel came too late");
    assert!(
        !dir.join("summary.json").exists(),
        "the merge ran after a cancelled task"
    );
    let before = mtimes(&dir);

    // Resubmitted: task 2 redoes its one unfinished item, task 1 nothing.
    let (array, merge) = submit(&plan, &dir);
    wait_gone(&[&array, &merge], Duration::from_secs(300));
    assert_eq!(done_in(&dir, shard2), 2);
    assert_eq!(done_in(&dir, "journal.shard-1-of-2.log"), 2);
    let after = mtimes(&dir);
    assert_not_rewritten(&before, &after);
    assert!(dir.join("summary.json").exists(), "the merge did not run");
    assert_eq!(results(&dir), results(&local));
}
