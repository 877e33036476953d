//! Welch averaged periodograms: PSD, cross-spectral density, H1
//! transmissibility and magnitude-squared coherence (scipy.signal `welch`,
//! `csd`, `coherence` with `window="hann"`, `detrend="constant"`,
//! `scaling="density"`, one-sided, mean averaging).

use super::{hann_periodic, rfft_freqs, Complex};
use crate::dsp::DspError;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

/// Segmenting of a Welch estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WelchOptions {
    /// Samples per segment (also the FFT length), >= 2.
    pub nperseg: usize,
    /// Overlap between segments, < `nperseg`; `None` = `nperseg / 2` (scipy).
    pub noverlap: Option<usize>,
}

impl Default for WelchOptions {
    /// scipy's default segment of 256 samples, half overlap.
    fn default() -> Self {
        WelchOptions {
            nperseg: 256,
            noverlap: None,
        }
    }
}

/// A one-sided power spectral density.
#[derive(Clone, Debug, PartialEq)]
pub struct Psd {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Density, (signal unit)^2 / Hz.
    pub psd: Vec<f64>,
}

/// Auto- and cross-spectral densities of an input `x` and an output `y`.
#[derive(Clone, Debug, PartialEq)]
pub struct CrossSpectra {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// PSD of `x`.
    pub pxx: Vec<f64>,
    /// PSD of `y`.
    pub pyy: Vec<f64>,
    /// Cross-spectral density `E[conj(X) Y]` (scipy `csd(x, y)`).
    pub pxy: Vec<Complex<f64>>,
}

impl CrossSpectra {
    /// H1 estimate of the transfer function from `x` to `y`, `Pxy / Pxx`
    /// (transmissibility when both are accelerations). Bins with `Pxx = 0`
    /// give NaN.
    pub fn transmissibility_h1(&self) -> Vec<Complex<f64>> {
        self.pxy
            .iter()
            .zip(&self.pxx)
            .map(|(pxy, &pxx)| {
                if pxx > 0.0 {
                    pxy / pxx
                } else {
                    Complex::new(f64::NAN, f64::NAN)
                }
            })
            .collect()
    }

    /// Magnitude-squared coherence `|Pxy|^2 / (Pxx Pyy)` (scipy `coherence`).
    /// Bins where either PSD is 0 give NaN.
    pub fn coherence(&self) -> Vec<f64> {
        self.pxy
            .iter()
            .zip(self.pxx.iter().zip(&self.pyy))
            .map(|(pxy, (&pxx, &pyy))| {
                if pxx > 0.0 && pyy > 0.0 {
                    pxy.norm_sqr() / (pxx * pyy)
                } else {
                    f64::NAN
                }
            })
            .collect()
    }
}

/// A reusable Welch estimator: the FFT plan, window and buffers for one
/// segment length, so repeated estimates do not allocate.
pub struct Welch {
    fs_hz: f64,
    nperseg: usize,
    step: usize,
    window: Vec<f64>,
    scale: f64,
    fft: Arc<dyn RealToComplex<f64>>,
    segment: Vec<f64>,
    spec_x: Vec<Complex<f64>>,
    spec_y: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Welch {
    /// Plans an estimator for sample rate `fs_hz` and segmenting `opts`.
    pub fn new(fs_hz: f64, opts: &WelchOptions) -> Result<Self, DspError> {
        Self::with_window(fs_hz, opts, hann_periodic)
    }

    /// [`Welch::new`] with the segment window made by `window(nperseg)`.
    fn with_window(
        fs_hz: f64,
        opts: &WelchOptions,
        window: fn(usize) -> Vec<f64>,
    ) -> Result<Self, DspError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(DspError::BadSampleRate(fs_hz));
        }
        let nperseg = opts.nperseg;
        if nperseg < 2 {
            return Err(DspError::BadSpectralOptions(format!(
                "nperseg must be >= 2, got {nperseg}"
            )));
        }
        let noverlap = opts.noverlap.unwrap_or(nperseg / 2);
        if noverlap >= nperseg {
            return Err(DspError::BadSpectralOptions(format!(
                "noverlap ({noverlap}) must be < nperseg ({nperseg})"
            )));
        }
        let window = window(nperseg);
        let scale = 1.0 / (fs_hz * window.iter().map(|w| w * w).sum::<f64>());
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nperseg);
        Ok(Welch {
            fs_hz,
            nperseg,
            step: nperseg - noverlap,
            window,
            scale,
            segment: fft.make_input_vec(),
            spec_x: fft.make_output_vec(),
            spec_y: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
        })
    }

    /// The periodogram of whole records of `len` samples: one segment with
    /// a rectangular window. For transients that start and end near rest,
    /// where a taper would weight the record's middle over its event.
    pub fn periodogram(fs_hz: f64, len: usize) -> Result<Self, DspError> {
        Welch::with_window(
            fs_hz,
            &WelchOptions {
                nperseg: len,
                noverlap: Some(0),
            },
            |n| vec![1.0; n],
        )
    }

    /// Number of one-sided bins, `nperseg / 2 + 1`.
    pub fn n_freqs(&self) -> usize {
        self.nperseg / 2 + 1
    }

    /// Bin frequencies, Hz.
    pub fn freqs(&self) -> Vec<f64> {
        rfft_freqs(self.nperseg, self.fs_hz)
    }

    /// Segments used for a signal of `len` samples (scipy: no padding, the
    /// tail that does not fill a segment is dropped).
    pub fn n_segments(&self, len: usize) -> usize {
        if len < self.nperseg {
            0
        } else {
            (len - self.nperseg) / self.step + 1
        }
    }

    /// PSD of `x` into `pxx` (length [`n_freqs`](Self::n_freqs)).
    pub fn psd_into(&mut self, x: &[f64], pxx: &mut [f64]) -> Result<(), DspError> {
        let nseg = self.check(x.len(), None, pxx.len())?;
        pxx.fill(0.0);
        for s in 0..nseg {
            self.transform(&x[s * self.step..], false)?;
            for (p, c) in pxx.iter_mut().zip(&self.spec_x) {
                *p += c.norm_sqr();
            }
        }
        let f = self.finish_factor(nseg);
        for (k, p) in pxx.iter_mut().enumerate() {
            *p *= f(k);
        }
        Ok(())
    }

    /// PSDs of `x` and `y` and their cross-spectral density in one pass,
    /// into buffers of length [`n_freqs`](Self::n_freqs).
    pub fn cross_into(
        &mut self,
        x: &[f64],
        y: &[f64],
        pxx: &mut [f64],
        pyy: &mut [f64],
        pxy: &mut [Complex<f64>],
    ) -> Result<(), DspError> {
        let nseg = self.check(x.len(), Some(y.len()), pxx.len())?;
        for (what, found) in [("pyy", pyy.len()), ("pxy", pxy.len())] {
            if found != self.n_freqs() {
                return Err(DspError::LengthMismatch {
                    what,
                    expected: self.n_freqs(),
                    found,
                });
            }
        }
        pxx.fill(0.0);
        pyy.fill(0.0);
        pxy.fill(Complex::new(0.0, 0.0));
        for s in 0..nseg {
            self.transform(&x[s * self.step..], false)?;
            self.transform(&y[s * self.step..], true)?;
            for k in 0..self.n_freqs() {
                let (cx, cy) = (self.spec_x[k], self.spec_y[k]);
                pxx[k] += cx.norm_sqr();
                pyy[k] += cy.norm_sqr();
                pxy[k] += cx.conj() * cy;
            }
        }
        let f = self.finish_factor(nseg);
        for k in 0..self.n_freqs() {
            let fk = f(k);
            pxx[k] *= fk;
            pyy[k] *= fk;
            pxy[k] *= fk;
        }
        Ok(())
    }

    /// Validates lengths; returns the number of segments.
    fn check(&self, len: usize, len_y: Option<usize>, out_len: usize) -> Result<usize, DspError> {
        if let Some(ly) = len_y {
            if ly != len {
                return Err(DspError::LengthMismatch {
                    what: "y",
                    expected: len,
                    found: ly,
                });
            }
        }
        if out_len != self.n_freqs() {
            return Err(DspError::LengthMismatch {
                what: "pxx",
                expected: self.n_freqs(),
                found: out_len,
            });
        }
        match self.n_segments(len) {
            0 => Err(DspError::TooShortForSegment {
                len,
                nperseg: self.nperseg,
            }),
            n => Ok(n),
        }
    }

    /// FFT of the mean-removed, windowed segment starting at `x[0]`.
    fn transform(&mut self, x: &[f64], into_y: bool) -> Result<(), DspError> {
        let seg = &x[..self.nperseg];
        let mean = seg.iter().sum::<f64>() / self.nperseg as f64;
        for ((d, &v), &w) in self.segment.iter_mut().zip(seg).zip(&self.window) {
            *d = (v - mean) * w;
        }
        let out = if into_y {
            &mut self.spec_y
        } else {
            &mut self.spec_x
        };
        self.fft
            .process_with_scratch(&mut self.segment, out, &mut self.scratch)
            .map_err(|e| DspError::Fft(e.to_string()))
    }

    /// Per-bin factor: density scaling, mean over segments, and the doubling
    /// of one-sided bins (all but DC and, for even `nperseg`, Nyquist).
    fn finish_factor(&self, nseg: usize) -> impl Fn(usize) -> f64 {
        let base = self.scale / nseg as f64;
        let last_doubled = (self.nperseg - 1) / 2;
        move |k| {
            if k >= 1 && k <= last_doubled {
                2.0 * base
            } else {
                base
            }
        }
    }
}

/// Welch PSD of `x` sampled at `fs_hz` (scipy `welch(x, fs, "hann", nperseg, noverlap)`).
pub fn welch(x: &[f64], fs_hz: f64, opts: &WelchOptions) -> Result<Psd, DspError> {
    let mut w = Welch::new(fs_hz, opts)?;
    let mut psd = vec![0.0; w.n_freqs()];
    w.psd_into(x, &mut psd)?;
    Ok(Psd {
        freq_hz: w.freqs(),
        psd,
    })
}

/// Auto- and cross-spectra of input `x` and output `y` (same length).
pub fn cross_spectra(
    x: &[f64],
    y: &[f64],
    fs_hz: f64,
    opts: &WelchOptions,
) -> Result<CrossSpectra, DspError> {
    let mut w = Welch::new(fs_hz, opts)?;
    let n = w.n_freqs();
    let (mut pxx, mut pyy) = (vec![0.0; n], vec![0.0; n]);
    let mut pxy = vec![Complex::new(0.0, 0.0); n];
    w.cross_into(x, y, &mut pxx, &mut pyy, &mut pxy)?;
    Ok(CrossSpectra {
        freq_hz: w.freqs(),
        pxx,
        pyy,
        pxy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psd_integrates_to_the_mean_square() {
        // A sinusoid's PSD integrates to its mean square A^2 / 2 (Hann
        // leakage stays inside the band summed here).
        let fs = 1000.0;
        let x: Vec<f64> = (0..8192)
            .map(|n| 3.0 * (2.0 * std::f64::consts::PI * 62.5 * n as f64 / fs).sin())
            .collect();
        let p = welch(&x, fs, &WelchOptions::default()).unwrap();
        let df = p.freq_hz[1];
        let power: f64 = p.psd.iter().sum::<f64>() * df;
        assert!((power - 4.5).abs() < 1e-9, "power {power}");
    }

    #[test]
    fn periodogram_obeys_parseval() {
        // Rectangular window over the whole record: Σ P·df is the mean
        // square of the (mean-removed) record exactly, for any content.
        let (fs, n) = (1000.0, 3000);
        let x: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                (-(t - 0.7f64).powi(2) / 0.01).exp() * (40.0 * t).sin() + 0.1 * (3.0 * t).cos()
            })
            .collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let ms = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let mut w = Welch::periodogram(fs, n).unwrap();
        let mut p = vec![0.0; w.n_freqs()];
        w.psd_into(&x, &mut p).unwrap();
        let power = p.iter().sum::<f64>() * fs / n as f64;
        assert!((power / ms - 1.0).abs() < 1e-12, "{power} vs {ms}");
    }

    #[test]
    fn identical_signals_have_unit_coherence_and_h1() {
        let x: Vec<f64> = (0..2000).map(|n| ((n * n) % 97) as f64 - 48.0).collect();
        let y: Vec<f64> = x.iter().map(|v| -2.5 * v).collect();
        let c = cross_spectra(&x, &y, 500.0, &WelchOptions::default()).unwrap();
        for (k, (coh, h)) in c
            .coherence()
            .iter()
            .zip(c.transmissibility_h1())
            .enumerate()
            .skip(1)
        {
            assert!((coh - 1.0).abs() < 1e-12, "bin {k}: coherence {coh}");
            assert!(
                (h - Complex::new(-2.5, 0.0)).norm() < 1e-12,
                "bin {k}: H1 {h}"
            );
        }
    }

    #[test]
    fn h1_of_white_noise_through_an_fir_is_its_frequency_response() {
        use rand::{Rng, SeedableRng};
        // y[n] = x[n] + 0.5 x[n-1]: H(f) = 1 + 0.5 exp(-j 2 pi f / fs).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x: Vec<f64> = (0..20000).map(|_| rng.random::<f64>() - 0.5).collect();
        let y: Vec<f64> = (0..x.len())
            .map(|n| x[n] + if n > 0 { 0.5 * x[n - 1] } else { 0.0 })
            .collect();
        let fs = 1000.0;
        let c = cross_spectra(&x, &y, fs, &WelchOptions::default()).unwrap();
        for (f, h1) in c.freq_hz.iter().zip(c.transmissibility_h1()) {
            let w = 2.0 * std::f64::consts::PI * f / fs;
            let h = Complex::new(1.0 + 0.5 * w.cos(), -0.5 * w.sin());
            // Only the segment edges (1 sample of memory in 256) bias H1.
            assert!((h1 - h).norm() < 0.02 * h.norm(), "{f} Hz: H1 {h1}, H {h}");
        }
    }

    #[test]
    fn errors_name_the_problem() {
        assert!(matches!(
            welch(&[0.0; 100], 1000.0, &WelchOptions::default()),
            Err(DspError::TooShortForSegment {
                len: 100,
                nperseg: 256
            })
        ));
        let bad = WelchOptions {
            nperseg: 64,
            noverlap: Some(64),
        };
        assert!(matches!(
            Welch::new(1000.0, &bad),
            Err(DspError::BadSpectralOptions(_))
        ));
        assert!(matches!(
            cross_spectra(&[0.0; 300], &[0.0; 299], 1000.0, &WelchOptions::default()),
            Err(DspError::LengthMismatch { what: "y", .. })
        ));
    }
}
