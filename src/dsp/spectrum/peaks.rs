//! Resonance picking on an amplitude spectrum: local maxima selected like
//! scipy's `find_peaks` (`distance`, then `prominence`), located between
//! bins by a parabola through the log magnitudes of the peak bin and its two
//! neighbours (Gaussian interpolation; exact for a Gaussian lobe and close
//! for the Hann window's main lobe).
//!
//! Hand-written rather than the `find_peaks` crate (0.1): the selection is
//! twenty lines, and the interpolation and Hz-based options are ours anyway.

use super::Spectrum;

/// Selection of peaks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeakOptions {
    /// Lowest peak frequency considered, Hz.
    pub min_freq_hz: f64,
    /// Highest peak frequency considered, Hz.
    pub max_freq_hz: f64,
    /// Minimum prominence as a fraction of the largest magnitude in
    /// `[min_freq_hz, max_freq_hz]` (scipy's prominence, on linear magnitude).
    pub min_prominence: f64,
    /// Minimum distance between peaks, Hz; of two closer peaks the lower goes.
    pub min_distance_hz: f64,
    /// Keep at most this many (the largest).
    pub max_peaks: Option<usize>,
}

impl Default for PeakOptions {
    /// All frequencies, prominence >= 5 % of the largest, no distance limit.
    fn default() -> Self {
        PeakOptions {
            min_freq_hz: 0.0,
            max_freq_hz: f64::INFINITY,
            min_prominence: 0.05,
            min_distance_hz: 0.0,
            max_peaks: None,
        }
    }
}

/// A picked peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Interpolated frequency, Hz.
    pub freq_hz: f64,
    /// Interpolated magnitude (the parabola's vertex, back from log).
    pub magnitude: f64,
    /// scipy prominence of the peak bin, in magnitude units.
    pub prominence: f64,
    /// The local-maximum bin.
    pub bin: usize,
}

impl Spectrum {
    /// Peaks selected by `opts`, sorted by ascending frequency. Edge bins are
    /// never peaks; a flat top counts once, at its middle bin (as scipy).
    pub fn peaks(&self, opts: &PeakOptions) -> Vec<Peak> {
        let m = &self.magnitude;
        if m.len() < 3 {
            return Vec::new();
        }
        let df = self.freq_hz[1] - self.freq_hz[0];
        let in_band = |k: usize| {
            let f = self.freq_hz[k];
            f >= opts.min_freq_hz && f <= opts.max_freq_hz
        };
        let band_max = (0..m.len())
            .filter(|&k| in_band(k))
            .map(|k| m[k])
            .fold(0.0f64, f64::max);
        let mut cand: Vec<usize> = local_maxima(m)
            .into_iter()
            .filter(|&k| in_band(k))
            .collect();

        // scipy `_select_by_peak_distance`: highest first, drop the closer ones.
        let distance = (opts.min_distance_hz / df).ceil();
        if distance > 1.0 {
            let mut by_height = cand.clone();
            by_height.sort_by(|&a, &b| m[b].total_cmp(&m[a]).then(a.cmp(&b)));
            let mut kept: Vec<usize> = Vec::new();
            for k in by_height {
                if kept.iter().all(|&j| (k.abs_diff(j) as f64) >= distance) {
                    kept.push(k);
                }
            }
            cand.retain(|k| kept.contains(k));
        }

        let mut peaks: Vec<Peak> = cand
            .into_iter()
            .map(|k| (k, prominence(m, k)))
            .filter(|&(_, p)| p >= opts.min_prominence * band_max)
            .map(|(k, p)| interpolate(self, k, p, df))
            .collect();
        if let Some(max) = opts.max_peaks {
            peaks.sort_by(|a, b| b.magnitude.total_cmp(&a.magnitude));
            peaks.truncate(max);
        }
        peaks.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
        peaks
    }
}

/// Indices of local maxima, excluding the ends; a plateau gives its middle
/// (rounded down), as scipy's `_local_maxima_1d`.
fn local_maxima(m: &[f64]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut i = 1;
    while i + 1 < m.len() {
        if m[i - 1] < m[i] {
            let mut ahead = i + 1;
            while ahead + 1 < m.len() && m[ahead] == m[i] {
                ahead += 1;
            }
            if m[ahead] < m[i] {
                out.push((i + ahead - 1) / 2);
                i = ahead;
            }
        }
        i += 1;
    }
    out
}

/// scipy's `peak_prominences` without a window: height above the higher of
/// the two lowest points reached before meeting a higher sample on each side.
fn prominence(m: &[f64], k: usize) -> f64 {
    let peak = m[k];
    let base = |range: &mut dyn Iterator<Item = usize>| {
        range
            .take_while(|&j| m[j] <= peak)
            .map(|j| m[j])
            .fold(peak, f64::min)
    };
    let left = base(&mut (0..k).rev());
    let right = base(&mut (k + 1..m.len()));
    peak - left.max(right)
}

/// Log-parabolic vertex through bins `k - 1, k, k + 1`.
fn interpolate(s: &Spectrum, k: usize, prominence: f64, df: f64) -> Peak {
    let m = &s.magnitude;
    let (l, c, r) = (m[k - 1], m[k], m[k + 1]);
    let mut peak = Peak {
        freq_hz: s.freq_hz[k],
        magnitude: c,
        prominence,
        bin: k,
    };
    if l > 0.0 && r > 0.0 {
        let (a, b, g) = (l.ln(), c.ln(), r.ln());
        let curvature = a - 2.0 * b + g;
        if curvature < 0.0 {
            let p = 0.5 * (a - g) / curvature;
            peak.freq_hz += p * df;
            peak.magnitude = (b - 0.25 * (a - g) * p).exp();
        }
    }
    peak
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::spectrum::{amplitude_spectrum, AmplitudeOptions};

    fn tone_spectrum(freqs: &[(f64, f64)], n: usize, fs: f64, nfft: Option<usize>) -> Spectrum {
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                freqs
                    .iter()
                    .map(|&(f, a)| a * (2.0 * std::f64::consts::PI * f * t + 0.3).sin())
                    .sum()
            })
            .collect();
        let opts = AmplitudeOptions {
            nfft,
            ..AmplitudeOptions::default()
        };
        amplitude_spectrum(&x, fs, &opts).unwrap()
    }

    #[test]
    fn off_bin_sinusoid_is_located_between_bins() {
        // 2 s at 1 kHz: bins 0.5 Hz apart. Offsets across a whole bin.
        for frac in [0.0, 0.13, 0.25, 0.5, 0.72, 0.9] {
            let f0 = 20.0 + 0.5 * frac;
            let s = tone_spectrum(&[(f0, 0.7)], 2000, 1000.0, None);
            let p = s.peaks(&PeakOptions::default());
            assert_eq!(p.len(), 1, "offset {frac}: {p:?}");
            // Log-parabolic interpolation on a Hann lobe: bias < 2 % of a bin
            // in frequency and < 4 % in magnitude (scalloping alone is 15 %).
            assert!(
                (p[0].freq_hz - f0).abs() < 0.01,
                "offset {frac}: {} vs {f0}",
                p[0].freq_hz
            );
            assert!(
                (p[0].magnitude / 0.7 - 1.0).abs() < 0.04,
                "offset {frac}: {}",
                p[0].magnitude
            );
        }
        // Zero-padding 4x shrinks the bias: < 0.1 % of the original bin.
        let s = tone_spectrum(&[(20.3, 0.7)], 2000, 1000.0, Some(8000));
        let p = s.peaks(&PeakOptions::default());
        assert!((p[0].freq_hz - 20.3).abs() < 5e-4, "{}", p[0].freq_hz);
    }

    #[test]
    fn selection_by_band_distance_and_count() {
        // The bump study's head resonances (seed 000): 3.1, 6.9, 13.5 Hz.
        let s = tone_spectrum(
            &[(3.1, 1.0), (6.9, 0.6), (13.5, 0.3), (14.6, 0.2)],
            4000,
            1000.0,
            None,
        );
        let all = s.peaks(&PeakOptions {
            max_freq_hz: 30.0,
            ..PeakOptions::default()
        });
        let f: Vec<f64> = all.iter().map(|p| p.freq_hz).collect();
        assert_eq!(f.len(), 4, "{f:?}");
        for (got, want) in f.iter().zip([3.1, 6.9, 13.5, 14.6]) {
            assert!((got - want).abs() < 0.01, "{f:?}");
        }
        let spaced = s.peaks(&PeakOptions {
            max_freq_hz: 30.0,
            min_distance_hz: 2.0,
            ..PeakOptions::default()
        });
        assert_eq!(
            spaced.len(),
            3,
            "the 14.6 Hz peak is within 2 Hz of a larger one"
        );
        let top2 = s.peaks(&PeakOptions {
            max_peaks: Some(2),
            ..PeakOptions::default()
        });
        assert!(top2[0].freq_hz < top2[1].freq_hz && (top2[1].freq_hz - 6.9).abs() < 0.01);
        let band = s.peaks(&PeakOptions {
            min_freq_hz: 5.0,
            max_freq_hz: 10.0,
            ..PeakOptions::default()
        });
        assert_eq!(band.len(), 1);
    }

    #[test]
    fn plateau_counts_once_at_its_middle() {
        assert_eq!(
            local_maxima(&[0.0, 1.0, 2.0, 2.0, 2.0, 1.0, 3.0, 0.0]),
            vec![3, 6]
        );
        assert_eq!(local_maxima(&[0.0, 1.0, 1.0]), Vec::<usize>::new());
        assert_eq!(prominence(&[0.0, 3.0, 1.0, 2.0, 0.5, 4.0, 0.0], 3), 1.0);
    }
}
