//! `coordinator diagnose` on generated campaigns with a withheld effect:
//! the diagnosis never reads the key for its verdict (`--reference-key`
//! only adds the truth's refit beside it; one case checks that the report
//! is otherwise the same without the key), then the verdict is compared
//! with the key. The tests build the confusion table (injected ×
//! diagnosed) and print it with the failing cases:
//!
//! - `quick_confusion` (the test command): seed 1, 4 subjects, each
//!   catalogue entry once from the library-model generator, and the
//!   independent occupant physics' `none` and `trunk-flexibility`;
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

/// What the truth achieves: whether the key's effect, refitted from its
/// true values (the report's `reference`), explains the gap as the verdict
/// rule requires of a named effect — significant, and closing at least
/// the report's `tests.name_min_gap_closed` of it. `None` for `none`.
fn detectable(r: &Value) -> Option<bool> {
    let least = r["tests"]["name_min_gap_closed"].as_f64().unwrap_or(0.5);
    r.get("reference").map(|c| {
        c["significant"] == true
            && c["gap_closed_fraction"]
                .as_f64()
                .is_some_and(|f| f >= least)
    })
}

/// The checks a diagnosis must pass against its key; `Err` says why not.
///
/// - `none` injected: the verdict is `none`.
/// - The truth explains the gap (significant, closing at least half of
///   it: what the verdict rule asks of a named effect): the verdict names the
///   injected effect, its coherence signature is not flagged as missing,
///   and the shrink reported for it is what the truth's refit achieves.
/// - The truth does not (too weak an effect for the trial scatter, or one
///   that explains less than half of the gap): no effect can be named
///   honestly, so the verdict must not name another one; `none`,
///   `unexplained` or the injected effect pass.
///
/// The shrink's tolerance: within 0.05 of the gap (issue 13's "within 5
/// points") wherever the truth's refit is significant and closes at least
/// 90 % of the gap (the condition); elsewhere within 0.2, since a
/// gap at or near the floor makes its closed fraction a ratio of noise
/// (e.g. −0.18 against −0.09 on a campaign whose gap is at the floor).
fn check(injected: &str, r: &Value) -> Result<(), String> {
    let verdict = r["verdict"].as_str().unwrap_or("?");
    let why = || {
        format!(
            "diagnosed {verdict}: {}",
            r["verdict_reason"].as_str().unwrap_or("")
        )
    };
    if injected == "none" {
        return if verdict == "none" {
            Ok(())
        } else {
            Err(why())
        };
    }
    match detectable(r) {
        Some(true) if verdict != injected => return Err(why()),
        Some(false) if ![injected, "none", "unexplained"].contains(&verdict) => {
            return Err(format!("{}; the truth itself is not significant", why()))
        }
        None => return Err("the report has no reference".into()),
        _ => {}
    }
    let truth = r["reference"]["gap_closed_fraction"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let c = r["candidates"]
        .as_array()
        .and_then(|a| a.iter().find(|c| c["effect"] == injected))
        .ok_or("the injected effect is not among the candidates")?;
    // The injected effect's own signature must not be flagged as absent
    // when the truth shows (the coherence of a linear effect's residual).
    if detectable(r) == Some(true) {
        let flags = c["signature_flags"].as_array().cloned().unwrap_or_default();
        if let Some(f) = flags
            .iter()
            .find(|f| f.as_str().is_some_and(|f| f.contains("coherent")))
        {
            return Err(format!("{injected} flagged: {f}"));
        }
    }
    let closed = c["gap_closed_fraction"].as_f64().unwrap_or(f64::NAN);
    let tolerance = if detectable(r) == Some(true) && truth >= 0.9 {
        0.05
    } else {
        0.2
    };
    // NaN on both sides: no gap above the floor to close.
    if !((closed - truth).abs() <= tolerance || (closed.is_nan() && truth.is_nan())) {
        return Err(format!(
            "{injected} closes {closed:.2} of the gap, the truth's refit {truth:.2}"
        ));
    }
    Ok(())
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
    println!("case | verdict | closed | truth closed | truth explains");
    for c in cases {
        let (injected, r) = case(dir.path(), c);
        assert_eq!(injected, c.effect, "the key records the injected effect");
        let verdict = r["verdict"].as_str().unwrap_or("?").to_string();
        let closed = r["candidates"]
            .as_array()
            .and_then(|a| a.iter().find(|x| x["effect"] == injected.as_str()))
            .and_then(|x| x["gap_closed_fraction"].as_f64());
        let reference = &r["reference"];
        println!(
            "{} | {verdict} | {} | {} | {}",
            c.tag(),
            closed.map_or("-".into(), |v| format!("{v:.2}")),
            reference["gap_closed_fraction"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.2}")),
            detectable(&r).map_or("-".into(), |b| b.to_string()),
        );
        let physics = format!("{:?}", c.physics).to_lowercase();
        *table
            .entry((format!("{physics} {injected}"), verdict))
            .or_default() += 1;
        if blind == Some(c.tag().as_str()) {
            same_without_key(dir.path(), &c.tag(), &r);
        }
        if let Err(why) = check(&injected, &r) {
            failures.push(format!("{}: {why}", c.tag()));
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
    for f in &failures {
        println!("FAIL {f}");
    }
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
