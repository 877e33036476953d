//! Spectra of vibration records: Welch power and cross-spectral densities,
//! the H1 transmissibility estimate and coherence (seat-to-body transfer
//! functions, seed 003), and FFT amplitude spectra with resonance picking
//! (seed 000: head resonances at 3.1, 6.9 and 13.5 Hz "from the FFT").
//!
//! Conventions are scipy.signal's: periodic Hann window, one-sided spectra,
//! density scaling `1 / (fs * sum(w^2))`, per-segment mean removal.
//! Hand-written on realfft because no crate does Welch / csd / coherence
//! (shared/notes/CRATES.md).

mod amplitude;
mod peaks;
mod welch;

pub use amplitude::{amplitude_spectrum, AmplitudeOptions, Spectrum, Window};
pub use peaks::{Peak, PeakOptions};
pub use welch::{cross_spectra, welch, CrossSpectra, Psd, Welch, WelchOptions};

pub use realfft::num_complex::Complex;

/// Periodic Hann window of length `n` (scipy `get_window("hann", n)`):
/// `w[k] = 0.5 - 0.5 cos(2 pi k / n)`.
fn hann_periodic(n: usize) -> Vec<f64> {
    let step = 2.0 * std::f64::consts::PI / n as f64;
    (0..n)
        .map(|k| 0.5 - 0.5 * (step * k as f64).cos())
        .collect()
}

/// Frequencies of the one-sided bins of an `nfft`-point FFT at `fs_hz`.
fn rfft_freqs(nfft: usize, fs_hz: f64) -> Vec<f64> {
    let df = fs_hz / nfft as f64;
    (0..nfft / 2 + 1).map(|k| k as f64 * df).collect()
}
