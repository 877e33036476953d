//! `coordinator inspect`: exit codes 0 (valid), 1 (invalid, the error names
//! file and line), 2 (usage), and what the table and JSON report.

mod dataset_support;

use biodyn::dataset::{write, WriteOptions};
use dataset_support::{synthetic, write_text_dataset};
use std::path::Path;
use std::process::{Command, Output};

/// Runs the release `coordinator` binary through cargo: a test of the root
/// package has no `CARGO_BIN_EXE_` for another package's binary.
fn coordinator(args: &[&str]) -> Output {
    Command::new(env!("CARGO"))
        .args(["run", "--release", "-q", "-p", "coordinator", "--"])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs")
}

fn inspect(dir: &Path, json: bool) -> Output {
    let dir = dir.to_str().unwrap();
    if json {
        coordinator(&["inspect", "--dataset", dir, "--json"])
    } else {
        coordinator(&["inspect", "--dataset", dir])
    }
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn inspect_describes_a_valid_dataset_and_warns_of_clipping() {
    let mut ds = synthetic(&["seat", "head"], 1000.0, 2, 2, 2000, 21);
    // Subject S01 trial 2's head sensor saturates at +-1.5 m/s^2.
    for x in &mut ds.trials[1].channels[1] {
        *x = x.clamp(-1.5, 1.5);
    }
    let clipped = ds.trials[1].channels[1]
        .iter()
        .filter(|x| x.abs() == 1.5)
        .count();
    assert!(clipped > 10);
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), &ds, &WriteOptions::default()).unwrap();

    let out = inspect(dir.path(), false);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("dataset      synthetic"), "{stdout}");
    assert!(
        stdout.contains("subjects     2: S01 (60 kg, 2 trials), S02 (62.5 kg, 2 trials)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("trials       4, 2.000-2.000 s long"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!(
            "warning: subject S01 trial 2 channel `head`: {clipped} samples"
        )),
        "{stdout}"
    );

    let out = inspect(dir.path(), true);
    assert_eq!(out.status.code(), Some(0));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["trials"].as_array().unwrap().len(), 4);
    assert_eq!(json["channels"][1]["clipped_samples"], clipped);
    assert_eq!(json["clip_warnings"].as_array().unwrap().len(), 1);
    // RMS and peak of the seat channel over all trials, computed here.
    let seat: Vec<f64> = ds
        .trials
        .iter()
        .flat_map(|t| t.channels[0].clone())
        .collect();
    let rms = (seat.iter().map(|x| x * x).sum::<f64>() / seat.len() as f64).sqrt();
    let peak = seat.iter().fold(0.0f64, |p, x| p.max(x.abs()));
    let got_rms = json["channels"][0]["rms"].as_f64().unwrap();
    assert!((got_rms - rms).abs() <= 1e-12 * rms, "{got_rms} vs {rms}");
    assert_eq!(json["channels"][0]["peak"].as_f64().unwrap(), peak);
}

#[test]
fn inspect_reports_an_invalid_dataset_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    write_text_dataset(dir.path());
    let csv = dir.path().join("S02_T01.csv");
    let broken = std::fs::read_to_string(&csv)
        .unwrap()
        .replace("2.503,", "2.509,");
    std::fs::write(&csv, broken).unwrap();
    let out = inspect(dir.path(), false);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains(&format!("{}:5: time step", csv.display())),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn inspect_without_dataset_is_a_usage_error() {
    let out = coordinator(&["inspect"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--dataset"));
}
