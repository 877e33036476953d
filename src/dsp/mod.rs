//! Signal processing for whole-body-vibration records: the zero-phase
//! Butterworth low-pass the bump study filtered with (seed 000: "second order
//! low pass Butterworth filter with a cutoff frequency of 15Hz", MATLAB
//! `butter` + `filtfilt`), Welch spectra, transmissibility and coherence, and
//! FFT amplitude spectra with resonance picking (seed 000 finds the head
//! resonances "from the FFT of the signals"), and analog second-order
//! sections discretised by the bilinear transform (the comfort weightings).
//!
//! Conventions follow `scipy.signal` (`butter`, `filtfilt`/`sosfiltfilt`,
//! `welch`, `csd`, `coherence`, `find_peaks`); the integration tests compare
//! against values scipy computed (`tests/fixtures/make_*.py`).

pub mod bilinear;
pub mod butterworth;
pub mod spectrum;

pub use bilinear::AnalogBiquad;
pub use butterworth::{sosfilt_steady, Biquad, Butterworth, ButterworthSpec};

use thiserror::Error;

/// Errors of filter design, filtering and spectral estimation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DspError {
    /// The filter order is 0.
    #[error("Butterworth order must be at least 1, got {0}")]
    ZeroOrder(usize),
    /// The sample rate is not a finite positive number.
    #[error("sample rate must be finite and > 0 Hz, got {0}")]
    BadSampleRate(f64),
    /// The cut-off is not strictly between 0 and the Nyquist frequency.
    #[error("cut-off must be finite and strictly between 0 and fs/2 = {nyquist_hz} Hz, got {cutoff_hz} Hz")]
    BadCutoff {
        /// The requested cut-off, Hz.
        cutoff_hz: f64,
        /// Half the sample rate, Hz.
        nyquist_hz: f64,
    },
    /// `filtfilt` needs more samples than its edge padding (as scipy does).
    #[error("signal of {len} samples is too short for zero-phase filtering: needs more than padlen = {padlen}")]
    TooShortForFilter {
        /// Samples given.
        len: usize,
        /// Odd-extension length on each side.
        padlen: usize,
    },
    /// Input and output buffers (or the two signals of a cross-spectrum) differ in length.
    #[error("length mismatch: {what} has {found} samples, expected {expected}")]
    LengthMismatch {
        /// Which buffer.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A spectral estimate needs at least one segment.
    #[error("signal of {len} samples is shorter than one segment of {nperseg}")]
    TooShortForSegment {
        /// Samples given.
        len: usize,
        /// Segment length.
        nperseg: usize,
    },
    /// Segment length / overlap / FFT length options are inconsistent.
    #[error("bad spectral options: {0}")]
    BadSpectralOptions(String),
    /// realfft refused a buffer (an internal sizing fault, not a data fault).
    #[error("FFT failed: {0}")]
    Fft(String),
}
