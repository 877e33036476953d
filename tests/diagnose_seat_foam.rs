//! Regression guard for issue #13's miss: on the independent generator's
//! `seat-nonlinearity` campaigns (foam hardening in the total compression,
//! so asymmetric about the static load) the diagnosis named `muscle-reflex`
//! while the seat candidate, hardening symmetrically about the dynamic
//! equilibrium, closed nothing. A quick campaign (6 subjects, the two
//! candidates that competed) must now have the seat candidate close the
//! larger part of the gap, and more than the reflex.

mod diagnose_support;

use diagnose_support::{cargo_run, generate_independent};
use serde_json::Value;

fn closed(report: &Value, effect: &str) -> f64 {
    report["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["effect"] == effect)
        .and_then(|c| c["gap_closed_fraction"].as_f64())
        .unwrap_or_else(|| panic!("no candidate {effect}"))
}

#[test]
#[ignore = "heavy (2-4 min on 2 cores): its own .ci/run step, `-- --ignored`"]
fn preloaded_seat_foam_is_not_taken_for_a_muscle_reflex() {
    let dir = std::env::temp_dir().join(format!("biodyn-seat-foam-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (data, key, out) = (
        dir.join("foam"),
        dir.join("foam.key.json"),
        dir.join("foam.report.json"),
    );
    generate_independent(&data, &key, Some("seat-nonlinearity"), 3, 6);
    let d = cargo_run(
        "coordinator",
        &[
            "diagnose",
            "--dataset",
            data.to_str().unwrap(),
            "--candidates",
            "seat-nonlinearity,muscle-reflex",
            "--null-splits",
            "100",
            "--workers",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    let report: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let (seat, reflex) = (
        closed(&report, "seat-nonlinearity"),
        closed(&report, "muscle-reflex"),
    );
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        seat > 0.5 && seat > reflex,
        "seat-nonlinearity closes {seat:.3} of the gap, muscle-reflex {reflex:.3} (verdict {})",
        report["verdict"]
    );
}
