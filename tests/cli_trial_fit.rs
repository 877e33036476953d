//! The trial-by-trial fit (continuous records, multi-start
//! Levenberg–Marquardt, one `Lm` work item per start) end to end: the
//! report is byte-identical for 1 and 2 workers.

mod ipc_support;

use ipc_support::build_binaries;
use std::path::Path;
use std::process::{Command, Stdio};

#[test]
fn lm_fit_reports_are_identical_for_1_and_2_workers() {
    let bin = build_binaries();
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("road30");
    let status = Command::new(bin.join("datasets"))
        .args(["generate", "road30", "--out"])
        .arg(&data)
        .arg("--key")
        .arg(tmp.path().join("key.json"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let fit = |workers: usize, out: &Path| {
        // Four starts of at most five steps over two workers: the jobs
        // interleave differently between the runs, their answers must not.
        let status = Command::new(bin.join("coordinator"))
            .arg("--dataset")
            .arg(&data)
            .args(["--model", "boileau-rakheja-4dof", "--criterion", "rmsd"])
            .args(["--starts", "4", "--max-iters", "5", "--per-trial"])
            .args(["--workers", &workers.to_string(), "--out"])
            .arg(out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(
            status.success(),
            "coordinator with {workers} workers failed"
        );
        std::fs::read(out).unwrap()
    };
    let one = fit(1, &tmp.path().join("one.json"));
    let two = fit(2, &tmp.path().join("two.json"));
    let report: serde_json::Value = serde_json::from_slice(&one).unwrap();
    assert_eq!(
        report["schema"], "biodyn-trial-fit-report/1",
        "a trial-by-trial fit"
    );
    assert_eq!(report["per_trial"].as_object().unwrap().len(), 9);
    // Issue 11 item 5 on rides: every trial's measured and predicted
    // ISO 2631-1 comfort, the predicted head a_w the fitted model's own (a
    // few LM steps from the published parameters: the same order as the
    // measured, not a copy of it).
    for (id, s) in report["subjects"].as_object().unwrap() {
        let trials = s["comfort"].as_object().unwrap();
        assert_eq!(trials.len(), s["trials"].as_array().unwrap().len(), "{id}");
        for (t, c) in trials {
            let head = &c["channels"]["head"];
            let (m, p) = (
                head["measured"]["a_w"].as_f64().unwrap(),
                head["predicted"]["a_w"].as_f64().unwrap(),
            );
            assert!(p != m && (0.5..2.0).contains(&(p / m)), "{t}: {m} vs {p}");
            assert!(c["channels"]["seat"]["predicted"].is_null(), "{t}");
        }
    }
    assert!(one == two, "reports differ between 1 and 2 workers");
}
