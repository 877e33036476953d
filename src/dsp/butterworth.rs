//! Digital Butterworth low-pass (bilinear transform with tan pre-warp) as
//! second-order sections, and zero-phase `filtfilt` with scipy's default edge
//! handling.
//!
//! The bump study (seed 000) filtered with a 2nd-order 15 Hz Butterworth at
//! 1 kHz in MATLAB; [`ButterworthSpec::default`] is that filter.
//!
//! Hand-written rather than taken from a crate (shared/notes/CRATES.md): the
//! `butterworth` crate pads the ends like MATLAB (6 samples) and differs from
//! scipy by 0.1 at the ends; `sci-rs` matches but pulls in a second nalgebra
//! and much else. The design is kept as second-order sections because the
//! expanded (b, a) polynomial loses accuracy at high order and low cut-off
//! (scipy's own `filtfilt(b, a)` is off by 80 % for order 8 at 2 Hz / 1 kHz;
//! see tests/fixtures/make_butterworth.py).

use super::DspError;
use realfft::num_complex::Complex;

/// What to design: order and cut-off, independent of the sample rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ButterworthSpec {
    /// Filter order (number of poles), >= 1. A zero-phase pass doubles it.
    pub order: usize,
    /// -3 dB frequency of one pass, Hz.
    pub cutoff_hz: f64,
}

impl Default for ButterworthSpec {
    /// The bump study's filter: 2nd order, 15 Hz (seed 000, section III).
    fn default() -> Self {
        ButterworthSpec {
            order: 2,
            cutoff_hz: 15.0,
        }
    }
}

impl ButterworthSpec {
    /// Designs the filter for sample rate `fs_hz`.
    pub fn design(&self, fs_hz: f64) -> Result<Butterworth, DspError> {
        Butterworth::lowpass(self.order, self.cutoff_hz, fs_hz)
    }
}

/// One second-order section `b0 + b1 z^-1 + b2 z^-2 / (1 + a1 z^-1 + a2 z^-2)`
/// (a first-order section has `b2 = a2 = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients.
    pub b: [f64; 3],
    /// Denominator coefficients `a1, a2` (`a0 = 1`).
    pub a: [f64; 2],
}

impl Biquad {
    /// Complex frequency response `H(e^{j 2 pi f / fs})` at `freq_hz`.
    pub fn response(&self, freq_hz: f64, fs_hz: f64) -> Complex<f64> {
        let z1 = Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * freq_hz / fs_hz);
        let z2 = z1 * z1;
        let num = self.b[0] + z1 * self.b[1] + z2 * self.b[2];
        let den = 1.0 + z1 * self.a[0] + z2 * self.a[1];
        num / den
    }

    /// Transposed-direct-form-II state that makes the output constant for a
    /// constant input of 1 (scipy's `lfilter_zi`).
    fn steady_state(&self) -> [f64; 2] {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let gain = (b0 + b1 + b2) / (1.0 + a1 + a2);
        [gain - b0, b2 - a2 * gain]
    }

    /// DC gain `sum(b) / sum(a)`.
    fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// Filters `x` in place in the given direction, starting from state `z`
    /// (transposed direct form II, as scipy's `sosfilt`).
    fn run(&self, x: &mut [f64], z: [f64; 2], backward: bool) {
        if backward {
            self.run_iter(x.iter_mut().rev(), z);
        } else {
            self.run_iter(x.iter_mut(), z);
        }
    }

    /// The recurrence over `samples`; the state lives in locals so it stays
    /// in registers.
    #[inline(always)]
    fn run_iter<'a>(&self, samples: impl Iterator<Item = &'a mut f64>, z: [f64; 2]) {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let [mut z0, mut z1] = z;
        for v in samples {
            let u = *v;
            let y = b0 * u + z0;
            z0 = b1 * u - a1 * y + z1;
            z1 = b2 * u - a2 * y;
            *v = y;
        }
    }
}

/// A designed digital Butterworth low-pass (or high-pass), as second-order sections.
#[derive(Clone, Debug, PartialEq)]
pub struct Butterworth {
    spec: ButterworthSpec,
    fs_hz: f64,
    sections: Vec<Biquad>,
}

impl Butterworth {
    /// Designs an order-`order` low-pass with -3 dB point `cutoff_hz` at
    /// sample rate `fs_hz`, like scipy's `butter(order, cutoff_hz, fs=fs_hz)`.
    ///
    /// Analog poles `s_k` on the unit circle are pre-warped by
    /// `t = tan(pi fc / fs)` and mapped by the bilinear transform
    /// `z = (1 + s t) / (1 - s t)`; all zeros are at `z = -1`. Section
    /// coefficients use closed forms in `t` (no `1 - z` cancellation near DC),
    /// each section scaled to unit DC gain. Sections are ordered by pole
    /// radius, the pair nearest the unit circle last (as scipy's `zpk2sos`).
    pub fn lowpass(order: usize, cutoff_hz: f64, fs_hz: f64) -> Result<Self, DspError> {
        if order == 0 {
            return Err(DspError::ZeroOrder(order));
        }
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(DspError::BadSampleRate(fs_hz));
        }
        let nyquist_hz = fs_hz / 2.0;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist_hz) {
            return Err(DspError::BadCutoff {
                cutoff_hz,
                nyquist_hz,
            });
        }
        let t = (std::f64::consts::PI * cutoff_hz / fs_hz).tan();
        let n = order as f64;
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        if order % 2 == 1 {
            // Real pole s = -1: z = (1 - t) / (1 + t).
            let a1 = -(1.0 - t) / (1.0 + t);
            let g = (1.0 + a1) / 2.0;
            sections.push(Biquad {
                b: [g, g, 0.0],
                a: [a1, 0.0],
            });
        }
        // Pole pairs s_k = exp(i pi (2k + N + 1) / 2N), k = 0 .. N/2; k = 0 is
        // nearest the imaginary axis (and the unit circle after mapping).
        for k in (0..order / 2).rev() {
            let re = (std::f64::consts::PI * (2.0 * k as f64 + n + 1.0) / (2.0 * n)).cos();
            let d = 1.0 - 2.0 * t * re + t * t;
            let a1 = -2.0 * (1.0 - t * t) / d;
            let a2 = (1.0 + 2.0 * t * re + t * t) / d;
            // Gain from the stored a's makes the section's DC gain 1 to rounding.
            let g = (1.0 + a1 + a2) / 4.0;
            sections.push(Biquad {
                b: [g, 2.0 * g, g],
                a: [a1, a2],
            });
        }
        Ok(Butterworth {
            spec: ButterworthSpec { order, cutoff_hz },
            fs_hz,
            sections,
        })
    }

    /// Designs an order-`order` high-pass with -3 dB point `cutoff_hz` at
    /// sample rate `fs_hz`, like scipy's
    /// `butter(order, cutoff_hz, 'highpass', fs=fs_hz)`: the low-pass's poles
    /// (the map `s -> 1/s` takes the Butterworth poles onto themselves), all
    /// zeros at `z = 1`, each section scaled to unit gain at Nyquist.
    pub fn highpass(order: usize, cutoff_hz: f64, fs_hz: f64) -> Result<Self, DspError> {
        let mut filter = Self::lowpass(order, cutoff_hz, fs_hz)?;
        for s in &mut filter.sections {
            let [a1, a2] = s.a;
            // The low-pass's first-order section is the one without a z^-2 term.
            s.b = if s.b[2] == 0.0 {
                let g = (1.0 - a1) / 2.0;
                [g, -g, 0.0]
            } else {
                let g = (1.0 - a1 + a2) / 4.0;
                [g, -2.0 * g, g]
            };
        }
        Ok(filter)
    }

    /// Order and cut-off (of a low-pass or a high-pass alike).
    pub fn spec(&self) -> ButterworthSpec {
        self.spec
    }

    /// Sample rate the filter was designed for, Hz.
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The second-order sections, in filtering order.
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// The transfer function expanded to `(b, a)`, highest power of `z^-1`
    /// last, `a[0] = 1` (MATLAB/scipy `butter` output). For reporting and
    /// comparison only: filtering uses the sections.
    pub fn ba(&self) -> (Vec<f64>, Vec<f64>) {
        let mut b = vec![1.0];
        let mut a = vec![1.0];
        for s in &self.sections {
            b = poly_mul(&b, &s.b);
            a = poly_mul(&a, &[1.0, s.a[0], s.a[1]]);
        }
        b.truncate(self.spec.order + 1);
        a.truncate(self.spec.order + 1);
        (b, a)
    }

    /// Odd-extension length on each side, scipy's default
    /// `3 * max(len(a), len(b)) = 3 * (order + 1)`. For a Butterworth
    /// low-pass this equals `sosfiltfilt`'s default
    /// `3 * (2 * n_sections + 1 - n_trailing_zero_coefficients)`.
    pub fn padlen(&self) -> usize {
        3 * (self.spec.order + 1)
    }

    /// Zero-phase filtering in place (scipy `sosfiltfilt` / `filtfilt` with
    /// defaults): odd extension of [`padlen`](Self::padlen) samples at each
    /// end, forward pass from the steady state of the first extended sample,
    /// backward pass from the steady state of the last forward output, crop.
    /// `work` is resized as needed and can be reused across calls.
    pub fn filtfilt_inplace(&self, x: &mut [f64], work: &mut Vec<f64>) -> Result<(), DspError> {
        let n = x.len();
        let pad = self.padlen();
        if n <= pad {
            return Err(DspError::TooShortForFilter {
                len: n,
                padlen: pad,
            });
        }
        work.clear();
        work.reserve(n + 2 * pad);
        let (first, last) = (x[0], x[n - 1]);
        work.extend(x[1..=pad].iter().rev().map(|&v| 2.0 * first - v));
        work.extend_from_slice(x);
        work.extend(x[n - 1 - pad..n - 1].iter().rev().map(|&v| 2.0 * last - v));

        for backward in [false, true] {
            run_sections(&self.sections, work, backward);
        }
        x.copy_from_slice(&work[pad..pad + n]);
        Ok(())
    }

    /// [`filtfilt_inplace`](Self::filtfilt_inplace) from `x` into `out`
    /// (same length).
    pub fn filtfilt_into(
        &self,
        x: &[f64],
        out: &mut [f64],
        work: &mut Vec<f64>,
    ) -> Result<(), DspError> {
        if out.len() != x.len() {
            return Err(DspError::LengthMismatch {
                what: "filtfilt output",
                expected: x.len(),
                found: out.len(),
            });
        }
        out.copy_from_slice(x);
        self.filtfilt_inplace(out, work)
    }

    /// Zero-phase filtered copy of `x`.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>, DspError> {
        let mut out = x.to_vec();
        self.filtfilt_inplace(&mut out, &mut Vec::new())?;
        Ok(out)
    }
}

/// Runs `sections` over `x` in place in one direction, each section starting
/// in the steady state of the DC level reaching it through the earlier ones
/// (scipy's `sosfilt_zi` scaled by the first sample in that direction).
fn run_sections(sections: &[Biquad], x: &mut [f64], backward: bool) {
    let Some(&first) = (if backward { x.last() } else { x.first() }) else {
        return;
    };
    let mut level = first;
    for s in sections {
        let zi = s.steady_state();
        s.run(x, [zi[0] * level, zi[1] * level], backward);
        level *= s.dc_gain();
    }
}

/// Causal filtering in place through `sections` in order (scipy
/// `sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])`): the filter starts as if the
/// signal had held its first value for ever, so a constant offset gives no
/// start-up transient.
pub fn sosfilt_steady(sections: &[Biquad], x: &mut [f64]) {
    run_sections(sections, x, false);
}

/// Product of two polynomials in `z^-1`.
fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for (i, &pi) in p.iter().enumerate() {
        for (j, &qj) in q.iter().enumerate() {
            r[i + j] += pi * qj;
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn magnitude_at(f: &Butterworth, freq_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * freq_hz / f.fs_hz();
        let (c, s) = (w.cos(), w.sin());
        let (c2, s2) = ((2.0 * w).cos(), (2.0 * w).sin());
        f.sections()
            .iter()
            .map(|q| {
                let nr = q.b[0] + q.b[1] * c + q.b[2] * c2;
                let ni = -q.b[1] * s - q.b[2] * s2;
                let dr = 1.0 + q.a[0] * c + q.a[1] * c2;
                let di = -q.a[0] * s - q.a[1] * s2;
                ((nr * nr + ni * ni) / (dr * dr + di * di)).sqrt()
            })
            .product()
    }

    #[test]
    fn magnitude_is_butterworth_at_prewarped_frequencies() {
        // |H(e^jw)|^2 = 1 / (1 + (tan(w/2) / tan(wc/2))^(2N)) exactly for the
        // bilinear Butterworth, an independent closed form. 1e-10: evaluating
        // 1 + a1 cos w + a2 cos 2w near DC at a low cut-off cancels digits.
        for (order, fc, fs) in [(2, 15.0, 1000.0), (5, 40.0, 500.0), (8, 2.0, 1000.0)] {
            let f = Butterworth::lowpass(order, fc, fs).unwrap();
            let tc = (std::f64::consts::PI * fc / fs).tan();
            for freq in [0.0, fc / 3.0, fc, 2.0 * fc, 0.4 * fs] {
                let r = (std::f64::consts::PI * freq / fs).tan() / tc;
                let expect = 1.0 / (1.0 + r.powi(2 * order as i32)).sqrt();
                let got = magnitude_at(&f, freq);
                assert!(
                    (got - expect).abs() < 1e-10 * expect.max(1e-3),
                    "order {order} fc {fc}: |H({freq})| = {got}, expected {expect}"
                );
            }
        }
    }

    #[test]
    fn highpass_magnitude_is_butterworth_at_prewarped_frequencies() {
        // |H(e^jw)|^2 = 1 / (1 + (tan(wc/2) / tan(w/2))^(2N)) for the bilinear
        // high-pass (the same closed form with the ratio inverted); 0 at DC.
        for (order, fc, fs) in [(2, 0.2, 62.5), (3, 1.0, 512.0), (4, 10.0, 1000.0)] {
            let f = Butterworth::highpass(order, fc, fs).unwrap();
            let tc = (std::f64::consts::PI * fc / fs).tan();
            assert!(magnitude_at(&f, 0.0) < 1e-12, "order {order}: DC passes");
            for freq in [fc / 3.0, fc, 2.0 * fc, 0.4 * fs] {
                let r = tc / (std::f64::consts::PI * freq / fs).tan();
                let expect = 1.0 / (1.0 + r.powi(2 * order as i32)).sqrt();
                let got = magnitude_at(&f, freq);
                assert!(
                    (got - expect).abs() < 1e-9 * expect.max(1e-3),
                    "order {order} fc {fc}: |H({freq})| = {got}, expected {expect}"
                );
            }
        }
    }

    #[test]
    fn rejects_bad_design_parameters() {
        assert_eq!(
            Butterworth::lowpass(0, 15.0, 1000.0),
            Err(DspError::ZeroOrder(0))
        );
        assert!(matches!(
            Butterworth::lowpass(2, 500.0, 1000.0),
            Err(DspError::BadCutoff { .. })
        ));
        assert!(matches!(
            Butterworth::lowpass(2, 15.0, f64::NAN),
            Err(DspError::BadSampleRate(_))
        ));
    }

    #[test]
    fn short_signal_is_an_error_naming_padlen() {
        let f = ButterworthSpec::default().design(1000.0).unwrap();
        assert_eq!(
            f.filtfilt(&[1.0; 9]),
            Err(DspError::TooShortForFilter { len: 9, padlen: 9 })
        );
        assert!(f.filtfilt(&[1.0; 10]).is_ok());
    }

    proptest! {
        #[test]
        fn filtfilt_of_a_constant_is_the_constant(
            order in 1usize..=8,
            fc_frac in 0.001f64..0.45,
            level in -1e3f64..1e3,
            n in 30usize..300,
        ) {
            let f = Butterworth::lowpass(order, fc_frac * 1000.0, 1000.0).unwrap();
            let y = f.filtfilt(&vec![level; n]).unwrap();
            for v in y {
                prop_assert!((v - level).abs() <= 1e-9 * level.abs().max(1.0), "{} vs {}", v, level);
            }
        }

        #[test]
        fn filtfilt_is_affine(
            xs in proptest::collection::vec(-10.0f64..10.0, 40..200),
            offset in -100.0f64..100.0,
            gain in -5.0f64..5.0,
        ) {
            // The odd extension and the steady-state start are affine in x, so
            // filtfilt(offset + gain x) = offset + gain filtfilt(x).
            let f = ButterworthSpec::default().design(1000.0).unwrap();
            let y = f.filtfilt(&xs).unwrap();
            let moved: Vec<f64> = xs.iter().map(|v| offset + gain * v).collect();
            let ym = f.filtfilt(&moved).unwrap();
            let scale = 10.0 * gain.abs() + offset.abs() + 1.0;
            for (a, b) in y.iter().zip(&ym) {
                prop_assert!((offset + gain * a - b).abs() < 1e-11 * scale);
            }
        }
    }
}
