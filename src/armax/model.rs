//! The ARMAX model structure (orders, polynomials) and its time-domain recursions.

use super::bode::{linear_frequencies, BodeData};
use super::data::check_finite;
use super::{ArmaxData, ArmaxError};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Model orders in MATLAB's `[na nb nc nk]` sense.
///
/// `A(q) = 1 + a1 q^-1 + … + a_na q^-na`, `B(q) = b1 + b2 q^-1 + … + b_nb q^-(nb-1)` acting on
/// `u(t - nk)`, `C(q) = 1 + c1 q^-1 + … + c_nc q^-nc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Orders {
    /// Number of poles (A coefficients after the leading 1).
    pub na: usize,
    /// Number of B coefficients.
    pub nb: usize,
    /// Number of C coefficients after the leading 1.
    pub nc: usize,
    /// Input delay in samples (0 = direct feed-through).
    pub nk: usize,
}

impl Orders {
    /// Number of estimated parameters `na + nb + nc`.
    pub fn parameters(&self) -> usize {
        self.na + self.nb + self.nc
    }

    /// Samples at the start of each trial that only feed regressors:
    /// `max(na, nb + nk - 1, nc)` (the first prediction error is at this index).
    ///
    /// `nc` is included so that the criterion matches SIPPY's and is fixed by the orders alone.
    pub fn initial_samples(&self) -> usize {
        let nb_span = if self.nb > 0 {
            self.nb + self.nk - 1
        } else {
            0
        };
        self.na.max(self.nc).max(nb_span)
    }
}

impl fmt::Display for Orders {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{} {} {} {}]", self.na, self.nb, self.nc, self.nk)
    }
}

/// ARMAX polynomials `A(q) y(t) = B(q) u(t - nk) + C(q) e(t)`, leading ones of A and C omitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmaxModel {
    /// `[a1, …, a_na]`.
    pub a: Vec<f64>,
    /// `[b1, …, b_nb]` (b1 multiplies `u(t - nk)`).
    pub b: Vec<f64>,
    /// `[c1, …, c_nc]`.
    pub c: Vec<f64>,
    /// Input delay in samples.
    pub nk: usize,
}

impl ArmaxModel {
    /// The model's orders.
    pub fn orders(&self) -> Orders {
        Orders {
            na: self.a.len(),
            nb: self.b.len(),
            nc: self.c.len(),
            nk: self.nk,
        }
    }

    /// Noise-free simulation `y = B/A u(t - nk)` from zero initial conditions.
    pub fn simulate(&self, u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; u.len()];
        for t in 0..u.len() {
            y[t] = self.input_term(u, t) - self.ar_term(&y, t);
        }
        y
    }

    /// Simulation with innovations `e`: `y = (B u(t - nk) + C e) / A`, zero initial conditions.
    ///
    /// Errors if `e` and `u` differ in length or hold non-finite values.
    pub fn simulate_with_noise(&self, u: &[f64], e: &[f64]) -> Result<Vec<f64>, ArmaxError> {
        if e.len() != u.len() {
            return Err(ArmaxError::LengthMismatch {
                u_len: u.len(),
                y_len: e.len(),
            });
        }
        check_finite("u", u)?;
        check_finite("e", e)?;
        let mut y = vec![0.0; u.len()];
        for t in 0..u.len() {
            let ma: f64 = e[t]
                + (1..=self.c.len().min(t))
                    .map(|k| self.c[k - 1] * e[t - k])
                    .sum::<f64>();
            y[t] = self.input_term(u, t) + ma - self.ar_term(&y, t);
        }
        Ok(y)
    }

    /// One-step-ahead prediction errors of one trial: `C e = A y − B u(t − nk)` for `t >= start`,
    /// `e = 0` before; samples before the trial count as zero (`start = 0` is MATLAB's zero
    /// initial condition, `fit` uses `start >= initial_samples()`).
    pub fn residuals(&self, data: &ArmaxData, start: usize) -> Vec<f64> {
        let mut e = vec![0.0; data.len()];
        prediction_errors(self, data.y(), data.u(), start, &mut e);
        e
    }

    /// One-step-ahead predictions `ŷ(t | t-1) = y(t) - e(t)`; samples before `start` are the data.
    pub fn predict(&self, data: &ArmaxData, start: usize) -> Vec<f64> {
        let e = self.residuals(data, start);
        data.y().iter().zip(&e).map(|(y, e)| y - e).collect()
    }

    /// Frequency response of `z^-nk B(z) / A(z)` (the seat-to-head transmissibility when `u` is
    /// seat and `y` head acceleration) at `n_points` frequencies from 0 to the Nyquist frequency.
    ///
    /// Errors unless `fs_hz` is finite and positive and `n_points >= 2`.
    pub fn bode(&self, fs_hz: f64, n_points: usize) -> Result<BodeData, ArmaxError> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(ArmaxError::InvalidOption {
                name: "fs_hz",
                value: fs_hz.to_string(),
                expected: "a finite sampling frequency > 0 Hz",
            });
        }
        if n_points < 2 {
            return Err(ArmaxError::InvalidOption {
                name: "n_points",
                value: n_points.to_string(),
                expected: "at least 2 frequencies",
            });
        }
        let freq_hz = linear_frequencies(fs_hz / 2.0, n_points);
        Ok(BodeData::from_fn(freq_hz, |f| {
            let w = 2.0 * std::f64::consts::PI * f / fs_hz;
            // z^-1 = e^{-jw}; polynomials in z^-1 evaluated by Horner.
            let zinv = Complex::from_polar(1.0, -w);
            let horner = |lead: f64, coeffs: &[f64]| {
                coeffs
                    .iter()
                    .rev()
                    .fold(Complex::new(0.0, 0.0), |acc, &c| (acc + c) * zinv)
                    + lead
            };
            let a = horner(1.0, &self.a);
            let b = if self.b.is_empty() {
                Complex::new(0.0, 0.0)
            } else {
                horner(self.b[0], &self.b[1..])
            };
            b * zinv.powi(self.nk as i32) / a
        }))
    }

    /// `Σ b_j u(t - nk - j + 1)` over the samples that exist.
    fn input_term(&self, u: &[f64], t: usize) -> f64 {
        self.b
            .iter()
            .enumerate()
            .filter_map(|(j, b)| t.checked_sub(self.nk + j).map(|s| b * u[s]))
            .sum()
    }

    /// `Σ a_i y(t - i)` over the samples that exist.
    fn ar_term(&self, y: &[f64], t: usize) -> f64 {
        (1..=self.a.len().min(t))
            .map(|i| self.a[i - 1] * y[t - i])
            .sum()
    }
}

/// Prediction errors `C(q) e(t) = A(q) y(t) - B(q) u(t - nk)` for `t >= start`, with `e(t) = 0`
/// before `start` (MATLAB's zero initial condition on the residual recursion).
///
/// Samples before the trial's start count as zero, so `start = 0` inverts
/// [`ArmaxModel::simulate_with_noise`] exactly; `e` has the trial's length.
pub(crate) fn prediction_errors(
    model: &ArmaxModel,
    y: &[f64],
    u: &[f64],
    start: usize,
    e: &mut [f64],
) {
    let lead = start.min(e.len());
    e[..lead].fill(0.0);
    // From here on every lag exists: the sums run over slices (no per-lag checks), in the
    // same order as `ar_term` and `input_term`.
    let full = model
        .a
        .len()
        .max(model.nk + model.b.len().saturating_sub(1))
        .max(start);
    for t in start..y.len() {
        let mut v = if t >= full {
            let ar: f64 = model
                .a
                .iter()
                .zip(y[t - model.a.len()..t].iter().rev())
                .map(|(a, y)| a * y)
                .sum();
            let input: f64 = model
                .b
                .iter()
                .zip(
                    u[t + 1 - model.nk - model.b.len()..=t - model.nk]
                        .iter()
                        .rev(),
                )
                .map(|(b, u)| b * u)
                .sum();
            y[t] + ar - input
        } else {
            y[t] + model.ar_term(y, t) - model.input_term(u, t)
        };
        for (k, c) in model.c.iter().enumerate().take(t) {
            v -= c * e[t - k - 1];
        }
        e[t] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ArmaxModel {
        ArmaxModel {
            a: vec![-0.5],
            b: vec![2.0, 1.0],
            c: vec![0.3],
            nk: 1,
        }
    }

    #[test]
    fn simulation_by_hand() {
        // y(t) = 0.5 y(t-1) + 2 u(t-1) + u(t-2), unit impulse at t = 0.
        let y = model().simulate(&[1.0, 0.0, 0.0, 0.0]);
        assert_eq!(y, vec![0.0, 2.0, 2.0, 1.0]);
    }

    #[test]
    fn residuals_recover_the_innovations() {
        let m = model();
        let u: Vec<f64> = (0..50).map(|t| ((t * 7 % 11) as f64) - 5.0).collect();
        let e: Vec<f64> = (0..50).map(|t| ((t * 5 % 13) as f64) * 0.1 - 0.6).collect();
        let y = m.simulate_with_noise(&u, &e).unwrap();
        let data = ArmaxData::from_channels(u, y).unwrap();
        let start = m.orders().initial_samples();
        assert_eq!(start, 2);
        // With zero initial residuals the error decays as (-c1)^t from the true innovations.
        let r = m.residuals(&data, start);
        let gap = (r[start] - e[start]).abs();
        assert!(gap > 0.0);
        for t in start..50 {
            let bound = gap * 0.3f64.powi((t - start) as i32) + 1e-12;
            assert!((r[t] - e[t]).abs() <= bound, "t = {t}");
        }
    }

    #[test]
    fn residuals_from_zero_invert_the_noisy_simulation() {
        let m = model();
        let u: Vec<f64> = (0..30).map(|t| ((t * 3 % 7) as f64) - 3.0).collect();
        let e: Vec<f64> = (0..30).map(|t| ((t * 5 % 9) as f64) * 0.2 - 0.8).collect();
        let y = m.simulate_with_noise(&u, &e).unwrap();
        let r = m.residuals(&ArmaxData::from_channels(u, y).unwrap(), 0);
        for (a, b) in r.iter().zip(&e) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn discrete_first_order_bode_matches_analytic() {
        // H = 0.5 z^-1 / (1 - 0.8 z^-1): |H| = 0.5 / sqrt(1 - 1.6 cos w + 0.64), fs = 10 Hz.
        let m = ArmaxModel {
            a: vec![-0.8],
            b: vec![0.5],
            c: vec![],
            nk: 1,
        };
        let bode = m.bode(10.0, 6).unwrap();
        assert_eq!(bode.freq_hz, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        for (f, (mag, ph)) in bode
            .freq_hz
            .iter()
            .zip(bode.magnitude.iter().zip(&bode.phase_deg))
        {
            let w = 2.0 * std::f64::consts::PI * f / 10.0;
            let expect = 0.5 / (1.0 - 1.6 * w.cos() + 0.64).sqrt();
            // arg = -w - atan2(0.8 sin w, 1 - 0.8 cos w)
            let phase = (-w - (0.8 * w.sin()).atan2(1.0 - 0.8 * w.cos())).to_degrees();
            assert!((mag - expect).abs() < 1e-14, "f = {f}");
            assert!((ph - phase).abs() < 1e-10, "f = {f}: {ph} vs {phase}");
        }
        assert_eq!(bode.peak().unwrap().freq_hz, 0.0);
        assert!(m.bode(0.0, 10).is_err() && m.bode(10.0, 1).is_err());
    }

    #[test]
    fn initial_samples_matches_definition() {
        let o = |na, nb, nc, nk| Orders { na, nb, nc, nk };
        assert_eq!(o(8, 8, 3, 2).initial_samples(), 9);
        assert_eq!(o(2, 2, 4, 0).initial_samples(), 4);
        assert_eq!(o(0, 0, 2, 5).initial_samples(), 2);
        assert_eq!(o(2, 1, 0, 0).initial_samples(), 2);
    }
}
