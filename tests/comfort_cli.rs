//! `coordinator comfort`: the table and JSON on a dataset, and the errors
//! that must stop it before anything is written.

mod dataset_support;

use biodyn::comfort::{assess, Weighting};
use biodyn::dataset::{write, WriteOptions};
use dataset_support::synthetic;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

/// Runs the release `coordinator` binary through cargo (a test of the root
/// package has no `CARGO_BIN_EXE_` for another package's binary).
fn coordinator(args: &[&str]) -> Output {
    Command::new(env!("CARGO"))
        .args([
            "run",
            "--release",
            "-q",
            "-p",
            "coordinator",
            "--",
            "comfort",
        ])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn dataset(dir: &Path, fs: f64) {
    let ds = synthetic(&["seat", "backrest", "head"], fs, 2, 2, 3 * fs as usize, 5);
    write(dir, &ds, &WriteOptions::default()).unwrap();
}

#[test]
fn comfort_prints_a_table_and_writes_the_json_report() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    dataset(&dir, 1000.0);
    let out_path = tmp.path().join("comfort.json");
    let out = coordinator(&[
        "--dataset",
        dir.to_str().unwrap(),
        "--weighting",
        "head=Wb",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert!(stdout.starts_with("subject  trial  channel"), "{stdout}");
    // 4 trials x 3 channels.
    assert_eq!(stdout.lines().count(), 1 + 12, "{stdout}");
    assert!(
        stdout
            .lines()
            .any(|l| l.contains(" backrest ") && l.contains(" Wd ")),
        "{stdout}"
    );

    let json: Value = serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    let trials = json["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 4);
    let t0 = &trials[0];
    assert_eq!(t0["subject"], "S01");
    assert_eq!(t0["trial"], 1);
    for (ch, w) in [("seat", "Wk"), ("backrest", "Wd"), ("head", "Wb")] {
        let c = &t0["channels"][ch];
        assert_eq!(c["weighting"], w, "{ch}");
        for key in ["a_w", "vdv", "mtvv", "crest_factor"] {
            assert!(c[key].as_f64().unwrap() > 0.0, "{ch} {key}: {c}");
        }
    }
    // The numbers are the library's for the same samples (read back from
    // the written dataset, as the command did).
    let ds = biodyn::dataset::read(&dir).unwrap();
    let want = assess(&ds.trials[0].channels[0], 1000.0, Weighting::Wk).unwrap();
    assert_eq!(
        t0["channels"]["seat"]["a_w"].as_f64().unwrap(),
        want.metrics.a_w
    );
    assert_eq!(
        t0["channels"]["seat"]["vdv"].as_f64().unwrap(),
        want.metrics.vdv
    );

    // No overwrite without --force, checked before any work.
    let again = coordinator(&[
        "--dataset",
        dir.to_str().unwrap(),
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(1));
    assert!(
        text(&again.stderr).contains("pass --force"),
        "{}",
        text(&again.stderr)
    );
    assert!(again.stdout.is_empty());
    let forced = coordinator(&[
        "--dataset",
        dir.to_str().unwrap(),
        "--out",
        out_path.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(forced.status.code(), Some(0), "{}", text(&forced.stderr));
}

#[test]
fn bad_weighting_choices_and_low_rates_are_errors_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    dataset(&dir, 1000.0);
    let slow = tmp.path().join("slow");
    dataset(&slow, 250.0);
    let out_path = tmp.path().join("comfort.json");
    let d = dir.to_str().unwrap();
    let o = out_path.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["--dataset", d, "--weighting", "seat=Wq", "--out", o],
            "unknown frequency weighting `Wq`",
        ),
        (
            vec!["--dataset", d, "--weighting", "neck=Wk", "--out", o],
            "unknown channel `neck`",
        ),
        (
            vec!["--dataset", d, "--weighting", "head", "--out", o],
            "expected CHANNEL=WEIGHTING",
        ),
        (
            vec!["--dataset", slow.to_str().unwrap(), "--out", o],
            "sample rate 250 Hz is too low for weighting Wk",
        ),
    ] {
        let out = coordinator(&args);
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expect), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!out_path.exists(), "{args:?} wrote {o}");
    }
}
