//! The `wbv-dataset/1` on-disk format (`shared/DATASET_FORMAT.md`): a
//! directory with `manifest.json` and one CSV file per trial.
//!
//! [`read`] accepts exactly that format and reports anything else as a
//! [`DatasetError`] naming the file, the line and what was expected; [`write()`]
//! produces it byte-deterministically (a loaded dataset's description is
//! [`crate::summary`], which uses the preprocessing's onset and clipping
//! detection).

mod error;
mod manifest;
mod read;
mod spill;
mod write;

pub use error::DatasetError;
pub use manifest::{
    Excitation, Manifest, Subject, TrialEntry, EXCITATION_KINDS, FORMAT, TIME_COLUMN, UNITS,
};
pub use read::{read, read_manifest, read_trial_at};
pub use spill::{Spill, SpillWriter};
pub use write::{write, WriteOptions};

/// The manifest's file name inside a dataset directory.
pub const MANIFEST_FILE: &str = "manifest.json";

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

impl Trial {
    /// Number of samples (of the first channel; [`read`] and [`write()`]
    /// guarantee all channels are equally long).
    pub fn len(&self) -> usize {
        self.channels.first().map_or(0, Vec::len)
    }

    /// True when the trial holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A whole dataset in memory: the manifest and its trials in manifest order.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The parsed `manifest.json`.
    pub manifest: Manifest,
    /// Trials in the order of `manifest.trials`.
    pub trials: Vec<Trial>,
}
