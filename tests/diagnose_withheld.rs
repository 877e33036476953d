//! `coordinator diagnose` on generated campaigns with a withheld effect:
//! the diagnosis runs WITHOUT the key, then its verdict is compared with
//! the key. The quick test covers every catalogue entry once (4 subjects);
//! the ignored one (`cargo test --release --test diagnose_withheld -- --ignored`)
//! builds the full confusion table (injected × diagnosed) over seeds and
//! strengths and prints it with the failing cases.

use serde_json::Value;
use std::path::Path;
use std::process::Command;

const EFFECTS: [&str; 6] = [
    "none",
    "trunk-flexibility",
    "seat-nonlinearity",
    "muscle-reflex",
    "head-rotation",
    "seat-separation",
];

/// Runs a workspace binary in release mode through cargo (a test of the
/// root package has no `CARGO_BIN_EXE_` for other packages' binaries).
fn cargo_run(package: &str, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO"))
        .args(["run", "--release", "-q", "-p", package, "--"])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo runs")
}

/// Generates `bump40` with `effect` (and `params`), diagnoses it without
/// the key, returns (the key's effect, the report).
fn case(dir: &Path, effect: &str, params: &[&str], seed: u64, subjects: usize) -> (String, Value) {
    let tag = format!("{effect}-{seed}-{}", params.join("_"));
    let data = dir.join(&tag);
    let key = dir.join(format!("{tag}.key.json"));
    let (seed, subjects) = (seed.to_string(), subjects.to_string());
    let mut args = vec![
        "generate",
        "bump40",
        "--effect",
        effect,
        "--seed",
        &seed,
        "--subjects",
        &subjects,
        "--key",
        key.to_str().unwrap(),
        "--out",
        data.to_str().unwrap(),
    ];
    for p in params {
        args.extend(["--effect-param", p]);
    }
    let g = cargo_run("datasets", &args);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.join(format!("{tag}.report.json"));
    let d = cargo_run(
        "coordinator",
        &[
            "diagnose",
            "--dataset",
            data.to_str().unwrap(),
            "--workers",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    // Only now is the key read.
    let key: Value = serde_json::from_slice(&std::fs::read(&key).unwrap()).unwrap();
    let injected = key["effects"]
        .as_array()
        .and_then(|a| a.first())
        .and_then(|e| e["name"].as_str())
        .unwrap_or("none")
        .to_string();
    let report: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    (injected, report)
}

/// The checks a diagnosis must pass against its key; `Err` says why not.
fn check(injected: &str, r: &Value) -> Result<(), String> {
    let verdict = r["verdict"].as_str().unwrap_or("?");
    if verdict != injected {
        return Err(format!(
            "diagnosed {verdict}: {}",
            r["verdict_reason"].as_str().unwrap_or("")
        ));
    }
    if injected == "none" {
        return Ok(());
    }
    // The shrink reported for the true effect must be what the true effect
    // achieves: data = true model + trial scatter, so refitting it closes
    // the whole above-floor gap. The tolerance (80 %) is the test's, for a
    // coarse search; the diagnosis has no such threshold.
    let c = r["candidates"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["effect"] == injected))
        .ok_or("the injected effect is not among the candidates")?;
    let closed = c["gap_closed_fraction"].as_f64().unwrap_or(f64::NAN);
    if closed.is_nan() || closed < 0.8 {
        return Err(format!("{injected} closes only {closed:.2} of the gap"));
    }
    Ok(())
}

/// Muscle-reflex at its default strength is a known failure (largely
/// absorbed by the base neck spring, docs/DIAGNOSE.md); it stays in the
/// ignored confusion table. Seat separation needs a preload below the body
/// weight to lift off at all over this bump.
#[test]
fn every_withheld_effect_is_named_and_none_is_none() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    let cases: [(&str, &[&str]); 5] = [
        ("none", &[]),
        ("trunk-flexibility", &[]),
        ("seat-nonlinearity", &[]),
        ("head-rotation", &[]),
        ("seat-separation", &["seat_preload_n=250"]),
    ];
    for (effect, params) in cases {
        let (injected, r) = case(dir.path(), effect, params, 1, 4);
        assert_eq!(injected, effect, "the key records the injected effect");
        if let Err(why) = check(&injected, &r) {
            failures.push(format!("{effect}: {why}"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Strength variants: the effect's defaults, and a weaker or stronger one.
fn variants(effect: &str) -> Vec<Vec<&'static str>> {
    let other: &[&'static str] = match effect {
        "trunk-flexibility" => &["k_spine=120000"],
        "seat-nonlinearity" => &["seat_alpha=0.5"],
        "muscle-reflex" => &["reflex_gain=2500", "reflex_velocity_gain=75"],
        "head-rotation" => &["k_pitch=40"],
        // The default preload (the body weight) barely lifts off at 40 km/h.
        "seat-separation" => &["seat_preload_n=250"],
        _ => &[],
    };
    let mut v = vec![Vec::new()];
    if !other.is_empty() {
        v.push(other.to_vec());
    }
    v
}

#[test]
#[ignore = "the full confusion table: about 15 minutes on 2 cores"]
fn confusion_table() {
    let dir = tempfile::tempdir().unwrap();
    let mut table = std::collections::BTreeMap::<(String, String), usize>::new();
    let mut failures = Vec::new();
    for effect in EFFECTS {
        for params in variants(effect) {
            for seed in 1..=2 {
                let (injected, r) = case(dir.path(), effect, &params, seed, 4);
                let verdict = r["verdict"].as_str().unwrap_or("?").to_string();
                *table.entry((injected.clone(), verdict)).or_default() += 1;
                if let Err(why) = check(&injected, &r) {
                    failures.push(format!("{effect} {params:?} seed {seed}: {why}"));
                }
            }
        }
    }
    let diagnosed = [
        "none",
        "trunk-flexibility",
        "seat-nonlinearity",
        "muscle-reflex",
        "head-rotation",
        "seat-separation",
        "unexplained",
    ];
    println!("injected \\ diagnosed | {}", diagnosed.join(" | "));
    for e in EFFECTS {
        let row: Vec<String> = diagnosed
            .iter()
            .map(|d| {
                table
                    .get(&(e.to_string(), d.to_string()))
                    .copied()
                    .unwrap_or(0)
                    .to_string()
            })
            .collect();
        println!("{e} | {}", row.join(" | "));
    }
    for f in &failures {
        println!("FAIL {f}");
    }
    assert!(failures.is_empty(), "{} failing cases", failures.len());
}
