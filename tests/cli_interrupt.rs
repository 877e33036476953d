//! Cancellation: SIGINT to a running `coordinator` fit or diagnosis stops
//! its workers and exits 130 (its own code, as an interrupted campaign),
//! leaving no `--out` report behind.

mod ipc_support;

use ipc_support::{build_binaries, signal, wait_with_timeout};
use std::io::BufRead;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// Runs `coordinator ARGS --dataset <bundled bump40> --workers 2 --out
/// FILE`, sends SIGINT once stderr shows the line `ready` (the fit is
/// under way), and checks the exit code, the message and that FILE was
/// not written.
fn interrupted_after(args: &[&str], ready: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report.json");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/bump40");
    let mut child = Command::new(build_binaries().join("coordinator"))
        .args(args)
        .arg("--dataset")
        .arg(&data)
        .args(["--workers", "2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line.clone());
            all += &line;
            all += "\n";
        }
        all
    });
    assert!(
        rx.iter().any(|l| l.contains(ready)),
        "the run ended before `{ready}`"
    );
    signal(child.id(), "INT");
    let status = wait_with_timeout(&mut child, Duration::from_secs(120)).expect("the run stopped");
    let err = reader.join().unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(
        err.contains("cancelled") || err.contains("interrupted"),
        "{err}"
    );
    assert!(!out.exists(), "a report was written after the interrupt");
    assert!(
        std::fs::read_dir(tmp.path()).unwrap().next().is_none(),
        "files left behind"
    );
}

#[test]
fn sigint_during_a_fit_exits_130_and_writes_no_report() {
    // Twelve grid levels: the fit runs for many seconds after the first.
    interrupted_after(&["fit", "--levels", "12"], "grid level 1/12");
}

#[test]
fn sigint_during_a_diagnosis_exits_130_and_writes_no_report() {
    interrupted_after(&["diagnose"], "base grid level 1/");
}
