//! Errors of preprocessing; every per-trial error names the trial.

use crate::dsp::DspError;
use thiserror::Error;

/// Why a dataset could not be preprocessed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PreprocessError {
    /// The dataset has no trials.
    #[error("dataset has no trials")]
    NoTrials,
    /// The manifest's `input` is not one of its `channels`.
    #[error("input channel {input:?} is not among the channels {channels:?}")]
    UnknownInput {
        /// The manifest's `input`.
        input: String,
        /// The manifest's `channels`.
        channels: Vec<String>,
    },
    /// A trial has a different number of channels than the manifest.
    #[error("subject {subject} trial {trial}: {found} channels, manifest lists {expected}")]
    ChannelCount {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// Manifest channels.
        expected: usize,
        /// Channels in the trial.
        found: usize,
    },
    /// A trial's channels differ in length.
    #[error("subject {subject} trial {trial}: channel {channel:?} has {found} samples, the input has {expected}")]
    RaggedChannels {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// Offending channel.
        channel: String,
        /// Input channel length.
        expected: usize,
        /// Offending channel length.
        found: usize,
    },
    /// The filter could not be designed for this sample rate.
    #[error("filter design: {0}")]
    FilterDesign(#[source] DspError),
    /// Filtering a trial failed (too short for the edge padding).
    #[error("subject {subject} trial {trial} (file {file}): {source}")]
    Filter {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// The trial's file, as the manifest names it.
        file: String,
        /// The failure.
        #[source]
        source: DspError,
    },
    /// No sample of the input channel rose above the onset threshold.
    #[error("subject {subject} trial {trial} (file {file}): no event onset found on input channel {input:?}")]
    NoOnset {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// The trial's file, as the manifest names it.
        file: String,
        /// Input channel name.
        input: String,
    },
    /// The onset leaves no pre-event samples to estimate the bias from.
    #[error("subject {subject} trial {trial}: onset at sample {onset} leaves no pre-event window for bias removal (guard {guard} samples)")]
    NoPreEventWindow {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// Detected onset, samples.
        onset: usize,
        /// Samples excluded before the onset.
        guard: usize,
    },
    /// The common window does not fit in a trial.
    #[error("subject {subject} trial {trial}: window [onset - {pre}, onset + {post}] with onset at sample {onset} does not fit in {len} samples")]
    TrialTooShort {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// Onset, samples.
        onset: usize,
        /// Samples before the onset.
        pre: usize,
        /// Samples after the onset.
        post: usize,
        /// Trial length.
        len: usize,
    },
    /// A continuous record is too short for the filter's edges and one
    /// second of data.
    #[error("subject {subject} trial {trial} (file {file}): {len} samples, a continuous record needs at least {needed} (the filter's edge transient of {edge} samples cut at each end, then one second)")]
    RecordTooShort {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// The trial's file, as the manifest names it.
        file: String,
        /// Samples in the record.
        len: usize,
        /// Samples needed.
        needed: usize,
        /// Samples cut at each end.
        edge: usize,
    },
    /// An option is out of range.
    #[error("bad preprocessing option: {0}")]
    BadOption(String),
    /// An average needs at least one trial.
    #[error("cannot average zero trials")]
    EmptyAverage,
    /// Trials to average differ in channel count or length.
    #[error("trial {index} of the average has shape {found:?} (channels, samples), the first has {expected:?}")]
    ShapeMismatch {
        /// Position in the averaged set.
        index: usize,
        /// Shape of the first trial.
        expected: (usize, usize),
        /// Shape of this trial.
        found: (usize, usize),
    },
}
