//! Seat-to-segment transmissibility as a frequency-domain target.
//!
//! - [`measured`]: the H1 estimate `Pxy / Pxx` with its coherence, per trial
//!   and pooled over trials, from continuous (random or road) records, beside
//!   a model's analytic response.
//! - [`curve`]: a measured or published curve (`freq_hz,magnitude[,phase_deg]`
//!   CSV, e.g. ISO 5982:2001's mean seat-to-head transmissibility), read with
//!   errors naming file and line.
//! - [`fit`]: least squares of a library model's analytic frequency response
//!   (from its M, C, K) on such a curve: magnitude, and phase where given,
//!   Levenberg–Marquardt from deterministic starts; how close it gets (peak
//!   frequency and gain, RMS magnitude error over the band).
//!
//! Boileau & Rakheja (1998) built their 4-DOF model this way, by fitting
//! ISO 5982's ranges.

pub mod curve;
pub mod fit;
pub mod measured;

pub use curve::Curve;
pub use fit::{fit_curve, CurveFit, CurveFitOptions, CurveTermination, Quality};
pub use measured::{
    h1_transmissibility, H1Curve, ModelCurve, SegmentTransmissibility, TrialH1, TrialRecord,
};

use thiserror::Error;

/// The frequency band, Hz, over which the library's lumped vertical models
/// are models at all: ISO 5982:2001's scope for seated-body biodynamic
/// response (0.5–20 Hz). Below it every model tends to 1 and above it local
/// tissue modes that no lumped chain has dominate, so a curve reaching
/// outside is refused rather than fitted by extrapolation.
pub const MODEL_BAND_HZ: (f64, f64) = (0.5, 20.0);

/// Errors of reading a transmissibility curve, estimating one, or fitting to one.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TransmissibilityError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The file.
        file: String,
        /// The system's message.
        message: String,
    },
    /// The header is not `freq_hz,magnitude[,phase_deg]`.
    #[error("{file} line 1: header `{found}`: expected `freq_hz,magnitude` or `freq_hz,magnitude,phase_deg`")]
    Header {
        /// The file.
        file: String,
        /// The header found.
        found: String,
    },
    /// A row that is not a data row of the header's columns.
    #[error("{file} line {line}: {message}")]
    Row {
        /// The file.
        file: String,
        /// 1-based line.
        line: u64,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Frequencies not strictly increasing.
    #[error("{file} line {line}: freq_hz {freq_hz} after {previous_hz}: expected strictly increasing frequencies (rows sorted, no duplicates)")]
    Unsorted {
        /// The file.
        file: String,
        /// 1-based line.
        line: u64,
        /// The frequency of that line.
        freq_hz: f64,
        /// The previous row's frequency.
        previous_hz: f64,
    },
    /// The same frequency twice.
    #[error("{file} line {line}: freq_hz {freq_hz} repeats line {first_line}: expected each frequency once")]
    Duplicate {
        /// The file.
        file: String,
        /// 1-based line.
        line: u64,
        /// The repeated frequency.
        freq_hz: f64,
        /// The line where it first appeared.
        first_line: u64,
    },
    /// Too few points to fit or describe a curve.
    #[error("{file}: {points} data rows: expected at least {needed}")]
    TooFewPoints {
        /// The file.
        file: String,
        /// Rows found.
        points: usize,
        /// Rows needed.
        needed: usize,
    },
    /// The curve's band reaches outside the band the model is valid in.
    #[error("{file}: band {lo_hz}–{hi_hz} Hz is outside model `{model}`'s range {range_lo_hz}–{range_hi_hz} Hz (ISO 5982:2001's scope for lumped seated-body models): crop the file to that range")]
    OutOfRange {
        /// The file.
        file: String,
        /// The curve's lowest frequency.
        lo_hz: f64,
        /// The curve's highest frequency.
        hi_hz: f64,
        /// The model.
        model: String,
        /// The range's low end.
        range_lo_hz: f64,
        /// The range's high end.
        range_hi_hz: f64,
    },
    /// Fewer residuals than free parameters, or no free parameter.
    #[error("{0}")]
    Underdetermined(String),
    /// The records of an H1 estimate are inconsistent.
    #[error("trial `{trial}`: {message}")]
    Records {
        /// The trial.
        trial: String,
        /// What is wrong.
        message: String,
    },
    /// Bad fit options.
    #[error("bad curve-fit options: {0}")]
    Options(String),
    /// The model cannot be built or evaluated.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A spectral estimate failed.
    #[error(transparent)]
    Dsp(#[from] crate::dsp::DspError),
}
