//! Comfort as ISO 2631-1:1997 and BS 6841:1987 define it: the frequency
//! weightings ([`weighting`]), weighted r.m.s., running r.m.s., MTVV, VDV
//! and crest factor ([`metrics`]), the Annex C comfort bands ([`bands`]),
//! and a whole dataset's assessment ([`report`]).
//!
//! [`assess`] computes everything for any acceleration series (a measured
//! channel or a model's predicted head acceleration).

pub mod bands;
pub mod metrics;
pub mod report;
pub mod weighting;

pub use bands::{comfort_bands, ComfortBand};
pub use metrics::{
    assess, running_rms, weighted_metrics, Assessment, ComfortMetrics, RUNNING_RMS_TAU_S,
};
pub use report::{
    assess_dataset, channel_weightings, default_weighting, ComfortReport, TrialComfort,
    WeightingChoice,
};
pub use weighting::{Weighting, WeightingFilter, WeightingParameters};

use crate::dsp::DspError;
use thiserror::Error;

/// Errors of the comfort assessment.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ComfortError {
    /// A weighting name that is none of Wb, Wc, Wd, We, Wf, Wj, Wk.
    #[error("unknown frequency weighting `{0}`: expected one of Wb, Wc, Wd, We, Wf, Wj, Wk")]
    UnknownWeighting(String),
    /// A `channel=weighting` choice without the `=`.
    #[error("bad weighting choice `{0}`: expected CHANNEL=WEIGHTING, e.g. seat=Wk")]
    BadChoice(String),
    /// A weighting chosen for a channel the dataset does not have.
    #[error("unknown channel `{channel}` in the weighting choice: the dataset's channels are {available}")]
    UnknownChannel {
        /// The channel named.
        channel: String,
        /// The dataset's channels, comma-separated.
        available: String,
    },
    /// The sample rate cannot represent the weighting's band.
    #[error("sample rate {fs_hz} Hz is too low for weighting {weighting}: its band-limiting low-pass at {f2_hz} Hz needs at least {min_hz} Hz (4 x f2, to stay within ISO 8041-1 tolerances up to the top of its range)")]
    RateTooLow {
        /// The weighting.
        weighting: Weighting,
        /// The sample rate given, Hz.
        fs_hz: f64,
        /// The weighting's upper band limit f2, Hz.
        f2_hz: f64,
        /// The lowest rate accepted, Hz.
        min_hz: f64,
    },
    /// A channel's weighting cannot be used (the cause inside).
    #[error("channel `{channel}`: {source}")]
    Channel {
        /// The channel name.
        channel: String,
        /// Why.
        source: Box<ComfortError>,
    },
    /// The sample rate is not a finite positive number.
    #[error("sample rate must be finite and > 0 Hz, got {0}")]
    BadSampleRate(f64),
    /// The series is shorter than one running-r.m.s. window.
    #[error("signal of {len} samples ({seconds:.3} s) is shorter than the 1 s running r.m.s. window of {window} samples")]
    TooShort {
        /// Samples given.
        len: usize,
        /// Their duration, s.
        seconds: f64,
        /// Samples in one window.
        window: usize,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} is not a finite number ({value})")]
    NonFinite {
        /// Index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Filter design failed.
    #[error(transparent)]
    Dsp(#[from] DspError),
}
