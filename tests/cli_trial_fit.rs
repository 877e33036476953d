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
    assert!(one == two, "reports differ between 1 and 2 workers");
}
