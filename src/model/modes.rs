//! Resonances of a linear(ised) model: natural frequencies and damping
//! ratios from the eigenvalues of the state matrix, and the peaks of a
//! seat-to-site transmissibility.
//!
//! An eigenvalue pair `λ = −ζω ± jω√(1−ζ²)` of the state matrix `A` is a
//! mode of undamped natural frequency `ω = |λ|` and damping ratio
//! `ζ = −Re λ / |λ|`. Real eigenvalues are overdamped (non-oscillating)
//! motions and are listed as decay rates.

use super::{Model, ModelError, StateSpace};
use nalgebra::linalg::Schur;
use serde::Serialize;

/// One oscillating mode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mode {
    /// Undamped natural frequency `|λ| / 2π`, Hz.
    pub frequency_hz: f64,
    /// Damped natural frequency `Im λ / 2π`, Hz.
    pub damped_frequency_hz: f64,
    /// Damping ratio `−Re λ / |λ|`.
    pub damping_ratio: f64,
}

/// The eigen-structure of a state matrix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Modes {
    /// Oscillating modes (complex pairs), ascending in frequency.
    pub oscillating: Vec<Mode>,
    /// Decay rates `−λ` (1/s) of the real eigenvalues, ascending.
    pub overdamped_decay_rates: Vec<f64>,
}

/// A peak of a transmissibility.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TransmissibilityPeak {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Gain |H| there.
    pub gain: f64,
}

impl StateSpace {
    /// The modes of the state matrix. `None` when the real Schur
    /// decomposition does not converge (in 10 000 iterations).
    pub fn modes(&self) -> Option<Modes> {
        let schur = Schur::try_new(self.a.clone(), f64::EPSILON, 10_000)?;
        let mut oscillating = Vec::new();
        let mut overdamped_decay_rates = Vec::new();
        for l in schur.complex_eigenvalues().iter() {
            let w = l.norm();
            // A pair's imaginary part is exactly ± the same value; a real
            // eigenvalue has an imaginary part of zero (to rounding).
            if l.im.abs() > 1e-9 * w {
                if l.im > 0.0 {
                    oscillating.push(Mode {
                        frequency_hz: w / std::f64::consts::TAU,
                        damped_frequency_hz: l.im / std::f64::consts::TAU,
                        damping_ratio: -l.re / w,
                    });
                }
            } else {
                overdamped_decay_rates.push(-l.re);
            }
        }
        oscillating.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        overdamped_decay_rates.sort_by(f64::total_cmp);
        Some(Modes {
            oscillating,
            overdamped_decay_rates,
        })
    }
}

/// The maximum of a unimodal `f` on `[a, b]` by golden-section search to
/// 1e-9 (hand-written: eight lines, and the scalar searches of `argmin`
/// minimise over unbounded lines).
pub(super) fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    while b - a > 1e-9 {
        let (c, d) = (b - r * (b - a), a + r * (b - a));
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

/// |H| of site `s` at `f_hz` (NaN where the response is singular).
pub(super) fn site_gain(ss: &StateSpace, s: usize, f_hz: f64) -> f64 {
    ss.frequency_response(f_hz).map_or(f64::NAN, |h| h[s].0)
}

/// A 0.01 Hz (at least 3-point) scan of the gain of site `s` from `lo_hz`
/// to `hi_hz`: (frequencies, gains).
pub(super) fn gain_scan(ss: &StateSpace, s: usize, lo_hz: f64, hi_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let steps = (((hi_hz - lo_hz) / 0.01).ceil() as usize).max(2);
    let grid: Vec<f64> = (0..=steps)
        .map(|i| lo_hz + (hi_hz - lo_hz) * i as f64 / steps as f64)
        .collect();
    let g = grid.iter().map(|&f| site_gain(ss, s, f)).collect();
    (grid, g)
}

impl Model {
    /// The modes of the model (nonlinear elements linearised, delayed
    /// feedbacks left out) for the current parameter values.
    pub fn modes(&self) -> Result<Modes, ModelError> {
        self.state_space()?
            .modes()
            .ok_or_else(|| ModelError::BadValue {
                model: self.name.clone(),
                name: "state matrix".into(),
                value: f64::NAN,
                expected: "expected a state matrix whose eigenvalues converge",
            })
    }

    /// Every local maximum of the seat-to-`site` transmissibility strictly
    /// inside `lo_hz`–`hi_hz`, ascending in frequency: a 0.01 Hz scan, then
    /// golden-section refinement to 1e-9 Hz between the neighbours of each
    /// scan maximum. A gain rising (or falling) over the whole band has no
    /// peak.
    pub fn transmissibility_peaks(
        &self,
        site: &str,
        lo_hz: f64,
        hi_hz: f64,
    ) -> Result<Vec<TransmissibilityPeak>, ModelError> {
        let s = self.site_index(site)?;
        let ss = self.state_space()?;
        let gain = |f: f64| site_gain(&ss, s, f);
        let (grid, g) = gain_scan(&ss, s, lo_hz, hi_hz);
        let steps = grid.len() - 1;
        Ok((1..steps)
            .filter(|&i| g[i] > g[i - 1] && g[i] >= g[i + 1])
            .map(|i| {
                let f = golden_max(gain, grid[i - 1], grid[i + 1]);
                TransmissibilityPeak {
                    frequency_hz: f,
                    gain: gain(f),
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{DofKind, Node};
    use nalgebra::Complex;
    use std::f64::consts::TAU;

    /// A chain seat → m1 → m2 → … with links (k, c).
    fn chain(masses: &[f64], links: &[(f64, f64)]) -> Model {
        let mut m = Model::new("chain", "test");
        let mut prev = Node::Seat;
        for (i, (&mass, &(k, c))) in masses.iter().zip(links).enumerate() {
            let mc = m.add_param(&format!("m{i}"), mass, "kg", false);
            let d = m.add_dof(&format!("d{i}"), DofKind::Translation, mc);
            let kc = m.add_param(&format!("k{i}"), k, "N/m", true);
            let cc = m.add_param(&format!("c{i}"), c, "N·s/m", true);
            m.add_link(prev, d, kc, cc);
            m.add_site(&format!("s{i}"), d);
            prev = Node::Dof(d);
        }
        m
    }

    #[test]
    fn one_dof_mode_matches_the_analytic_frequency_and_damping_ratio() {
        let (m, k, c) = (56.8, 56_100.0, 840.0);
        let modes = chain(&[m], &[(k, c)]).modes().unwrap();
        let wn = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        assert_eq!(modes.oscillating.len(), 1);
        assert!(modes.overdamped_decay_rates.is_empty());
        let mode = &modes.oscillating[0];
        assert!((mode.frequency_hz - wn / TAU).abs() < 1e-10 * wn);
        assert!((mode.damping_ratio - zeta).abs() < 1e-12);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        assert!((mode.damped_frequency_hz - wd / TAU).abs() < 1e-10 * wn);
    }

    #[test]
    fn overdamped_one_dof_has_two_decay_rates_and_no_mode() {
        // Coermann's printed c1 = 3840 N·s/m: ζ = 1.08 with k = 56 100 N/m.
        let (m, k, c) = (56.8, 56_100.0, 3840.0);
        let modes = chain(&[m], &[(k, c)]).modes().unwrap();
        let wn = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        assert!(zeta > 1.0);
        assert!(modes.oscillating.is_empty());
        let want = [
            wn * (zeta - (zeta * zeta - 1.0).sqrt()),
            wn * (zeta + (zeta * zeta - 1.0).sqrt()),
        ];
        assert_eq!(modes.overdamped_decay_rates.len(), want.len(), "{modes:?}");
        for (g, w) in modes.overdamped_decay_rates.iter().zip(want) {
            assert!((g - w).abs() < 1e-9 * w, "{g} vs {w}");
        }
    }

    /// Undamped natural frequencies (rad/s) of the 2-DOF chain, closed form:
    /// ω² = ½ [a ∓ √(a² − 4 k1 k2 / (m1 m2))], a = (k1 + k2)/m1 + k2/m2.
    fn two_dof_omegas(m1: f64, m2: f64, k1: f64, k2: f64) -> [f64; 2] {
        let a = (k1 + k2) / m1 + k2 / m2;
        let d = (a * a - 4.0 * k1 * k2 / (m1 * m2)).sqrt();
        [(0.5 * (a - d)).sqrt(), (0.5 * (a + d)).sqrt()]
    }

    #[test]
    fn two_dof_modes_match_the_closed_form_with_stiffness_proportional_damping() {
        // The bump study's values (seed 000 Table 2, trunk 34.7 kg, head
        // 5.6 kg). With C = βK every mode keeps its undamped shape and has
        // ζ = β ω / 2.
        let (m1, m2, k1, k2) = (34.7, 5.6, 48_000.0, 23_000.0);
        let beta = 2e-3;
        let modes = chain(&[m1, m2], &[(k1, beta * k1), (k2, beta * k2)])
            .modes()
            .unwrap();
        assert_eq!(modes.oscillating.len(), 2);
        for (mode, w) in modes.oscillating.iter().zip(two_dof_omegas(m1, m2, k1, k2)) {
            assert!(
                (mode.frequency_hz - w / TAU).abs() < 1e-9 * w,
                "{mode:?} vs {} Hz",
                w / TAU
            );
            assert!((mode.damping_ratio - beta * w / 2.0).abs() < 1e-9);
        }
        // Undamped: purely imaginary eigenvalues, the same frequencies.
        let undamped = chain(&[m1, m2], &[(k1, 0.0), (k2, 0.0)]).modes().unwrap();
        assert_eq!(undamped.oscillating.len(), 2, "{undamped:?}");
        for (mode, w) in undamped
            .oscillating
            .iter()
            .zip(two_dof_omegas(m1, m2, k1, k2))
        {
            assert!((mode.frequency_hz - w / TAU).abs() < 1e-9 * w);
            assert!(mode.damping_ratio.abs() < 1e-9);
        }
    }

    #[test]
    fn one_dof_transmissibility_peak_matches_the_analytic_peak() {
        // |T|² = (1 + (2ζr)²) / ((1 − r²)² + (2ζr)²) peaks at
        // r² = (√(1 + 8ζ²) − 1) / (4ζ²).
        let (m, k, c): (f64, f64, f64) = (56.8, 56_100.0, 1500.0);
        let wn = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        let r = (((1.0 + 8.0 * zeta * zeta).sqrt() - 1.0) / (4.0 * zeta * zeta)).sqrt();
        let t = |r: f64| {
            let q = (2.0 * zeta * r).powi(2);
            ((1.0 + q) / ((1.0 - r * r).powi(2) + q)).sqrt()
        };
        let peaks = chain(&[m], &[(k, c)])
            .transmissibility_peaks("s0", 0.5, 20.0)
            .unwrap();
        assert_eq!(peaks.len(), 1, "{peaks:?}");
        let f = r * wn / TAU;
        assert!((peaks[0].frequency_hz - f).abs() < 1e-6, "{peaks:?} vs {f}");
        assert!((peaks[0].gain - t(r)).abs() < 1e-10 * t(r));
    }

    /// Seat-to-head transmissibility of the 2-DOF chain by Cramer's rule on
    /// (K + jωC − ω²M) X = (k1 + jωc1, 0)ᵀ: independent of the state space.
    fn two_dof_head_gain(m: [f64; 2], k: [f64; 2], c: [f64; 2], f_hz: f64) -> f64 {
        let w = TAU * f_hz;
        let z = |k: f64, c: f64| Complex::new(k, w * c);
        let (z1, z2) = (z(k[0], c[0]), z(k[1], c[1]));
        let a11 = z1 + z2 - m[0] * w * w;
        let a22 = z2 - m[1] * w * w;
        let det = a11 * a22 - z2 * z2;
        (z1 * z2 / det).norm()
    }

    #[test]
    fn two_dof_head_peaks_match_a_dense_analytic_sweep() {
        for (k, c) in [
            ([48_000.0, 23_000.0], [1482.0, 238.0]),
            ([48_000.0, 23_000.0], [370.5, 59.5]),
            ([30_000.0, 40_000.0], [200.0, 40.0]),
        ] {
            let m = [34.7, 5.6];
            let model = chain(&m, &[(k[0], c[0]), (k[1], c[1])]);
            let peaks = model.transmissibility_peaks("s1", 0.5, 20.0).unwrap();
            // Sweep at 1e-4 Hz; its local maxima.
            let n = 195_000;
            let f: Vec<f64> = (0..=n).map(|i| 0.5 + 19.5 * i as f64 / n as f64).collect();
            let g: Vec<f64> = f.iter().map(|&x| two_dof_head_gain(m, k, c, x)).collect();
            let want: Vec<(f64, f64)> = (1..n)
                .filter(|&i| g[i] > g[i - 1] && g[i] >= g[i + 1])
                .map(|i| (f[i], g[i]))
                .collect();
            assert!(!want.is_empty());
            assert_eq!(peaks.len(), want.len(), "{peaks:?} vs {want:?}");
            for (p, (wf, wg)) in peaks.iter().zip(&want) {
                assert!((p.frequency_hz - wf).abs() < 1e-4, "{p:?} vs {wf}");
                assert!((p.gain - wg).abs() < 1e-6 * wg, "{p:?} vs {wg}");
            }
        }
    }
}
