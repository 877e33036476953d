//! Single-sided FFT amplitude spectrum of a whole record, the spectrum the
//! bump study read its head resonances from (seed 000, section V).

use super::{hann_periodic, rfft_freqs};
use crate::dsp::DspError;
use realfft::RealFftPlanner;

/// Taper applied before the FFT.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    /// No taper (best resolution, most leakage).
    Rectangular,
    /// Periodic Hann (the default: low leakage, and its main lobe is close
    /// to Gaussian, which the log-parabolic peak interpolation assumes).
    Hann,
}

/// Options of [`amplitude_spectrum`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmplitudeOptions {
    /// Taper.
    pub window: Window,
    /// FFT length; `None` = the record length, larger zero-pads (finer bins,
    /// same resolution).
    pub nfft: Option<usize>,
}

impl Default for AmplitudeOptions {
    fn default() -> Self {
        AmplitudeOptions {
            window: Window::Hann,
            nfft: None,
        }
    }
}

/// A one-sided amplitude spectrum on evenly spaced bins from 0 Hz.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectrum {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Amplitude in signal units: a sinusoid of amplitude `A` centred on a
    /// bin reads `A` there (the window's coherent gain is divided out).
    pub magnitude: Vec<f64>,
}

/// Amplitude spectrum of `x` sampled at `fs_hz`: `2 |X_k| / sum(w)` on the
/// one-sided bins (`|X_k| / sum(w)` at DC and, for even `nfft`, Nyquist).
/// The mean is not removed.
pub fn amplitude_spectrum(
    x: &[f64],
    fs_hz: f64,
    opts: &AmplitudeOptions,
) -> Result<Spectrum, DspError> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(DspError::BadSampleRate(fs_hz));
    }
    if x.len() < 2 {
        return Err(DspError::TooShortForSegment {
            len: x.len(),
            nperseg: 2,
        });
    }
    let nfft = opts.nfft.unwrap_or(x.len());
    if nfft < x.len() {
        return Err(DspError::BadSpectralOptions(format!(
            "nfft ({nfft}) must be >= the record length ({})",
            x.len()
        )));
    }
    let window = match opts.window {
        Window::Rectangular => vec![1.0; x.len()],
        Window::Hann => hann_periodic(x.len()),
    };
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nfft);
    let mut input = fft.make_input_vec();
    for ((d, &v), &w) in input.iter_mut().zip(x).zip(&window) {
        *d = v * w;
    }
    let mut spec = fft.make_output_vec();
    fft.process(&mut input, &mut spec)
        .map_err(|e| DspError::Fft(e.to_string()))?;
    let gain = window.iter().sum::<f64>();
    let last_doubled = (nfft - 1) / 2;
    let magnitude = spec
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let one_sided = if k >= 1 && k <= last_doubled {
                2.0
            } else {
                1.0
            };
            one_sided * c.norm() / gain
        })
        .collect();
    Ok(Spectrum {
        freq_hz: rfft_freqs(nfft, fs_hz),
        magnitude,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_bin_sinusoid_reads_its_amplitude() {
        let fs = 1000.0;
        let x: Vec<f64> = (0..1000)
            .map(|n| 0.25 + 1.5 * (2.0 * std::f64::consts::PI * 40.0 * n as f64 / fs).cos())
            .collect();
        for window in [Window::Rectangular, Window::Hann] {
            let s = amplitude_spectrum(&x, fs, &AmplitudeOptions { window, nfft: None }).unwrap();
            assert_eq!(s.freq_hz.len(), 501);
            assert!(
                (s.magnitude[40] - 1.5).abs() < 1e-12,
                "{window:?}: {}",
                s.magnitude[40]
            );
            assert!(
                (s.magnitude[0] - 0.25).abs() < 1e-12,
                "{window:?}: DC {}",
                s.magnitude[0]
            );
        }
    }

    #[test]
    fn short_nfft_is_an_error() {
        let opts = AmplitudeOptions {
            nfft: Some(10),
            ..AmplitudeOptions::default()
        };
        assert!(matches!(
            amplitude_spectrum(&[0.0; 20], 100.0, &opts),
            Err(DspError::BadSpectralOptions(_))
        ));
    }
}
