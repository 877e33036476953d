//! Analog second-order sections and their bilinear transform with
//! pre-warping, for filters specified by an analog transfer function (the
//! ISO 2631-1 / ISO 8041 frequency weightings).

use super::{Biquad, DspError};
use realfft::num_complex::Complex;

/// An analog section `(b0 s^2 + b1 s + b2) / (a0 s^2 + a1 s + a2)`, `s` in
/// rad/s (a first-order section has `b0 = a0 = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalogBiquad {
    /// Numerator coefficients of `s^2, s, 1`.
    pub b: [f64; 3],
    /// Denominator coefficients of `s^2, s, 1`.
    pub a: [f64; 3],
}

impl AnalogBiquad {
    /// Complex response `H(j 2 pi f)` at `freq_hz`.
    pub fn response(&self, freq_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * freq_hz);
        let poly = |c: &[f64; 3]| (s * c[0] + c[1]) * s + c[2];
        poly(&self.b) / poly(&self.a)
    }

    /// The digital section at sample rate `fs_hz` by the bilinear transform
    /// `s = c (1 - z^-1) / (1 + z^-1)` with `c = w0 / tan(w0 / (2 fs))`,
    /// `w0 = 2 pi prewarp_hz`: the digital response at `f` equals the analog
    /// one at `prewarp_hz * tan(pi f / fs) / tan(pi prewarp_hz / fs)`, exact
    /// at `prewarp_hz` and at DC. `prewarp_hz` must lie strictly between 0
    /// and fs/2.
    pub fn bilinear(&self, fs_hz: f64, prewarp_hz: f64) -> Result<Biquad, DspError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(DspError::BadSampleRate(fs_hz));
        }
        let nyquist_hz = fs_hz / 2.0;
        if !(prewarp_hz.is_finite() && prewarp_hz > 0.0 && prewarp_hz < nyquist_hz) {
            return Err(DspError::BadCutoff {
                cutoff_hz: prewarp_hz,
                nyquist_hz,
            });
        }
        let w0 = 2.0 * std::f64::consts::PI * prewarp_hz;
        let c = w0 / (w0 / (2.0 * fs_hz)).tan();
        // (p0 s^2 + p1 s + p2) with s = c (1 - q) / (1 + q), times (1 + q)^2.
        let map = |p: &[f64; 3]| {
            let (p0, p1, p2) = (p[0] * c * c, p[1] * c, p[2]);
            [p0 + p1 + p2, 2.0 * (p2 - p0), p0 - p1 + p2]
        };
        let (b, a) = (map(&self.b), map(&self.a));
        Ok(Biquad {
            b: [b[0] / a[0], b[1] / a[0], b[2] / a[0]],
            a: [a[1] / a[0], a[2] / a[0]],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_matches_the_analog_response_at_the_prewarp_frequency_and_dc() {
        // A resonant section (2 Hz, Q 0.63, a zero at 2 Hz): the two
        // frequencies where the transform is exact by construction.
        let w = 2.0 * std::f64::consts::PI * 2.0;
        let h = AnalogBiquad {
            b: [0.0, 1.0 / w, 1.0],
            a: [1.0 / (w * w), 1.0 / (0.63 * w), 1.0],
        };
        let d = h.bilinear(500.0, 2.0).unwrap();
        for f in [0.0, 2.0] {
            let (ha, hd) = (h.response(f), d.response(f, 500.0));
            assert!((ha - hd).norm() < 1e-12, "{f} Hz: {ha} vs {hd}");
        }
        // Elsewhere it is the analog response at the warped frequency.
        let f = 100.0_f64;
        let warped = 2.0 * (std::f64::consts::PI * f / 500.0).tan()
            / (std::f64::consts::PI * 2.0 / 500.0).tan();
        assert!((h.response(warped) - d.response(f, 500.0)).norm() < 1e-12);
    }

    #[test]
    fn prewarp_at_or_above_nyquist_is_refused() {
        let h = AnalogBiquad {
            b: [0.0, 0.0, 1.0],
            a: [1.0, 1.0, 1.0],
        };
        assert!(matches!(
            h.bilinear(200.0, 100.0),
            Err(DspError::BadCutoff { .. })
        ));
    }
}
