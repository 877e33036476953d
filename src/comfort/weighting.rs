//! The frequency weightings of ISO 2631-1:1997 Annex A (Wk, Wd, Wc, We, Wf,
//! Wj) and Wb of BS 6841:1987, with the parameters of ISO 8041:2005's table
//! of weighting parameters (as reproduced in the Larson Davis HVM200
//! Reference Manual, Table 3.1 "source: ISO 8041"): the values of
//! ISO 2631-1 Annex A, Q1 = Q2 = 1/sqrt 2 exactly, and K = 1.024 for Wb.
//!
//! Each weighting is the analog transfer function
//! `H = K Hh Hl Ht Hs`: band limiting by 2nd-order Butterworth high- (f1) and
//! low-pass (f2) sections, the acceleration–velocity transition
//! `Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s²/w4²)` and the upward step
//! `Hs = (1 + s/(Q5 w5) + s²/w5²) / (1 + s/(Q6 w6) + s²/w6²) (w5/w6)²`
//! (an infinite frequency drops the factor).
//!
//! Discretisation: the bilinear transform of each section, pre-warped at the
//! section's own characteristic frequency (f1, f2, f4, sqrt(f5 f6)), for the
//! sample rate given. The bilinear transform keeps the filter stable and
//! causal and maps the whole analog frequency axis onto 0..fs/2 without
//! aliasing (impulse invariance would alias the high-pass and the
//! band-limiting low-pass; the matched z-transform misplaces the gain of the
//! sections with more poles than zeros). Its price is frequency compression
//! near Nyquist: section responses at f are the analog ones at
//! `f0 tan(pi f/fs) / tan(pi f0/fs)`. The error of the whole weighting at
//! 80 Hz (tests/fixtures/make_comfort_reference.py prints it) is −0.51 dB
//! for Wk at 500 Hz, −0.12 dB at 1 kHz and −0.82 dB at 400 Hz; up to 16 Hz it
//! is under 0.03 dB at 500 Hz. A rate below 4 f2 (400 Hz for the 100 Hz band
//! limit, 2.52 Hz for Wf) is refused: at 4 f2 every weighting stays inside
//! ISO 8041-1:2017 Table 5's tolerances at every one-third-octave band up to
//! the top of its range (79.4 Hz; 0.5 Hz for Wf), using at most 78 % of the
//! tolerance (Wf at 0.5 Hz), while at 3 f2 Wf leaves it. Above 80 Hz the
//! bilinear weighting falls below the analog one faster (−13 % at 100 Hz,
//! −33 % at 126 Hz for Wk at 500 Hz), outside the range ISO 2631-1 uses.

use super::ComfortError;
use crate::dsp::{sosfilt_steady, AnalogBiquad, Biquad};
use realfft::num_complex::Complex;
use serde::{Serialize, Serializer};
use std::f64::consts::{PI, SQRT_2};

/// A frequency weighting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Weighting {
    /// BS 6841 vertical (z) seat weighting.
    Wb,
    /// ISO 2631-1 seat-back, fore-aft (x).
    Wc,
    /// ISO 2631-1 horizontal (x, y) weighting.
    Wd,
    /// ISO 2631-1 rotational weighting.
    We,
    /// ISO 2631-1 motion sickness (vertical, 0.1–0.5 Hz).
    Wf,
    /// ISO 2631-1 vertical under the head of a recumbent person.
    Wj,
    /// ISO 2631-1 vertical (z) weighting: seat, floor, feet.
    Wk,
}

/// The parameters of one weighting (ISO 8041:2005); frequencies in
/// Hz, `f64::INFINITY` where the standard writes ∞. Q1 = Q2 = 1/sqrt 2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WeightingParameters {
    /// Band-limiting high-pass corner.
    pub f1_hz: f64,
    /// Band-limiting low-pass corner.
    pub f2_hz: f64,
    /// Acceleration–velocity transition zero.
    pub f3_hz: f64,
    /// Acceleration–velocity transition pole pair.
    pub f4_hz: f64,
    /// Its quality factor.
    pub q4: f64,
    /// Upward step zero pair.
    pub f5_hz: f64,
    /// Its quality factor.
    pub q5: f64,
    /// Upward step pole pair.
    pub f6_hz: f64,
    /// Its quality factor.
    pub q6: f64,
    /// Overall gain K.
    pub k: f64,
}

impl Weighting {
    /// Every weighting, in name order.
    pub const ALL: [Weighting; 7] = [
        Weighting::Wb,
        Weighting::Wc,
        Weighting::Wd,
        Weighting::We,
        Weighting::Wf,
        Weighting::Wj,
        Weighting::Wk,
    ];

    /// The name, e.g. `Wk`.
    pub fn name(self) -> &'static str {
        match self {
            Weighting::Wb => "Wb",
            Weighting::Wc => "Wc",
            Weighting::Wd => "Wd",
            Weighting::We => "We",
            Weighting::Wf => "Wf",
            Weighting::Wj => "Wj",
            Weighting::Wk => "Wk",
        }
    }

    /// The parameters (ISO 8041:2005).
    pub fn parameters(self) -> WeightingParameters {
        let inf = f64::INFINITY;
        let p = |f1_hz, f2_hz, f3_hz, f4_hz, q4, f5_hz, q5, f6_hz, q6, k| WeightingParameters {
            f1_hz,
            f2_hz,
            f3_hz,
            f4_hz,
            q4,
            f5_hz,
            q5,
            f6_hz,
            q6,
            k,
        };
        match self {
            Weighting::Wb => p(0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024),
            Weighting::Wc => p(0.4, 100.0, 8.0, 8.0, 0.63, inf, 1.0, inf, 1.0, 1.0),
            Weighting::Wd => p(0.4, 100.0, 2.0, 2.0, 0.63, inf, 1.0, inf, 1.0, 1.0),
            Weighting::We => p(0.4, 100.0, 1.0, 1.0, 0.63, inf, 1.0, inf, 1.0, 1.0),
            Weighting::Wf => p(0.08, 0.63, inf, 0.25, 0.86, 0.0625, 0.8, 0.1, 0.8, 1.0),
            Weighting::Wj => p(0.4, 100.0, inf, inf, 1.0, 3.75, 0.91, 5.32, 0.91, 1.0),
            Weighting::Wk => p(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0),
        }
    }

    /// The frequency range the weighting is specified for (ISO 2631-1 6.4:
    /// 0.5–80 Hz; 0.1–0.5 Hz for Wf), Hz.
    pub fn nominal_range_hz(self) -> (f64, f64) {
        match self {
            Weighting::Wf => (0.1, 0.5),
            _ => (0.5, 80.0),
        }
    }

    /// The lowest sample rate accepted, 4 f2 (see the module doc), Hz.
    pub fn min_sample_rate_hz(self) -> f64 {
        4.0 * self.parameters().f2_hz
    }

    /// The analog sections with their pre-warp frequencies (Hz), in
    /// filtering order: high-pass first (it removes any constant offset
    /// before the others see it), then low-pass, transition, step. The gain
    /// K is in the first section.
    pub fn analog_sections(self) -> Vec<(AnalogBiquad, f64)> {
        let p = self.parameters();
        let w = |f: f64| 2.0 * PI * f;
        let (w1, w2) = (w(p.f1_hz), w(p.f2_hz));
        let mut out = vec![
            (
                AnalogBiquad {
                    b: [p.k, 0.0, 0.0],
                    a: [1.0, SQRT_2 * w1, w1 * w1],
                },
                p.f1_hz,
            ),
            (
                AnalogBiquad {
                    b: [0.0, 0.0, w2 * w2],
                    a: [1.0, SQRT_2 * w2, w2 * w2],
                },
                p.f2_hz,
            ),
        ];
        if p.f4_hz.is_finite() {
            let (w3, w4) = (w(p.f3_hz), w(p.f4_hz));
            // 1/w3 is 0 for f3 = inf (Wf).
            out.push((
                AnalogBiquad {
                    b: [0.0, 1.0 / w3, 1.0],
                    a: [1.0 / (w4 * w4), 1.0 / (p.q4 * w4), 1.0],
                },
                p.f4_hz,
            ));
        }
        if p.f5_hz.is_finite() {
            let (w5, w6) = (w(p.f5_hz), w(p.f6_hz));
            let g = (w5 / w6).powi(2);
            out.push((
                AnalogBiquad {
                    b: [g / (w5 * w5), g / (p.q5 * w5), g],
                    a: [1.0 / (w6 * w6), 1.0 / (p.q6 * w6), 1.0],
                },
                (p.f5_hz * p.f6_hz).sqrt(),
            ));
        }
        out
    }

    /// The analog weighting factor `|H(j 2 pi f)|` at `freq_hz`.
    pub fn analog_magnitude(self, freq_hz: f64) -> f64 {
        self.analog_sections()
            .iter()
            .map(|(s, _)| s.response(freq_hz))
            .product::<Complex<f64>>()
            .norm()
    }

    /// The digital filter for sample rate `fs_hz`; a rate below
    /// [`min_sample_rate_hz`](Self::min_sample_rate_hz) is an error.
    pub fn design(self, fs_hz: f64) -> Result<WeightingFilter, ComfortError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(ComfortError::BadSampleRate(fs_hz));
        }
        let min_hz = self.min_sample_rate_hz();
        if fs_hz < min_hz {
            return Err(ComfortError::RateTooLow {
                weighting: self,
                fs_hz,
                f2_hz: self.parameters().f2_hz,
                min_hz,
            });
        }
        let sections = self
            .analog_sections()
            .iter()
            .map(|(s, f0)| s.bilinear(fs_hz, *f0))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(WeightingFilter {
            weighting: self,
            fs_hz,
            sections,
        })
    }
}

impl std::fmt::Display for Weighting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Weighting {
    type Err = ComfortError;

    /// `Wk`, `wk` or `WK`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Weighting::ALL
            .into_iter()
            .find(|w| w.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ComfortError::UnknownWeighting(s.to_string()))
    }
}

impl Serialize for Weighting {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// A weighting discretised for one sample rate.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightingFilter {
    weighting: Weighting,
    fs_hz: f64,
    sections: Vec<Biquad>,
}

impl WeightingFilter {
    /// The weighting.
    pub fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// The sample rate, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The digital sections, in filtering order.
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// The digital weighting factor `|H(e^{j 2 pi f / fs})|` at `freq_hz`.
    pub fn magnitude(&self, freq_hz: f64) -> f64 {
        self.sections
            .iter()
            .map(|s| s.response(freq_hz, self.fs_hz))
            .product::<Complex<f64>>()
            .norm()
    }

    /// The weighted copy of acceleration `x` (m/s²): causal, as an
    /// instrument filters, starting in the steady state of the first sample
    /// (so gravity or a sensor offset gives no start-up transient).
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        let mut y = x.to_vec();
        sosfilt_steady(&self.sections, &mut y);
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_case_insensitively_and_unknown_names_are_errors() {
        for w in Weighting::ALL {
            assert_eq!(w.name().parse::<Weighting>(), Ok(w));
            assert_eq!(w.name().to_lowercase().parse::<Weighting>(), Ok(w));
        }
        assert_eq!(
            "Wz".parse::<Weighting>(),
            Err(ComfortError::UnknownWeighting("Wz".into()))
        );
    }

    #[test]
    fn rate_below_four_f2_is_refused_naming_the_minimum() {
        let e = Weighting::Wk.design(399.0).unwrap_err();
        assert!(e.to_string().contains("at least 400 Hz"), "{e}");
        assert!(Weighting::Wk.design(400.0).is_ok());
        assert!(Weighting::Wf.design(2.52).is_ok());
        assert!(matches!(
            Weighting::Wf.design(2.0),
            Err(ComfortError::RateTooLow { .. })
        ));
    }

    #[test]
    fn a_constant_offset_weighs_to_zero() {
        let f = Weighting::Wk.design(500.0).unwrap();
        let y = f.apply(&[9.81; 2000]);
        assert!(y.iter().all(|v| v.abs() < 1e-9), "{:?}", &y[..4]);
    }
}
