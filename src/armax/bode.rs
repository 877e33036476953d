//! Frequency-response (Bode) data shared by every model kind: discrete ARMAX transfer functions
//! here, continuous lumped models in `model/` (seat-to-head transmissibility, seed 003 Figs. 2–8, 11).
//!
//! Kept free of ARMAX types so other modules can build it from any complex response.

use nalgebra::Complex;
use serde::{Deserialize, Serialize};

/// Magnitude and phase of a frequency response at increasing frequencies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodeData {
    /// Frequencies in Hz.
    pub freq_hz: Vec<f64>,
    /// |H| (a ratio, e.g. head over seat acceleration; not in dB).
    pub magnitude: Vec<f64>,
    /// arg H in degrees, unwrapped along frequency (no jumps above 180°).
    pub phase_deg: Vec<f64>,
}

/// The largest magnitude of a [`BodeData`] and where it occurs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodePeak {
    /// Frequency of the peak in Hz.
    pub freq_hz: f64,
    /// |H| at the peak.
    pub magnitude: f64,
    /// Unwrapped phase at the peak in degrees.
    pub phase_deg: f64,
}

impl BodeData {
    /// Evaluates `response(f)` at each frequency (Hz) and unwraps the phase.
    pub fn from_fn(freq_hz: Vec<f64>, response: impl Fn(f64) -> Complex<f64>) -> Self {
        let h: Vec<Complex<f64>> = freq_hz.iter().map(|&f| response(f)).collect();
        let magnitude = h.iter().map(|h| h.norm()).collect();
        let mut phase_deg: Vec<f64> = Vec::with_capacity(h.len());
        for z in &h {
            let raw = z.arg().to_degrees();
            // Unwrap like numpy.unwrap: add the multiple of 360° nearest to the previous value.
            let p = match phase_deg.last() {
                Some(prev) => raw + 360.0 * ((prev - raw) / 360.0).round(),
                None => raw,
            };
            phase_deg.push(p);
        }
        Self {
            freq_hz,
            magnitude,
            phase_deg,
        }
    }

    /// The point of largest magnitude (the first if several tie); `None` when empty or all NaN.
    pub fn peak(&self) -> Option<BodePeak> {
        let i = (0..self.magnitude.len())
            .filter(|&i| !self.magnitude[i].is_nan())
            .fold(None, |best: Option<usize>, i| match best {
                Some(b) if self.magnitude[b] >= self.magnitude[i] => Some(b),
                _ => Some(i),
            })?;
        Some(BodePeak {
            freq_hz: self.freq_hz[i],
            magnitude: self.magnitude[i],
            phase_deg: self.phase_deg[i],
        })
    }
}

/// `n` equally spaced frequencies from 0 to `f_max` inclusive (`n >= 2`).
pub fn linear_frequencies(f_max: f64, n: usize) -> Vec<f64> {
    let step = f_max / (n.max(2) - 1) as f64;
    (0..n).map(|i| i as f64 * step).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_lowpass_matches_analytic() {
        // H = 1 / (1 + j f / fc): |H| = 1/sqrt(1 + (f/fc)^2), phase = -atan(f/fc).
        let fc = 2.0;
        let bode = BodeData::from_fn(linear_frequencies(10.0, 11), |f| {
            Complex::new(1.0, 0.0) / Complex::new(1.0, f / fc)
        });
        for i in 0..11 {
            let f = i as f64;
            let r = f / fc;
            assert!((bode.magnitude[i] - 1.0 / (1.0 + r * r).sqrt()).abs() < 1e-15);
            assert!((bode.phase_deg[i] + r.atan().to_degrees()).abs() < 1e-12);
        }
        let peak = bode.peak().unwrap();
        assert_eq!((peak.freq_hz, peak.magnitude), (0.0, 1.0));
    }

    #[test]
    fn phase_is_unwrapped() {
        // A pure delay of 1 s: phase = -360 f degrees, well past -180.
        let bode = BodeData::from_fn(linear_frequencies(2.0, 41), |f| {
            Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * f)
        });
        for (f, p) in bode.freq_hz.iter().zip(&bode.phase_deg) {
            assert!((p + 360.0 * f).abs() < 1e-9, "f = {f}: {p}");
        }
    }
}
