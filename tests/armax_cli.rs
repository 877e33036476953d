//! `coordinator armax` end to end with the real coordinator and worker binaries: seed 003's
//! configuration on a 62.5 Hz seat-to-head set simulated from a known ARMAX system, an order
//! search that gives byte-identical reports with one and two workers, and clear errors.

mod dataset_support;
mod ipc_support;
#[path = "armax_support/simulated_set.rs"]
mod simulated_set;

use biodyn::armax::ArmaxModel;
use biodyn::dataset::{write, WriteOptions};
use dataset_support::manifest;
use rand_distr::{Distribution, Normal};
use serde_json::Value;
use simulated_set::simulated_set;
use std::path::Path;
use std::process::{Command, Output};

const FS_HZ: f64 = 62.5;

/// The simulated seat-to-head system: one resonance at 5 Hz (pole radius 0.9), seed 003's delay `nk = 2`.
fn truth() -> ArmaxModel {
    let w = 2.0 * std::f64::consts::PI * 5.0 / FS_HZ;
    ArmaxModel {
        a: vec![-2.0 * 0.9 * w.cos(), 0.81],
        b: vec![0.3, 0.2],
        c: vec![0.4],
        nk: 2,
    }
}

/// `trials` trials of `len` samples: 1 s of rest (tiny sensor noise) then a white seat input,
/// head = the truth's response plus small innovations.
fn write_dataset(dir: &Path, channels: &[&str], trials: u32, len: usize) {
    let normal = Normal::new(0.0, 1.0).unwrap();
    let rest = FS_HZ as usize;
    let m = manifest(channels, FS_HZ, 1, trials);
    let ds = simulated_set(m, &truth(), 3, 0.01, |rng| {
        (0..len)
            .map(|n| normal.sample(rng) * if n < rest { 1e-4 } else { 1.0 })
            .collect()
    });
    write(dir, &ds, &WriteOptions::default()).unwrap();
}

fn armax(args: &[&str]) -> Output {
    let bin = ipc_support::build_binaries().join("coordinator");
    Command::new(bin)
        .arg("armax")
        .args(args)
        .output()
        .expect("the coordinator runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn ok(out: &Output) -> String {
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    stdout
}

fn failure(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    text(&out.stderr)
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn seed_003_configuration_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), &["seat", "head"], 3, 1000);
    let report = dir.path().join("report.json");
    let d = dir.path().to_str().unwrap();
    let r = report.to_str().unwrap();
    let stdout = ok(&armax(&[
        "--dataset",
        d,
        "--na",
        "8",
        "--nb",
        "8",
        "--nc",
        "3",
        "--nk",
        "2",
        "--workers",
        "2",
        "--out",
        r,
    ]));
    assert!(stdout.contains("best [8 8 3 2]"), "{stdout}");
    assert!(stdout.contains("wan-schimmels-4dof"), "{stdout}");
    let json = read_json(&report);
    let best = &json["best"];
    assert_eq!(
        [&best["na"], &best["nb"], &best["nc"], &best["nk"]],
        [8, 8, 3, 2]
    );
    for (k, n) in [("a", 8), ("b", 8), ("c", 3)] {
        assert_eq!(best[k].as_array().unwrap().len(), n, "{k}");
        assert_eq!(best[format!("{k}_std_errors")].as_array().unwrap().len(), n);
    }
    assert_eq!(json["options"]["tolerance_percent"], 1e-6);
    assert_eq!(json["options"]["max_iterations"], 200);
    assert_eq!(json["candidates"].as_array().unwrap().len(), 1);
    assert_eq!(best["fit_percent_prediction"].as_array().unwrap().len(), 3);
    for k in ["aic", "bic", "fpe"] {
        assert_eq!(json["candidates"][0][k], best[k], "{k}");
    }
    // The over-parameterised model must still reproduce the simulated system's |B/A| where the
    // 15 Hz low-pass leaves the data informative (analytic reference: the truth's own response).
    let reference = truth().bode(FS_HZ, 256).unwrap();
    let identified = &json["transmissibility"]["identified"];
    assert_eq!(identified["freq_hz"].as_array().unwrap().len(), 256);
    for (i, f) in reference.freq_hz.iter().enumerate() {
        if (0.5..=10.0).contains(f) {
            let m = identified["magnitude"][i].as_f64().unwrap();
            let rel = (m - reference.magnitude[i]).abs() / reference.magnitude[i];
            assert!(rel < 0.05, "{f} Hz: {m} vs {}", reference.magnitude[i]);
        }
    }
    let physical = &json["transmissibility"]["physical"];
    assert_eq!(physical["model"], "wan-schimmels-4dof");
    // Any seat-driven mass-spring-damper model moves with the seat at 0 Hz.
    assert!((physical["magnitude"][0].as_f64().unwrap() - 1.0).abs() < 1e-9);
    // Never overwritten without --force.
    let e = failure(&armax(&["--dataset", d, "--out", r]));
    assert!(e.contains("exists; pass --force"), "{e}");
}

#[test]
fn seed_003_command_runs_on_the_bundled_set() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("sth62.json");
    ok(&armax(&[
        "--na",
        "8",
        "--nb",
        "8",
        "--nc",
        "3",
        "--nk",
        "2",
        "--workers",
        "1",
        "--out",
        report.to_str().unwrap(),
    ]));
    let json = read_json(&report);
    assert_eq!(json["dataset"], "sth62");
    assert_eq!(json["fs_hz"], 62.5);
    assert_eq!(
        json["estimation_trials"],
        serde_json::json!(["S01/1", "S01/2", "S01/3"])
    );
    assert_eq!(json["best"]["a"].as_array().unwrap().len(), 8);
}

#[test]
fn order_search_is_identical_for_one_and_two_workers() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), &["seat", "head"], 3, 600);
    let d = dir.path().to_str().unwrap();
    let mut reports = Vec::new();
    for workers in ["1", "2"] {
        let out = dir.path().join(format!("search{workers}.json"));
        ok(&armax(&[
            "--dataset",
            d,
            "--orders",
            "na=1..3,nb=1..2,nc=0..1,nk=1..2",
            "--criterion",
            "bic",
            "--workers",
            workers,
            "--out",
            out.to_str().unwrap(),
        ]));
        reports.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(
        reports[0], reports[1],
        "reports differ between 1 and 2 workers"
    );
    let json: Value = serde_json::from_slice(&reports[0]).unwrap();
    let candidates = json["candidates"].as_array().unwrap();
    assert_eq!(candidates.len(), 3 * 2 * 2 * 2);
    let bic: Vec<f64> = candidates
        .iter()
        .map(|c| c["bic"].as_f64().unwrap())
        .collect();
    assert!(bic.windows(2).all(|w| w[0] <= w[1]), "{bic:?}");
    // The simulated system's B and delay win; the low-pass colours the noise, which a third
    // pole may absorb, so na is only bounded below.
    let best = &json["best"];
    assert_eq!([&best["nb"], &best["nk"]], [2, 2]);
    assert!(best["na"].as_u64().unwrap() >= 2, "{best}");
    assert_eq!(candidates[0]["na"], best["na"]);
}

#[test]
fn held_out_names_the_trial_it_scores_on() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), &["seat", "head"], 3, 400);
    let out = dir.path().join("held.json");
    let d = dir.path().to_str().unwrap();
    let stdout = ok(&armax(&[
        "--dataset",
        d,
        "--orders",
        "na=2,nb=1..2,nc=0,nk=2",
        "--criterion",
        "held-out",
        "--held-out",
        "S01/2",
        "--workers",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(
        stdout.contains("scored on held-out trial S01/2"),
        "{stdout}"
    );
    let json = read_json(&out);
    assert_eq!(json["held_out_trial"], "S01/2");
    assert_eq!(
        json["estimation_trials"],
        serde_json::json!(["S01/1", "S01/3"])
    );
    let c = &json["candidates"];
    assert!(c[0]["held_out_loss"].as_f64().unwrap() <= c[1]["held_out_loss"].as_f64().unwrap());
    assert_eq!(c[0]["score"], c[0]["held_out_loss"]);
}

/// A wrong command line exits 2 (usage error), a request the data cannot
/// carry exits 1; both say what is wrong.
#[test]
fn bad_requests_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), &["seat", "head"], 3, 200);
    let d = dir.path().to_str().unwrap();
    const USAGE: i32 = 2;
    const DATA: i32 = 1;
    for (args, expected, code) in [
        (
            vec!["--orders", "na=1..3,nb=1"],
            "nc, nk missing; expected all of na, nb, nc, nk",
            USAGE,
        ),
        (
            vec!["--orders", "na=3..1,nb=1,nc=0,nk=0"],
            "is an empty range",
            USAGE,
        ),
        (
            vec!["--na", "250"],
            "samples but orders [250 8 3 2] need at least 251",
            DATA,
        ),
        (
            vec!["--orders", "na=0,nb=0,nc=0,nk=0..1"],
            "orders [0 0 0 0] have no parameters",
            USAGE,
        ),
        (
            vec!["--criterion", "mdl"],
            "expected aic, bic or held-out",
            USAGE,
        ),
        (
            vec!["--criterion", "held-out", "--held-out", "S09/1"],
            "--held-out S09/1: no such trial",
            DATA,
        ),
    ] {
        let mut all = vec!["--dataset", d, "--workers", "1"];
        all.extend(args);
        let out = armax(&all);
        assert_eq!(
            out.status.code(),
            Some(code),
            "{all:?}: {}",
            text(&out.stderr)
        );
        let e = text(&out.stderr);
        assert!(e.contains(expected), "{all:?}: {e}");
    }
    let nohead = tempfile::tempdir().unwrap();
    write_dataset(nohead.path(), &["seat", "trunk"], 1, 200);
    let e = failure(&armax(&["--dataset", nohead.path().to_str().unwrap()]));
    assert!(e.contains("has no output channel `head`"), "{e}");
    // A manifest whose input is not among its channels.
    let noinput = tempfile::tempdir().unwrap();
    write_dataset(noinput.path(), &["seat", "head"], 1, 200);
    let m = noinput.path().join("manifest.json");
    let text = std::fs::read_to_string(&m).unwrap();
    std::fs::write(
        &m,
        dataset_support::replace_once(&text, "\"input\": \"seat\"", "\"input\": \"floor\""),
    )
    .unwrap();
    let e = failure(&armax(&["--dataset", noinput.path().to_str().unwrap()]));
    assert!(e.contains("floor"), "{e}");
}
