//! The main job end to end: `coordinator` on generated campaigns — the
//! report is byte-identical for 1, 2 and 4 workers and when a worker is
//! killed mid-run, and a campaign without unmodelled effects gives back the
//! parameters of its key.

mod ipc_support;

use ipc_support::{build_binaries, children_of, is_worker, signal, wait_with_timeout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A `none`-effect speed-bump campaign and its key, generated once.
fn campaign(dir: &Path) -> (PathBuf, Value) {
    let bin = build_binaries();
    let data = dir.join("bump");
    let key = dir.join("key.json");
    let status = Command::new(bin.join("datasets"))
        .args(["generate", "bump40", "--seed", "11", "--out"])
        .arg(&data)
        .arg("--key")
        .arg(&key)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let key: Value = serde_json::from_str(&std::fs::read_to_string(&key).unwrap()).unwrap();
    (data, key)
}

fn coordinator(data: &Path, workers: usize, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(build_binaries().join("coordinator"));
    c.arg("--dataset")
        .arg(data)
        .args(["--workers", &workers.to_string(), "--out"])
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

#[test]
fn reports_are_identical_for_any_worker_count_and_recover_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, key) = campaign(tmp.path());
    let mut reports = Vec::new();
    for workers in [1, 2, 4] {
        let out = tmp.path().join(format!("fit{workers}.json"));
        assert!(coordinator(&data, workers, &out, &[])
            .status()
            .unwrap()
            .success());
        reports.push(std::fs::read(&out).unwrap());
    }
    assert!(
        reports.windows(2).all(|w| w[0] == w[1]),
        "reports differ between worker counts"
    );

    // The truth: every subject's parameters in the key.
    let report: Value = serde_json::from_slice(&reports[0]).unwrap();
    for name in ["k1", "c1", "k2", "c2"] {
        let truth: Vec<f64> = key["subjects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["params"][name].as_f64().unwrap())
            .collect();
        let mean = truth.iter().sum::<f64>() / truth.len() as f64;
        let (lo, hi) = truth
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let p = &report["parameters"][name];
        let (pop, fitted_mean) = (
            p["population"].as_f64().unwrap(),
            p["mean"].as_f64().unwrap(),
        );
        assert!(
            (lo..=hi).contains(&fitted_mean),
            "{name}: mean of subject fits {fitted_mean} outside the truth's spread {lo}..{hi}"
        );
        // "A few percent": the population average is not exactly the
        // response of the mean parameters (c2 is the farthest, 5.2 % at seed 11).
        assert!(
            (pop - mean).abs() / mean < 0.08,
            "{name}: population fit {pop} vs true mean {mean}"
        );
    }

    // Comfort (issue 11 item 5): the model is the truth here, so the fitted
    // model's predicted weighted r.m.s. and VDV of each body site match the
    // measured ones (noise and the sensor chain aside); the seat input has
    // no prediction.
    for site in ["head", "trunk"] {
        let c = &report["comfort"][site];
        assert_eq!(c["weighting"], "Wk", "{site}: {c}");
        for metric in ["a_w", "vdv"] {
            let m = c[format!("{metric}_measured")]["population"]
                .as_f64()
                .unwrap();
            let p = c[format!("{metric}_predicted")]["population"]
                .as_f64()
                .unwrap();
            assert!(
                (p / m - 1.0).abs() < 0.03,
                "{site} {metric}: predicted {p} vs measured {m}"
            );
        }
        let subject = &report["subjects"]["S01"]["comfort"]["channels"][site];
        assert!(
            subject["predicted"]["a_w"].as_f64().unwrap() > 0.0,
            "{subject}"
        );
    }
    assert!(report["comfort"]["seat"]["a_w_predicted"].is_null());
}

/// The coordinator's finished-stage lines (`STAGE: N jobs, M evaluations so
/// far`) in a stderr log.
fn stage_lines(log: &Path) -> Vec<String> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.ends_with(" evaluations so far"))
        .map(str::to_string)
        .collect()
}

#[test]
fn a_worker_killed_mid_run_changes_nothing_in_the_report() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, _) = campaign(tmp.path());
    // A finer grid keeps two workers busy for seconds.
    let fine = ["--points", "9", "--levels", "2", "--polish-iters", "50"];
    let reference = tmp.path().join("ref.json");
    let reference_log = tmp.path().join("ref.stderr");
    assert!(coordinator(&data, 1, &reference, &fine)
        .stderr(std::fs::File::create(&reference_log).unwrap())
        .status()
        .unwrap()
        .success());
    // The stages of the whole run: the same for any worker count, since the
    // work items come from the plan alone.
    let stages = stage_lines(&reference_log);
    assert!(
        stages.len() >= 2,
        "stages of the reference run: {stages:#?}"
    );
    let out = tmp.path().join("killed.json");
    // The coordinator's stderr goes to a file: a failure says why.
    let log = tmp.path().join("killed.stderr");
    let mut child = coordinator(&data, 2, &out, &fine)
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    // Wait until both workers are up and the first stage's items are done,
    // then kill one at once.
    let mut victim = None;
    for _ in 0..3000 {
        std::thread::sleep(Duration::from_millis(10));
        let kids = children_of(child.id());
        let workers: Vec<u32> = kids.into_iter().filter(|&p| is_worker(p)).collect();
        if workers.len() == 2 && !stage_lines(&log).is_empty() {
            victim = Some(workers[0]);
            break;
        }
    }
    let victim = victim.expect("two workers came up and finished the first stage");
    signal(victim, "KILL");
    // Read after the kill: fewer stages than the whole run's means the run
    // had not finished when the kill landed.
    let done_at_kill = stage_lines(&log);
    assert!(
        !done_at_kill.is_empty() && done_at_kill.len() < stages.len(),
        "the kill did not land mid-run: {} of {} stages done ({done_at_kill:#?})",
        done_at_kill.len(),
        stages.len()
    );
    eprintln!(
        "killed worker pid {victim} after {} of {} stages",
        done_at_kill.len(),
        stages.len()
    );
    let status =
        wait_with_timeout(&mut child, Duration::from_secs(300)).expect("coordinator finished");
    let stderr = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success(),
        "the run did not survive the killed worker (pid {victim}): {status}; coordinator stderr:\n{stderr}"
    );
    // The pool saw the worker go while it ran, and the run went on through
    // every stage.
    assert!(
        stderr.contains(&format!("worker pid {victim} exited")),
        "the pool did not report the killed worker (pid {victim}):\n{stderr}"
    );
    assert_eq!(stage_lines(&log), stages, "stages after the kill");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&reference).unwrap()
    );
}

#[test]
fn an_existing_report_is_not_overwritten_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("mine.json");
    std::fs::write(&out, "precious").unwrap();
    let status = Command::new(build_binaries().join("coordinator"))
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}

/// Issue 11: `cargo run -p coordinator` builds no `publisher`/`worker`, and
/// the pool looked for them beside the coordinator ("cannot start
/// …/publisher"). A coordinator copied alone into an empty directory runs
/// its own workers, with the same report as in its build directory.
#[test]
fn the_coordinator_alone_runs_its_own_workers() {
    let tmp = tempfile::tempdir().unwrap();
    let alone = tmp.path().join("bin");
    std::fs::create_dir(&alone).unwrap();
    let exe = alone.join("coordinator");
    std::fs::copy(build_binaries().join("coordinator"), &exe).unwrap();
    let mut reports = Vec::new();
    for (name, program) in [
        ("alone", exe),
        ("built", build_binaries().join("coordinator")),
    ] {
        let out = tmp.path().join(format!("{name}.json"));
        let run = Command::new(&program)
            .args(["--workers", "2", "--out"])
            .arg(&out)
            .stdout(Stdio::null())
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        reports.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(std::fs::read_dir(&alone).unwrap().count(), 1);
    assert!(reports[0] == reports[1], "the reports differ");

    // Issue 11: on the bundled campaign subject S14 ended in a side basin
    // (k2 at the physical limit 230 N/m, c2 986 N·s/m, every pair
    // |ρ| > 0.95) although a polish from the population's basin scores
    // higher; the polish from the population's optimum finds it. No fit
    // ends at a bound and no pair is flagged.
    let report: Value = serde_json::from_slice(&reports[0]).unwrap();
    for (id, s) in report["subjects"].as_object().unwrap() {
        for (name, p) in s["parameter_details"].as_object().unwrap() {
            assert!(p["at_bound"].is_null(), "{id} {name} at a bound: {p}");
        }
    }
    let k2 = report["subjects"]["S14"]["parameters"]["k2"]
        .as_f64()
        .unwrap();
    assert!((5_000.0..30_000.0).contains(&k2), "S14 k2 = {k2}");
    assert_eq!(report["strongly_correlated"], serde_json::json!([]));
}
