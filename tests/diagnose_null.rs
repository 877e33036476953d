//! The gap test's calibration: on campaigns with no withheld effect, made
//! by the independent occupant physics (`datasets generate bump40
//! --physics independent`: trial-to-trial and subject scatter, preloaded
//! foam, sensor mounting), the diagnosis must say `none` as often as its
//! family-wise α = 0.01 promises.
//!
//! Long (one diagnosis per seed): `cargo test --release --test
//! diagnose_null -- --ignored --nocapture`, a step of its own in `.ci/run`.
//! `BIODYN_FALSE_ALARM_SEEDS` (default 20) and `BIODYN_FALSE_ALARM_SUBJECTS`
//! (default 15) size it.

mod diagnose_support;

use diagnose_support::{cargo_run, generate_independent};
use serde_json::Value;
use std::path::Path;

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}={v}: not a count"))
        })
        .unwrap_or(default)
}

/// Generates the independent `none` campaign of `seed` and diagnoses it
/// with every candidate: a significant candidate shows a gap as the gap
/// test does (`verdict.rs`), so both families are part of the false alarm.
fn diagnose_none(dir: &Path, seed: usize, subjects: usize) -> Value {
    let data = dir.join(format!("none-{seed}"));
    let key = dir.join(format!("none-{seed}.key.json"));
    let out = dir.join(format!("none-{seed}.json"));
    generate_independent(&data, &key, None, seed as u64, subjects);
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
    serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap()
}

/// Probability with which a test of the promised level passes the
/// false-alarm check: 0.98, so that 20 campaigns at α = 0.01 allow one
/// false alarm (0.999 allowed three, a rate of 0.15 that would pass a test
/// fifteen times too liberal).
const PASS_PROBABILITY: f64 = 0.98;

/// Largest number of false alarms among `n` campaigns that a test of
/// level `alpha` passes with probability at least [`PASS_PROBABILITY`]
/// (binomial upper tail).
fn allowed_false_alarms(n: usize, alpha: f64) -> usize {
    let (mut cdf, mut pmf) = (0.0, (1.0 - alpha).powi(n as i32));
    for k in 0..=n {
        cdf += pmf;
        if cdf >= PASS_PROBABILITY {
            return k;
        }
        pmf *= (n - k) as f64 / (k + 1) as f64 * alpha / (1.0 - alpha);
    }
    n
}

#[test]
fn binomial_allowance_matches_a_hand_count() {
    // n = 20, α = 0.01: P(X ≤ 0) = 0.8179, P(X ≤ 1) = 0.9831.
    assert_eq!(allowed_false_alarms(20, 0.01), 1);
    // n = 60: P(X ≤ 1) = 0.8788, P(X ≤ 2) = 0.9776, P(X ≤ 3) = 0.9969.
    assert_eq!(allowed_false_alarms(60, 0.01), 3);
    assert_eq!(allowed_false_alarms(20, 0.0), 0);
}

#[test]
#[ignore = "long (every candidate: about 64 CPU s per 15-subject diagnosis, some 12 min on 2 idle cores, estimated): its own .ci/run step, `-- --ignored`"]
fn false_alarm_rate_on_independent_none_campaigns() {
    let seeds = env_usize("BIODYN_FALSE_ALARM_SEEDS", 20);
    let subjects = env_usize("BIODYN_FALSE_ALARM_SUBJECTS", 15);
    let dir = tempfile::tempdir().unwrap();
    let mut alarms = Vec::new();
    let mut alpha = f64::NAN;
    println!("seed | verdict | per channel Q / critical | best-ranked candidate");
    for seed in 1..=seeds {
        let r = diagnose_none(dir.path(), seed, subjects);
        alpha = r["tests"]["alpha"].as_f64().unwrap();
        let verdict = r["verdict"].as_str().unwrap_or("?").to_string();
        let q: Vec<String> = r["gap"]["channels"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(n, g)| {
                format!(
                    "{n} {:.2} / {:.2}",
                    g["q"].as_f64().unwrap_or(f64::NAN),
                    g["q_critical"].as_f64().unwrap_or(f64::NAN)
                )
            })
            .collect();
        let best_lr = r["candidates"]
            .as_array()
            .and_then(|c| c.first())
            .map_or("-".into(), |c| {
                format!(
                    "{} LR {:.1} / {:.1}",
                    c["effect"].as_str().unwrap_or("?"),
                    c["lr_statistic"].as_f64().unwrap_or(f64::NAN),
                    c["lr_critical"].as_f64().unwrap_or(f64::NAN)
                )
            });
        println!("{seed} | {verdict} | {} | best {best_lr}", q.join(", "));
        if verdict != "none" {
            alarms.push(seed);
        }
    }
    let allowed = allowed_false_alarms(seeds, alpha);
    println!(
        "false alarms: {} of {seeds} ({subjects} subjects each; seeds {alarms:?}); alpha = {alpha}, at most {allowed} expected with probability {PASS_PROBABILITY}",
        alarms.len()
    );
    assert!(
        alarms.len() <= allowed,
        "{} false alarms in {seeds} none campaigns (seeds {alarms:?}); a test of level {alpha} allows {allowed}",
        alarms.len()
    );
}
