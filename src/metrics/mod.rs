//! Goodness-of-fit between a measured and a simulated time history: Pearson
//! correlation (PCC), the normalised RMSD of seed 002 (eq. 1) and the bump
//! study's "correlation percentage" (seed 000), per channel.
//!
//! There is one implementation: every score is computed from running sums
//! ([`TargetSums`] of the measurement, precomputed once, and [`SimSums`]
//! accumulated sample by sample), so a fitting kernel that accumulates while
//! it simulates gets bit-identical results to the slice functions.

mod scores;
mod spread;

pub use scores::{
    channel_scores, correlation_percent, pcc, rmsd, rmsd_from_sums, scores, Scores, SimSums,
    TargetSums,
};
pub use spread::mean_sd;

use thiserror::Error;

/// Why a score is undefined.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MetricsError {
    /// Measured and simulated histories differ in length.
    #[error("measured has {measured} samples but simulated has {simulated}")]
    LengthMismatch {
        /// Measured samples.
        measured: usize,
        /// Simulated samples.
        simulated: usize,
    },
    /// Fewer than two samples.
    #[error("need at least 2 samples, got {0}")]
    TooShort(usize),
    /// A constant history has no correlation.
    #[error("{0} history is constant: correlation undefined")]
    ZeroVariance(&'static str),
    /// The measurement is all zeros: RMSD eq. 1 divides by its energy.
    #[error("measured history is all zeros: normalised RMSD undefined")]
    ZeroEnergy,
    /// Different numbers of measured and simulated channels.
    #[error("{measured} measured channels but {simulated} simulated")]
    ChannelCountMismatch {
        /// Measured channels.
        measured: usize,
        /// Simulated channels.
        simulated: usize,
    },
    /// A channel's score failed.
    #[error("channel {channel}: {source}")]
    Channel {
        /// Channel index.
        channel: usize,
        /// The failure.
        #[source]
        source: Box<MetricsError>,
    },
}
