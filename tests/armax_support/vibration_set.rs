//! The random-vibration set of tests/armax_continuous.rs (issue 12.6) as a dataset: three
//! subjects' single 60 s rides at 62.5 Hz, `excitation.kind` `other`, no event, the head the
//! known ARMAX system's response to a road-like seat input plus noise. One generator for the
//! test and for `examples/armax_vibration_set.rs` (the dataset `scripts/speed-bench.sh` times
//! `coordinator armax` on).

use crate::dataset_support::manifest;
use crate::vibration::{road_like, truth, FS_HZ};
use biodyn::dataset::{write, Dataset, DatasetError, Excitation, Trial, WriteOptions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// Length of each ride, s.
pub const SECONDS: f64 = 60.0;

/// Writes the set to `dir` (refused where its files exist, as [`write`]).
pub fn write_dataset(dir: &Path) -> Result<(), DatasetError> {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let len = (SECONDS * FS_HZ) as usize;
    let mut m = manifest(&["seat", "head"], FS_HZ, 3, 1);
    m.excitation = Excitation {
        kind: "other".to_string(),
        fields: serde_json::json!({"description": "random vertical vibration, road-like spectrum"})
            .as_object()
            .unwrap()
            .clone(),
    };
    let model = truth();
    let trials = m
        .trials
        .iter()
        .map(|e| {
            let u = road_like(&mut rng, len);
            let noise: Vec<f64> = (0..len).map(|_| 0.05 * normal.sample(&mut rng)).collect();
            let y = model.simulate_with_noise(&u, &noise).unwrap();
            Trial {
                subject: e.subject.clone(),
                trial: e.trial,
                t0_s: 0.0,
                channels: vec![u, y],
            }
        })
        .collect();
    write(
        dir,
        &Dataset {
            manifest: m,
            trials,
        },
        &WriteOptions::default(),
    )
}
