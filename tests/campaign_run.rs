//! `coordinator campaign run`: resume after SIGKILL, the journal's
//! checksums, what a changed plan redoes, the lock, a failing item, and
//! the summary.

mod campaign_support;
mod ipc_support;

use campaign_support::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// Two tiny datasets, two models, fit: four items.
fn setup(root: &Path) -> std::path::PathBuf {
    tiny_dataset(root, "pop-a", 1);
    tiny_dataset(root, "pop-b", 2);
    write_plan(
        root,
        &format!(
            "datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\", \"wei-griffin-2dof\"]\n{FAST_FIT}"
        ),
    )
}

#[test]
fn campaign_resumes_after_sigkill_without_recomputing_finished_items() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = setup(tmp.path());
    let reference = tmp.path().join("reference");
    let out = run(&plan, &reference);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(journal_done(&reference).len(), 4);

    // Kill the coordinator once the first item is journalled.
    let dir = tmp.path().join("killed");
    let mut child = campaign(&[&"run", &plan, &"--dir", &dir, &"--workers", &"2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while !dir.exists() || journal_done(&dir).is_empty() {
        assert!(Instant::now() < deadline, "no item finished");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the campaign ended before the kill"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let finished = journal_done(&dir);
    assert!(finished.len() < 4, "the kill came too late: {finished:?}");
    let before = mtimes(&dir);
    assert_eq!(before.len(), finished.len());
    // The killed item's process died with the campaign (PR_SET_PDEATHSIG),
    // so nothing writes into the directory behind the resumed run's back.

    let out = run(&plan, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(to_run(&out), 4 - finished.len());
    let after = mtimes(&dir);
    assert_not_rewritten(&before, &after);
    assert_eq!(results(&dir), results(&reference));
    // Every item is done once: the finished ones were not run again.
    let mut done = journal_done(&dir);
    done.sort();
    done.dedup();
    assert_eq!(done.len(), journal_done(&dir).len());
    // A third run has nothing to do.
    assert_eq!(to_run(&run(&plan, &dir)), 0);
}

#[test]
fn corrupt_journal_line_redoes_only_its_item() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = setup(tmp.path());
    let dir = tmp.path().join("c");
    assert!(run(&plan, &dir).status.success());
    let reference = results(&dir);
    let journal = dir.join("journal.log");
    let text = std::fs::read_to_string(&journal).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let victim = lines
        .iter()
        .position(|l| l.contains("\"status\":\"done\"") && l.contains("pop-b/fit/bump-2dof"))
        .unwrap();
    lines[victim] = lines[victim].replacen("done", "dona", 1); // checksum no longer matches
    let last = lines.len() - 1;
    let torn = lines[last].len() / 2;
    lines[last].truncate(torn); // the last item's line torn in half
    std::fs::write(&journal, lines.join("\n")).unwrap();
    let before = mtimes(&dir);

    let out = run(&plan, &dir);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("corrupt or truncated journal line"), "{err}");
    assert_eq!(to_run(&out), 2, "{err}");
    let after = mtimes(&dir);
    let changed: Vec<&String> = before
        .iter()
        .zip(&after)
        .filter(|(b, a)| b.1 != a.1)
        .map(|(b, _)| &b.0)
        .collect();
    assert_eq!(
        changed,
        [
            "pop-b.fit.bump-2dof.json",
            "pop-b.fit.wei-griffin-2dof.json"
        ]
    );
    assert_eq!(results(&dir), reference);
}

#[test]
fn changed_plan_option_or_dataset_redoes_only_affected_items() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    tiny_dataset(tmp.path(), "pop-b", 2);
    let plan_text = |points: usize| {
        format!(
            "datasets = [\"pop-*\"]\nmodels = [\"bump-2dof\"]\n\
             [analysis.fit]\nlevels = 2\npoints = {points}\nsurvivors = 2\npolish-iters = 0\n\
             [analysis.armax]\nna = 2\nnb = 2\nnc = 1\nnk = 1\n"
        )
    };
    let plan = write_plan(tmp.path(), &plan_text(5));
    let dir = tmp.path().join("c");
    let out = run(&plan, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(to_run(&out), 4);
    let m0 = mtimes(&dir);

    // A fit option: both fit items, not the armax ones.
    write_plan(tmp.path(), &plan_text(7));
    let out = run(&plan, &dir);
    assert_eq!(to_run(&out), 2);
    let m1 = mtimes(&dir);
    let changed = |a: &[(String, std::time::SystemTime)], b: &[(String, std::time::SystemTime)]| {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.1 != y.1)
            .map(|(x, _)| x.0.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(
        changed(&m0, &m1),
        ["pop-a.fit.bump-2dof.json", "pop-b.fit.bump-2dof.json"]
    );

    // A dataset's content (not its name): that dataset's items only.
    let manifest = tmp.path().join("pop-b/manifest.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(
        &manifest,
        text.replacen("\"description\": \"", "\"description\": \"edited ", 1),
    )
    .unwrap();
    let out = run(&plan, &dir);
    assert_eq!(to_run(&out), 2);
    let m2 = mtimes(&dir);
    assert_eq!(
        changed(&m1, &m2),
        ["pop-b.armax.json", "pop-b.fit.bump-2dof.json"]
    );
}

#[test]
fn second_campaign_on_a_directory_in_use_is_refused_and_a_stale_lock_is_taken_over() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    let plan = write_plan(
        tmp.path(),
        &format!("datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\"]\n{FAST_FIT}"),
    );
    let dir = tmp.path().join("c");
    std::fs::create_dir_all(&dir).unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    let lock = dir.join("campaign.lock");
    // A live holder: this test process.
    std::fs::write(&lock, format!("{} {}", std::process::id(), host.trim())).unwrap();
    let out = run(&plan, &dir);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("is in use by another campaign") && err.contains("campaign.lock"),
        "{err}"
    );
    assert!(
        !dir.join("journal.log").exists(),
        "work started despite the lock"
    );
    // A shard run is refused by the whole run's lock too.
    let out = campaign(&[&"run", &plan, &"--dir", &dir, &"--shard", &"1/2"])
        .output()
        .unwrap();
    assert!(!out.status.success());

    // A dead holder (a pid that has exited): stale, taken over, removed at the end.
    let mut dead = std::process::Command::new("true").spawn().unwrap();
    let pid = dead.id();
    dead.wait().unwrap();
    std::fs::write(&lock, format!("{pid} {}", host.trim())).unwrap();
    let out = run(&plan, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!lock.exists());
}

#[test]
fn failed_item_is_recorded_while_the_rest_finish() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    let bad = tiny_dataset(tmp.path(), "pop-bad", 2);
    // A trial file cut short: the manifest is fine, the analysis fails reading it.
    let csv = bad.join("S01_T01.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, &text[..text.len() / 3]).unwrap();
    let plan = write_plan(
        tmp.path(),
        &format!("datasets = [\"pop-bad\", \"pop-a\"]\nmodels = [\"bump-2dof\"]\n{FAST_FIT}"),
    );
    let dir = tmp.path().join("c");
    let out = run(&plan, &dir);
    assert_eq!(
        out.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(journal_done(&dir), ["pop-a/fit/bump-2dof"]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["items"][0]["status"], "failed");
    assert_eq!(summary["items"][1]["status"], "done");
    let status = campaign(&[&"status", &"--dir", &dir]).output().unwrap();
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("failed   pop-bad/fit/bump-2dof"), "{text}");
    assert!(
        text.contains("S01_T01.csv"),
        "the error names the bad file: {text}"
    );
    assert!(
        text.contains("2 items: 1 done, 0 running, 1 failed, 0 pending"),
        "{text}"
    );
}

#[test]
fn summary_compares_models_fitted_to_one_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    tiny_dataset(tmp.path(), "pop-a", 1);
    let plan = write_plan(
        tmp.path(),
        &format!(
            "datasets = [\"pop-a\"]\nmodels = [\"bump-2dof\", \"wei-griffin-2dof\"]\n{FAST_FIT}"
        ),
    );
    let dir = tmp.path().join("c");
    assert!(run(&plan, &dir).status.success());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    // The summary carries each report's figures unchanged.
    for fit in s["fits"].as_array().unwrap() {
        let file = format!("{}.json", fit["item"].as_str().unwrap().replace('/', "."));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("reports").join(file)).unwrap())
                .unwrap();
        for (name, p) in fit["parameters"].as_object().unwrap() {
            assert_eq!(p["population"], r["parameters"][name]["population"]);
            assert_eq!(p["sd"], r["parameters"][name]["sd"]);
        }
        assert_eq!(fit["head_resonances_hz"], r["head_resonances_hz"]);
    }
    let models = s["comparisons"][0]["models"].as_array().unwrap();
    assert_eq!(models.len(), 2);
    let mean = |m: &serde_json::Value| m["mean_pcc"].as_f64().unwrap();
    assert!(mean(&models[0]) >= mean(&models[1]));
    assert_eq!(models[0]["rank"], 1);
}
