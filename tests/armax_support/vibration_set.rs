//! The random-vibration set of tests/armax_continuous.rs (issue 12.6) as a dataset: three
//! subjects' single 60 s rides at 62.5 Hz, `excitation.kind` `other`, no event, the head the
//! known ARMAX system's response to a road-like seat input plus noise. One generator for the
//! test (for its `[4 3 2 2]` set too) and for `examples/armax_vibration_set.rs` (the dataset
//! `scripts/speed-bench.sh` times `coordinator armax` on).

use crate::dataset_support::manifest;
use crate::simulated_set::simulated_set;
use crate::vibration::{road_like, truth, FS_HZ};
use biodyn::armax::ArmaxModel;
use biodyn::dataset::{write, DatasetError, Excitation, WriteOptions};
use std::path::Path;

/// Length of each ride, s.
pub const SECONDS: f64 = 60.0;

/// Writes the set of the `[2 2 1 2]` truth to `dir` (refused where its files exist, as [`write`]).
pub fn write_dataset(dir: &Path) -> Result<(), DatasetError> {
    write_dataset_of(dir, &truth(), 12)
}

/// Writes the set of `model` to `dir`: three subjects' single rides of [`SECONDS`], the
/// road-like seat input, innovations of std 0.05, all from one ChaCha RNG seeded with `seed`.
pub fn write_dataset_of(dir: &Path, model: &ArmaxModel, seed: u64) -> Result<(), DatasetError> {
    let len = (SECONDS * FS_HZ) as usize;
    let mut m = manifest(&["seat", "head"], FS_HZ, 3, 1);
    m.excitation = Excitation {
        kind: "other".to_string(),
        fields: serde_json::json!({"description": "random vertical vibration, road-like spectrum"})
            .as_object()
            .unwrap()
            .clone(),
    };
    let ds = simulated_set(m, model, seed, 0.05, |rng| road_like(rng, len));
    write(dir, &ds, &WriteOptions::default())
}
