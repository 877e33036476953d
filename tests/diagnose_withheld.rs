//! `coordinator diagnose` on generated campaigns with a withheld effect:
//! the diagnosis never reads the key for its verdict (`--reference-key`
//! only adds the truth's refit beside it; one case checks that the report
//! is otherwise the same without the key), then the verdict is compared
//! with the key. The tests build the confusion table (injected ×
//! diagnosed) and print it with the failing cases. A case passes only
//! when the verdict names the key's effect (and, for an effect, its shrink
//! matches the truth's refit, which must read 100 % within its interval);
//! what the diagnosis does not yet name is listed in [`KNOWN_MISSES`] and
//! the README, run and printed but never passed.
//!
//! - `quick_confusion` (the test command): seed 1, 4 subjects, each
//!   catalogue entry once from the library-model generator, and the
//!   independent occupant physics' `none` and `trunk-flexibility`;
//! - `two_effects_at_once_are_named_as_the_pair` (the test command);
//! - `full_confusion_table` (ignored; `.ci/run` runs it as its own step:
//!   `cargo test --release --test diagnose_withheld -- --ignored`): seeds
//!   1–3 and the strength variants of the library-model generator, and
//!   seeds 1–3 of every entry from the independent physics.

mod diagnose_support;

use diagnose_support::cargo_run;
use serde_json::Value;
use std::path::Path;

const EFFECTS: [&str; 6] = [
    "none",
    "trunk-flexibility",
    "seat-nonlinearity",
    "muscle-reflex",
    "head-rotation",
    "seat-separation",
];

/// The generators' occupant physics: the library's models, or the
/// generator's own (`datasets generate --physics independent`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Physics {
    Model,
    Independent,
}

/// One generated campaign of the table.
#[derive(Clone, Debug)]
struct Case {
    physics: Physics,
    effect: &'static str,
    params: Vec<&'static str>,
    seed: u64,
    subjects: usize,
}

impl Case {
    /// The set's directory name.
    fn tag(&self) -> String {
        format!(
            "{}{}-{}-{}-{}",
            if self.physics == Physics::Independent {
                "ind-"
            } else {
                ""
            },
            self.effect,
            self.seed,
            self.subjects,
            self.params.join("_")
        )
    }
}

/// Generates `bump40` for case `c`, diagnoses it without reading the key,
/// returns (the key's effect, the report).
fn case(dir: &Path, c: &Case) -> (String, Value) {
    let (effect, params, seed, subjects) = (c.effect, &c.params, c.seed, c.subjects);
    let tag = c.tag();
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
    if c.physics == Physics::Independent {
        args.extend(["--physics", "independent"]);
    }
    let g = cargo_run("datasets", &args);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.join(format!("{tag}.report.json"));
    diagnose(&data, Some(&key), &out);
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

/// Runs `coordinator diagnose` on `data` (with the key's truth refitted
/// beside the verdict when `key` is given), writing the report to `out`.
fn diagnose(data: &Path, key: Option<&Path>, out: &Path) {
    let mut args = vec![
        "diagnose",
        "--dataset",
        data.to_str().unwrap(),
        "--workers",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(k) = key {
        args.extend(["--reference-key", k.to_str().unwrap()]);
    }
    let d = cargo_run("coordinator", &args);
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
}

/// Diagnoses the generated set `tag` again without the key and checks the
/// report is `with_key`'s but for the reference (and the evaluations it
/// cost): the key never reaches the verdict.
fn same_without_key(dir: &Path, tag: &str, with_key: &Value) {
    let out = dir.join(format!("{tag}.nokey.json"));
    diagnose(&dir.join(tag), None, &out);
    let mut blind: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let mut seen = with_key.clone();
    for v in [&mut blind, &mut seen] {
        let o = v.as_object_mut().unwrap();
        o.remove("reference");
        o.remove("evaluations");
    }
    assert_eq!(blind, seen, "the key changed the diagnosis");
}

/// Campaigns the diagnosis does not yet name right, by tag, with the
/// reason (the README's known misses): run and printed, never passed. A
/// listed case that passes fails the table, so the list stays true.
///
/// All are library-model campaigns of 4 subjects whose effect is too weak
/// for the per-subject held-out halves (issue 23's power item: a test that
/// pools the subjects' evidence is not built yet). The full table's
/// figures: `docs/measurements/2026-12-25-shrink-vs-correct-model.md`.
const KNOWN_MISSES: &[(&str, &str)] = &[
    (
        "trunk-flexibility-1-4-k_spine=120000",
        "a stiff spine at 4 subjects: the candidate closes 95 % but its held-out LR 16.0 is under 16.3",
    ),
    (
        "muscle-reflex-1-4-",
        "the default reflex at 4 subjects: no gap shown (head Q 3.26 against 6.71); named at 8 subjects",
    ),
    (
        "muscle-reflex-3-4-",
        "the default reflex at 4 subjects: the candidate closes 103 % but its LR 15.9 is under 16.3; named at 8 subjects",
    ),
    (
        "muscle-reflex-1-4-reflex_gain=2500_reflex_velocity_gain=75",
        "a weaker reflex at 4 subjects: no gap shown",
    ),
    (
        "muscle-reflex-2-4-reflex_gain=2500_reflex_velocity_gain=75",
        "a weaker reflex at 4 subjects: no gap shown",
    ),
    (
        "muscle-reflex-3-4-reflex_gain=2500_reflex_velocity_gain=75",
        "a weaker reflex at 4 subjects: no gap shown",
    ),
    (
        "seat-separation-1-4-",
        "at the default preload (the body weight) the seat barely lifts off at 40 km/h: no gap shown",
    ),
    (
        "seat-separation-2-4-",
        "at the default preload (the body weight) the seat barely lifts off at 40 km/h: no gap shown",
    ),
];

/// The shrink's tolerance against the truth's refit (issue 23's "within 5
/// points").
const SHRINK_TOLERANCE: f64 = 0.05;

/// How far outside its interval the truth's shrink may lie from 1: the
/// correct-model level is itself an estimate (the null's mean), which the
/// bootstrap over subjects does not sample; where the gap is a hundred
/// times the level, the interval is a point wide and the level's own error
/// moves the share by about a point (library head-rotation, seed 2, 4
/// subjects: the truth's refit 1.008 in [1.007, 1.010]).
const LEVEL_ALLOWANCE: f64 = 0.02;

/// `r`'s candidate for `effect` (the verdict's effect, or the reference).
fn candidate<'a>(r: &'a Value, effect: &str) -> Option<&'a Value> {
    r["candidates"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["effect"] == effect))
}

/// The checks a diagnosis must pass against its key; `Err` says why not.
///
/// - `none` injected: the verdict is `none`.
/// - An effect injected: the verdict names it; its coherence signature is
///   not flagged as missing; its shrink (`gap_closed_fraction`, against a
///   correct model's level) is within [`SHRINK_TOLERANCE`] of the truth's
///   refit (the report's `reference`, from the key's true values); and the
///   truth scores as a true model: its interval holds 100 % (within
///   [`LEVEL_ALLOWANCE`]).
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
    let truth = r.get("reference").ok_or("the report has no reference")?;
    let c = candidate(r, injected).ok_or("the injected effect is not among the candidates")?;
    let flags = c["signature_flags"].as_array().cloned().unwrap_or_default();
    if let Some(f) = flags
        .iter()
        .find(|f| f.as_str().is_some_and(|f| f.contains("coherent")))
    {
        return Err(format!("{injected} flagged: {f}"));
    }
    let closed = c["gap_closed_fraction"].as_f64().unwrap_or(f64::NAN);
    let truth_closed = truth["gap_closed_fraction"].as_f64().unwrap_or(f64::NAN);
    let within = (closed - truth_closed).abs() <= SHRINK_TOLERANCE;
    if !within {
        return Err(format!(
            "{injected} closes {closed:.3} of the gap, the truth's refit {truth_closed:.3}"
        ));
    }
    let [lo, hi] = interval(truth);
    if !(lo - LEVEL_ALLOWANCE <= 1.0 && 1.0 <= hi + LEVEL_ALLOWANCE) {
        return Err(format!(
            "the truth's refit closes {truth_closed:.3} (95 % interval {lo:.3}-{hi:.3}): a true model must read 1"
        ));
    }
    Ok(())
}

/// A candidate's `gap_closed_interval` (NaN where missing).
fn interval(c: &Value) -> [f64; 2] {
    let at = |i: usize| c["gap_closed_interval"][i].as_f64().unwrap_or(f64::NAN);
    [at(0), at(1)]
}

/// A candidate's shrink and interval as `0.97 [0.90, 1.04]`, `-` without one.
fn shrink_cell(c: Option<&Value>) -> String {
    c.and_then(|c| {
        let f = c["gap_closed_fraction"].as_f64()?;
        let [lo, hi] = interval(c);
        Some(format!("{f:.2} [{lo:.2}, {hi:.2}]"))
    })
    .unwrap_or_else(|| "-".into())
}

/// Strength variants (effect parameters, subjects): the effect's defaults,
/// and a weaker or stronger one. Muscle reflexes at the default strength
/// are at the edge of what 4 subjects resolve, so they get a case with 8.
fn variants(effect: &str) -> Vec<(Vec<&'static str>, usize)> {
    let mut v = vec![(Vec::new(), 4)];
    match effect {
        "trunk-flexibility" => v.push((vec!["k_spine=120000"], 4)),
        "seat-nonlinearity" => v.push((vec!["seat_alpha=0.5"], 4)),
        "muscle-reflex" => {
            v.push((vec!["reflex_gain=2500", "reflex_velocity_gain=75"], 4));
            v.push((Vec::new(), 8));
        }
        "head-rotation" => v.push((vec!["k_pitch=40"], 4)),
        // The default preload (the body weight) barely lifts off at 40 km/h.
        "seat-separation" => v.push((vec!["seat_preload_n=250"], 4)),
        _ => {}
    }
    v
}

/// Runs the cases, prints each with its shrink against the truth's refit
/// and the confusion table, and fails on any case that breaks [`check`].
/// The key-blind re-run ([`same_without_key`]) is done on `blind`'s tag.
fn table(cases: &[Case], blind: Option<&str>) {
    let dir = tempfile::tempdir().unwrap();
    let mut table = std::collections::BTreeMap::<(String, String), usize>::new();
    let mut failures = Vec::new();
    let mut misses = Vec::new();
    println!("case | verdict | closed [95 % CI] | the truth's refit closes [95 % CI]");
    for c in cases {
        let (injected, r) = case(dir.path(), c);
        assert_eq!(injected, c.effect, "the key records the injected effect");
        let verdict = r["verdict"].as_str().unwrap_or("?").to_string();
        println!(
            "{} | {verdict} | {} | {}",
            c.tag(),
            shrink_cell(candidate(&r, &injected)),
            shrink_cell(r.get("reference")),
        );
        let physics = format!("{:?}", c.physics).to_lowercase();
        *table
            .entry((format!("{physics} {injected}"), verdict))
            .or_default() += 1;
        if blind == Some(c.tag().as_str()) {
            same_without_key(dir.path(), &c.tag(), &r);
        }
        let known = KNOWN_MISSES.iter().find(|(t, _)| *t == c.tag());
        match (check(&injected, &r), known) {
            (Ok(()), Some(_)) => failures.push(format!(
                "{}: a known miss now passes; take it off KNOWN_MISSES and the README",
                c.tag()
            )),
            (Err(why), Some((_, reason))) => misses.push(format!("{}: {why} ({reason})", c.tag())),
            (Err(why), None) => failures.push(format!("{}: {why}", c.tag())),
            (Ok(()), None) => {}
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
    let rows: std::collections::BTreeSet<&String> = table.keys().map(|(i, _)| i).collect();
    for e in rows {
        let row: Vec<String> = diagnosed
            .iter()
            .map(|d| {
                table
                    .get(&(e.clone(), d.to_string()))
                    .copied()
                    .unwrap_or(0)
                    .to_string()
            })
            .collect();
        println!("{e} | {}", row.join(" | "));
    }
    for m in &misses {
        println!("KNOWN MISS {m}");
    }
    for f in &failures {
        println!("FAIL {f}");
    }
    println!(
        "passed {} of {} cases ({} known misses)",
        cases.len() - failures.len() - misses.len(),
        cases.len(),
        misses.len()
    );
    assert!(failures.is_empty(), "{} failing cases", failures.len());
}

fn model_case(effect: &'static str, params: Vec<&'static str>, seed: u64, subjects: usize) -> Case {
    Case {
        physics: Physics::Model,
        effect,
        params,
        seed,
        subjects,
    }
}

/// Subjects of the independent physics' cases: muscle reflexes at the
/// default strength are at the edge of what 4 subjects resolve (the
/// truth's own refit is not significant on seeds 1 and 3), so 8, as for
/// the library-model generator's.
fn independent_subjects(effect: &str) -> usize {
    if effect == "muscle-reflex" {
        8
    } else {
        4
    }
}

fn independent_case(effect: &'static str, seed: u64, subjects: usize) -> Case {
    Case {
        physics: Physics::Independent,
        effect,
        params: Vec::new(),
        seed,
        subjects,
    }
}

/// The quick table of the test command: seed 1, 4 subjects, each
/// catalogue entry once from the library-model generator (seat-separation
/// with `seat_preload_n=250`: at the default preload it barely lifts off),
/// and the independent physics' `none` and `trunk-flexibility`; the
/// key-blind re-run on head-rotation.
#[test]
fn quick_confusion() {
    let mut cases: Vec<Case> = EFFECTS
        .iter()
        .map(|&e| {
            let params = if e == "seat-separation" {
                vec!["seat_preload_n=250"]
            } else {
                Vec::new()
            };
            model_case(e, params, 1, 4)
        })
        .collect();
    cases.push(independent_case("none", 1, 4));
    cases.push(independent_case("trunk-flexibility", 1, 4));
    table(&cases, Some("head-rotation-1-4-"));
}

/// Regression (issue 13): library-model seat-separation, seed 3, 4
/// subjects. At the default preload no channel's `Q` passes its critical
/// value while the seat-separation candidate's held-out LR test is
/// significant: the verdict was `none` (the gap test asked alone), it must
/// name the effect (a significant candidate shows the gap). With
/// `seat_preload_n=250` the candidate closed 0.92 where the truth's refit
/// closes 1.00 (one RK4 polish pass); it must come within 0.05.
#[test]
fn seat_separation_seed_3_named_by_its_lr_test_and_at_the_truths_shrink() {
    let cases = vec![
        model_case("seat-separation", Vec::new(), 3, 4),
        model_case("seat-separation", vec!["seat_preload_n=250"], 3, 4),
    ];
    table(&cases, None);
}

/// Two effects at once (library-model trunk flexibility with seat foam,
/// seed 1, 8 subjects): no single effect leaves the channels within their
/// null, so the best pair is fitted; it must be the verdict, needing both
/// effects (its LR over the first alone significant). At 8 subjects the
/// pair's LR over seat-nonlinearity alone was 49.1 against 16.3 (at 4
/// subjects 15.9: too few to show the second effect).
#[test]
fn two_effects_at_once_are_named_as_the_pair() {
    let dir = tempfile::tempdir().unwrap();
    let (data, key) = (dir.path().join("pair"), dir.path().join("pair.key.json"));
    let g = cargo_run(
        "datasets",
        &[
            "generate",
            "bump40",
            "--effect",
            "trunk-flexibility",
            "--effect",
            "seat-nonlinearity",
            "--seed",
            "1",
            "--subjects",
            "8",
            "--key",
            key.to_str().unwrap(),
            "--out",
            data.to_str().unwrap(),
        ],
    );
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.path().join("pair.json");
    diagnose(&data, None, &out);
    let r: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let verdict = r["verdict"].as_str().unwrap_or("?");
    assert!(
        [
            "trunk-flexibility+seat-nonlinearity",
            "seat-nonlinearity+trunk-flexibility"
        ]
        .contains(&verdict),
        "diagnosed {verdict}: {}",
        r["verdict_reason"]
    );
    assert_eq!(r["pair"]["effect"].as_str(), Some(verdict));
    assert_eq!(r["pair_test"]["significant"], true, "{}", r["pair_test"]);
}

/// The full table: over seeds 1–3, every strength variant of the
/// library-model generator, and every catalogue entry at its default
/// strength from the independent physics (4 subjects, muscle-reflex 8:
/// [`independent_subjects`]).
#[test]
#[ignore = "long (54 campaigns: 49 min on a loaded machine, 41 CPU min); `.ci/run` runs it as a step of its own"]
fn full_confusion_table() {
    let mut cases = Vec::new();
    for effect in EFFECTS {
        for (params, subjects) in variants(effect) {
            for seed in 1..=3 {
                cases.push(model_case(effect, params.clone(), seed, subjects));
            }
        }
    }
    for effect in EFFECTS {
        for seed in 1..=3 {
            cases.push(independent_case(effect, seed, independent_subjects(effect)));
        }
    }
    table(&cases, Some("head-rotation-1-4-"));
}
