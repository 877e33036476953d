//! `coordinator armax` on random-vibration sets without events (issue 12.6): three 60 s trials
//! at 62.5 Hz from a known ARMAX system driven by a road-like random seat input, each trial a
//! separate experiment kept whole. The BIC order search over `na=1..6,nb=1..5,nc=0..3,nk=0..3`
//! (480 candidates, the speed case) must return the true orders and coefficients within
//! two standard errors.
//!
//! The noise model stays true: on a set made by a known ARMAX `[4 3 2 2]` the default
//! `--lowpass-hz auto` keeps the records raw, and the same search finds the true orders with
//! white residuals and no warning; forcing the 15 Hz low-pass colours the innovations, and the
//! report says so and names the fix.

mod dataset_support;
mod ipc_support;
#[path = "armax_support/simulated_set.rs"]
mod simulated_set;
#[path = "armax_support/vibration.rs"]
mod vibration;
#[path = "armax_support/vibration_set.rs"]
mod vibration_set;

use serde_json::Value;
use std::path::Path;
use std::process::Command;
use vibration::{truth, truth_4322};
use vibration_set::{write_dataset, write_dataset_of};

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The 480-candidate BIC search on the set in `dir`/set with `--workers 2` and `extra`
/// arguments, its report written to `dir`/`name`: stdout and the JSON report.
fn search(dir: &Path, extra: &[&str], name: &str) -> (String, Value) {
    let report = dir.join(name);
    let bin = ipc_support::build_binaries().join("coordinator");
    let started = std::time::Instant::now();
    let out = Command::new(bin)
        .args(["armax", "--dataset"])
        .arg(dir.join("set"))
        .args([
            "--orders",
            "na=1..6,nb=1..5,nc=0..3,nk=0..3",
            "--criterion",
            "bic",
            "--workers",
            "2",
        ])
        .args(extra)
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    let took = started.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}{stderr}");
    println!("480 candidates, 3 x 60 s at 62.5 Hz, {extra:?}, --workers 2: {took:.2} s wall (this test's machine load)");
    let json = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    (stdout, json)
}

fn orders(best: &Value) -> [u64; 4] {
    ["na", "nb", "nc", "nk"].map(|k| best[k].as_u64().unwrap())
}

/// Prints every coefficient of `best` against `truth`'s with its z-score and checks that it lies
/// within `max_z` standard errors and that no standard error exceeds `se_share` of the true
/// value (at least 0.1): one that covers everything would make the check empty.
fn check_coefficients(best: &Value, truth: &biodyn::armax::ArmaxModel, max_z: f64, se_share: f64) {
    for (key, want) in [("a", &truth.a), ("b", &truth.b), ("c", &truth.c)] {
        let est = numbers(&best[key]);
        let se = numbers(&best[format!("{key}_std_errors")]);
        assert_eq!(est.len(), want.len(), "{key}");
        for ((e, s), t) in est.iter().zip(&se).zip(want) {
            let z = (e - t) / s;
            println!("{key}: {e:.5} ± {s:.5} (true {t:.5}), z = {z:+.2}");
            assert!(z.abs() < max_z, "{key}: {e} is {z:.2} SE from {t}");
            assert!(*s < se_share * t.abs().max(0.1), "{key}: SE {s} of {e}");
        }
    }
}

#[test]
fn bic_search_on_random_vibration_recovers_the_true_orders_and_coefficients() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(&dir.path().join("set")).unwrap();
    let (_, json) = search(dir.path(), &["--lowpass-hz", "none"], "search.json");
    // No event, no alignment: every trial kept whole (no filter, so no edge cut).
    assert_eq!(json["preprocessing_mode"]["mode"], "continuous", "{json:#}");
    for t in json["trials"].as_array().unwrap() {
        assert_eq!(t["samples"], 3750, "{t}");
    }
    assert_eq!(json["candidates"].as_array().unwrap().len(), 480);
    let best = &json["best"];
    assert_eq!(orders(best), [2, 2, 1, 2], "BIC picked {best:#}");
    check_coefficients(best, &truth(), 2.0, 0.05);
}

#[test]
fn continuous_records_stay_raw_and_the_true_orders_pass_every_check() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth_4322();
    write_dataset_of(&dir.path().join("set"), &truth, 22).unwrap();

    let (stdout, json) = search(dir.path(), &[], "auto.json");
    assert_eq!(json["preprocessing_mode"]["mode"], "continuous", "{json:#}");
    assert_eq!(
        json["lowpass"]["cutoff_hz"],
        Value::Null,
        "{:#}",
        json["lowpass"]
    );
    assert_eq!(json["lowpass"]["chosen"], "auto");
    assert!(
        stdout.contains("low-pass none (auto: stationary continuous set"),
        "{stdout}"
    );
    for t in json["trials"].as_array().unwrap() {
        assert_eq!(t["samples"], 3750, "{t}");
    }
    let best = &json["best"];
    assert_eq!(orders(best), [4, 3, 2, 2], "BIC picked {best:#}");
    check_coefficients(best, &truth, 3.0, 0.1);
    let root = best["c_max_root_modulus"].as_f64().unwrap();
    assert!((root - 0.7).abs() < 0.05, "largest C root {root}");
    println!(
        "residual exceedances: autocorrelation {}, cross-correlation {}",
        best["residual_autocorrelation_exceedances"],
        best["residual_cross_correlation_exceedances"]
    );
    assert_eq!(
        json["warnings"],
        Value::Array(vec![]),
        "{:#}",
        json["warnings"]
    );
    assert!(!stdout.contains("warning:"), "{stdout}");
    assert!(stdout.contains("checks: C invertible"), "{stdout}");

    // The 15 Hz low-pass of transient sets, forced on these records, colours the innovations.
    let (stdout, json) = search(dir.path(), &["--lowpass-hz", "15"], "lowpass15.json");
    assert_eq!(json["lowpass"]["cutoff_hz"], 15.0, "{:#}", json["lowpass"]);
    assert_eq!(json["lowpass"]["chosen"], "given");
    let best = &json["best"];
    println!(
        "--lowpass-hz 15: BIC picked {:?}, C = {}, largest C root {}, warnings {:#}",
        orders(best),
        best["c"],
        best["c_max_root_modulus"],
        json["warnings"]
    );
    let warnings = json["warnings"].as_array().unwrap();
    assert!(!warnings.is_empty(), "{json:#}");
    for w in warnings {
        let m = w["message"].as_str().unwrap();
        assert!(
            m.contains("pre-filtering colours the innovations: rerun with `--lowpass-hz none`"),
            "{m}"
        );
        assert!(stdout.contains(&format!("warning: {m}")), "{stdout}");
    }
}
