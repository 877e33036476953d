//! `coordinator armax` on a random-vibration set without events (issue 12.6): three 60 s trials
//! at 62.5 Hz from a known ARMAX system driven by a road-like random seat input, each trial a
//! separate experiment kept whole. The BIC order search over `na=1..6,nb=1..5,nc=0..3,nk=0..3`
//! (480 candidates, the speed case) must return the true orders and coefficients within
//! two standard errors.

mod dataset_support;
mod ipc_support;
#[path = "armax_support/simulated_set.rs"]
mod simulated_set;
#[path = "armax_support/vibration.rs"]
mod vibration;
#[path = "armax_support/vibration_set.rs"]
mod vibration_set;

use serde_json::Value;
use std::process::Command;
use vibration::truth;
use vibration_set::write_dataset;

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn bic_search_on_random_vibration_recovers_the_true_orders_and_coefficients() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path()).unwrap();
    let report = dir.path().join("search.json");
    let bin = ipc_support::build_binaries().join("coordinator");
    let started = std::time::Instant::now();
    let out = Command::new(bin)
        .args(["armax", "--dataset"])
        .arg(dir.path())
        .args([
            "--orders",
            "na=1..6,nb=1..5,nc=0..3,nk=0..3",
            "--criterion",
            "bic",
            "--lowpass-hz",
            "none",
            "--workers",
            "2",
            "--out",
        ])
        .arg(&report)
        .output()
        .unwrap();
    let took = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    println!("480 candidates, 3 x 60 s at 62.5 Hz, --workers 2: {took:.2} s wall (this test's machine load)");
    let json: Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    // No event, no alignment: every trial kept whole (no filter, so no edge cut).
    assert_eq!(json["preprocessing_mode"]["mode"], "continuous", "{json:#}");
    for t in json["trials"].as_array().unwrap() {
        assert_eq!(t["samples"], 3750, "{t}");
    }
    assert_eq!(json["candidates"].as_array().unwrap().len(), 480);
    let best = &json["best"];
    let truth = truth();
    assert_eq!(
        [&best["na"], &best["nb"], &best["nc"], &best["nk"]],
        [2, 2, 1, 2],
        "BIC picked {best:#}"
    );
    for (key, want) in [("a", &truth.a), ("b", &truth.b), ("c", &truth.c)] {
        let est = numbers(&best[key]);
        let se = numbers(&best[format!("{key}_std_errors")]);
        for ((e, s), t) in est.iter().zip(&se).zip(want) {
            let z = (e - t) / s;
            println!("{key}: {e:.5} ± {s:.5} (true {t:.5}), z = {z:+.2}");
            assert!(z.abs() < 2.0, "{key}: {e} is {z:.2} SE from {t}");
            // A standard error that covers everything would make the check empty.
            assert!(*s < 0.05 * t.abs().max(0.1), "{key}: SE {s} of {e}");
        }
    }
}
