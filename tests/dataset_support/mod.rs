//! Datasets for the dataset tests, the CLI test and the dataset bench: a
//! hand-written valid dataset (text, so the reader is tested independently
//! of the writer) and seeded synthetic ones.

// Each test crate that includes this module uses only part of it.
#![allow(dead_code)]

use biodyn::dataset::{Dataset, Excitation, Manifest, Subject, Trial, TrialEntry, FORMAT};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// A valid manifest; tests rely on its line numbers (1-based, as below).
pub const MANIFEST: &str = r#"{
  "format": "wbv-dataset/1",
  "name": "bump40",
  "description": "two trials for the reader tests",
  "sample_rate_hz": 1000.0,
  "units": "m/s^2",
  "input": "seat",
  "channels": ["seat", "trunk", "head"],
  "excitation": { "kind": "speed-bump", "speed_kmh": 40.0 },
  "filtered": null,
  "lab": "kept",
  "subjects": [
    { "id": "S01", "mass_kg": 76.0, "height_cm": 179.0, "age_years": 25,
      "segments_kg": { "head": 6.16, "trunk": 45.4 } },
    { "id": "S02", "mass_kg": 62.5 }
  ],
  "trials": [
    { "subject": "S01", "trial": 1, "file": "S01_T01.csv" },
    { "subject": "S02", "trial": 1, "file": "S02_T01.csv" }
  ]
}
"#;

/// A valid trial file of [`MANIFEST`] (5 samples at 1 kHz, lines 2..=6).
pub const CSV: &str = "time_s,seat,trunk,head
0.000,0.0123,-0.0040,0.0101
0.001,0.0131,-0.0038,0.0099
0.002,0.0140,-0.0031,0.0094
0.003,0.0152,-0.0020,0.0090
0.004,0.0161,-0.0007,0.0085
";

/// Writes [`MANIFEST`] and two copies of [`CSV`] (the second starting at
/// 2.5 s) into `dir`.
pub fn write_text_dataset(dir: &Path) {
    std::fs::write(dir.join("manifest.json"), MANIFEST).unwrap();
    std::fs::write(dir.join("S01_T01.csv"), CSV).unwrap();
    let shifted = CSV.replace("\n0.00", "\n2.50");
    std::fs::write(dir.join("S02_T01.csv"), shifted).unwrap();
}

/// `text` with its only occurrence of `from` replaced by `to` (panics when
/// `from` is not there exactly once, so a test cannot silently test nothing).
pub fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "{from:?} must occur once");
    text.replacen(from, to, 1)
}

/// A manifest for `channels` at `fs` with `subjects` subjects of
/// `trials_per_subject` trials each.
pub fn manifest(channels: &[&str], fs: f64, subjects: usize, trials_per_subject: u32) -> Manifest {
    let ids: Vec<String> = (1..=subjects).map(|s| format!("S{s:02}")).collect();
    Manifest {
        format: FORMAT.to_string(),
        name: "synthetic".to_string(),
        description: Some("seeded synthetic trials".to_string()),
        sample_rate_hz: fs,
        units: "m/s^2".to_string(),
        input: channels[0].to_string(),
        channels: channels.iter().map(|c| c.to_string()).collect(),
        excitation: Excitation {
            kind: "speed-bump".to_string(),
            fields: serde_json::json!({"speed_kmh": 40.0, "bump_height_m": 0.05})
                .as_object()
                .unwrap()
                .clone(),
        },
        filtered: None,
        subjects: ids
            .iter()
            .enumerate()
            .map(|(i, id)| Subject {
                id: id.clone(),
                mass_kg: 60.0 + 2.5 * i as f64,
                height_cm: Some(170.0 + i as f64),
                age_years: None,
                segments_kg: None,
            })
            .collect(),
        trials: ids
            .iter()
            .flat_map(|id| {
                (1..=trials_per_subject).map(move |t| TrialEntry {
                    subject: id.clone(),
                    trial: t,
                    file: format!("{id}_T{t:02}.csv"),
                    road: None,
                })
            })
            .collect(),
        extra: serde_json::Map::new(),
    }
}

/// A seeded synthetic dataset: decaying 4 Hz oscillations of 1–3 m/s² per
/// channel after a trigger, plus Gaussian-ish noise, at full f64 precision.
pub fn synthetic(
    channels: &[&str],
    fs: f64,
    subjects: usize,
    trials_per_subject: u32,
    samples: usize,
    seed: u64,
) -> Dataset {
    let manifest = manifest(channels, fs, subjects, trials_per_subject);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let trials = manifest
        .trials
        .iter()
        .map(|e| {
            let onset = rng.random_range(0.2..0.4) * samples as f64;
            let t0_s = rng.random_range(-1.0..1.0);
            let channels = (0..channels.len())
                .map(|c| {
                    let amp = 1.0 + c as f64;
                    (0..samples)
                        .map(|n| {
                            let k = n as f64 - onset;
                            let response = if k < 0.0 {
                                0.0
                            } else {
                                let t = k / fs;
                                amp * (-2.0 * t).exp()
                                    * (2.0 * std::f64::consts::PI * 4.0 * t).sin()
                            };
                            let noise: f64 = (0..4).map(|_| rng.random_range(-0.01..0.01)).sum();
                            response + noise
                        })
                        .collect()
                })
                .collect();
            Trial {
                subject: e.subject.clone(),
                trial: e.trial,
                t0_s,
                channels,
            }
        })
        .collect();
    Dataset { manifest, trials }
}
