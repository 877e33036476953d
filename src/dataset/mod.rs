//! The `wbv-dataset/1` on-disk format (`shared/DATASET_FORMAT.md`): a
//! directory with `manifest.json` and one CSV file per trial.

mod manifest;

pub use manifest::{Excitation, Manifest, Subject, TrialEntry, FORMAT};

/// One trial's samples, channel-major: `channels[c][n]` is sample `n` of
/// manifest channel `c`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    /// Subject id, as in the manifest.
    pub subject: String,
    /// Trial number within the subject.
    pub trial: u32,
    /// Time of the first sample, seconds.
    pub t0_s: f64,
    /// Samples per manifest channel, in manifest order.
    pub channels: Vec<Vec<f64>>,
}

/// A whole dataset in memory: the manifest and its trials in manifest order.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The parsed `manifest.json`.
    pub manifest: Manifest,
    /// Trials in the order of `manifest.trials`.
    pub trials: Vec<Trial>,
}
