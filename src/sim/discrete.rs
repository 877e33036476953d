//! Exact discretisation of a linear model for a sample rate.
//!
//! The input is held *first-order* (linear between samples, "triangle
//! hold") rather than zero-order: the seat acceleration is a sampled
//! continuous signal, and a zero-order hold would delay the response by
//! half a sample (0.9° of phase at 5 Hz and 1 kHz) and distort it at the
//! 62.5 Hz rate of seed 003. With FOH the recurrence is exact for
//! piecewise-linear input:
//! `x[k+1] = Φ x[k] + (Γa − Γb) u[k] + Γb u[k+1]`, with `Φ = e^{AT}`,
//! `Γa = ∫₀ᵀ e^{As} ds B` and `Γb = (1/T) ∫₀ᵀ e^{A(T−τ)} τ dτ B`, all read off
//! one matrix exponential of the block matrix `[[AT, BT, 0], [0, 0, 1], [0, 0, 0]]`
//! (nalgebra's Padé scaling-and-squaring `exp`, accurate to 3e-16 here per
//! shared/notes/CRATES.md).
//!
//! The recurrence runs on the shifted state `w[k] = x[k] − Γb u[k]`:
//! `w[k+1] = Φ w[k] + h u[k]` with `h = Φ Γb + Γa − Γb`, and
//! `y[k] = Cy w[k] + d u[k]` with `d = Cy Γb`, from `w[0] = −Γb u[0]` (rest).
//! The same outputs with one input term per state instead of two, and no
//! look-ahead at `u[k+1]`: the grid search's kernel does 40 instead of 42
//! vector operations per sample of the 2-DOF model.

use super::SimError;
use crate::model::{Model, StateSpace};
use nalgebra::{DMatrix, DVector};

/// Matrix exponential; the small sizes of the 1- to 4-DOF models go
/// through nalgebra's stack-allocated matrices (the same Padé algorithm),
/// which is several times faster for the grid search's per-point
/// discretisation.
fn exp(m: DMatrix<f64>) -> DMatrix<f64> {
    macro_rules! fixed {
        ($d:literal) => {{
            let s = nalgebra::SMatrix::<f64, $d, $d>::from_iterator(m.iter().copied()).exp();
            DMatrix::from_iterator($d, $d, s.iter().copied())
        }};
    }
    match m.nrows() {
        4 => fixed!(4),
        6 => fixed!(6),
        8 => fixed!(8),
        10 => fixed!(10),
        _ => m.exp(),
    }
}

/// A linear model discretised for one sample period, in the shifted state
/// `w[k] = x[k] − Γb u[k]` (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Discrete {
    /// State transition Φ (2n × 2n).
    pub phi: DMatrix<f64>,
    /// Input vector of the shifted recurrence, `Φ Γb + Γa − Γb`.
    pub h: DVector<f64>,
    /// The shift `Γb`; the shifted state starts at `−Γb u[0]`.
    pub g1: DVector<f64>,
    /// Output matrix (sites × 2n), absolute site accelerations.
    pub cy: DMatrix<f64>,
    /// Input feed-through of the shifted outputs, `Cy Γb` (one per site).
    pub d: DVector<f64>,
}

impl Discrete {
    /// Discretises `model` with parameter vector `values` for period `dt` s.
    /// Nonlinear elements are taken at their small-deflection values.
    pub fn new(model: &Model, values: &[f64], dt: f64) -> Result<Self, SimError> {
        let ss = super::matrices(model, values)?
            .state_space()
            .ok_or_else(|| SimError::SingularMass(model.name.clone()))?;
        Ok(Self::from_state_space(&ss, dt))
    }

    /// Discretises a continuous state-space model for period `dt` s.
    pub fn from_state_space(ss: &StateSpace, dt: f64) -> Self {
        let n = ss.a.nrows();
        let mut big = DMatrix::zeros(n + 2, n + 2);
        big.view_mut((0, 0), (n, n)).copy_from(&(&ss.a * dt));
        big.view_mut((0, n), (n, 1)).copy_from(&(&ss.b * dt));
        big[(n, n + 1)] = 1.0;
        let e = exp(big);
        let phi = e.view((0, 0), (n, n)).into_owned();
        let ga: DVector<f64> = e.view((0, n), (n, 1)).column(0).into_owned();
        let gb: DVector<f64> = e.view((0, n + 1), (n, 1)).column(0).into_owned();
        Discrete {
            h: &phi * &gb + (&ga - &gb),
            d: &ss.cy * &gb,
            phi,
            g1: gb,
            cy: ss.cy.clone(),
        }
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.phi.nrows()
    }

    /// Runs the recurrence from rest on `input`, writing the site
    /// accelerations into `out[site][sample]` (each `input.len()` long).
    ///
    /// Every product is a fused multiply–add (`mul_add`, exactly rounded on
    /// any CPU), in the same order as the lane kernel of [`super::batch`],
    /// so both give the same bits; an FMA build of the loop is chosen at run
    /// time where the CPU has it.
    pub fn run_into(&self, input: &[f64], out: &mut [Vec<f64>]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports FMA, checked just above.
                return unsafe { self.run_fma(input, out) };
            }
        }
        self.run_impl(input, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    unsafe fn run_fma(&self, input: &[f64], out: &mut [Vec<f64>]) {
        self.run_impl(input, out)
    }

    #[inline(always)]
    fn run_impl(&self, input: &[f64], out: &mut [Vec<f64>]) {
        match self.states() {
            2 => self.run_fixed::<2>(input, out),
            4 => self.run_fixed::<4>(input, out),
            6 => self.run_fixed::<6>(input, out),
            8 => self.run_fixed::<8>(input, out),
            _ => self.run_dynamic(input, out),
        }
    }

    /// The recurrence on stack arrays for the small models (several times
    /// faster than indexing the dynamic matrices).
    #[inline(always)]
    fn run_fixed<const N: usize>(&self, input: &[f64], out: &mut [Vec<f64>]) {
        let phi: [[f64; N]; N] = std::array::from_fn(|i| std::array::from_fn(|j| self.phi[(i, j)]));
        let h: [f64; N] = std::array::from_fn(|i| self.h[i]);
        let cy: Vec<[f64; N]> = (0..self.cy.nrows())
            .map(|s| std::array::from_fn(|j| self.cy[(s, j)]))
            .collect();
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w: [f64; N] = std::array::from_fn(|i| -(self.g1[i] * u0));
        for (k, &u) in input.iter().enumerate() {
            for ((o, c), &d) in out.iter_mut().zip(&cy).zip(self.d.iter()) {
                o[k] = (0..N).fold(d * u, |y, j| c[j].mul_add(w[j], y));
            }
            w = std::array::from_fn(|i| {
                (0..N).fold(h[i] * u, |acc, j| phi[i][j].mul_add(w[j], acc))
            });
        }
    }

    fn run_dynamic(&self, input: &[f64], out: &mut [Vec<f64>]) {
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w: Vec<f64> = self.g1.iter().map(|g| -(g * u0)).collect();
        let mut next = vec![0.0; w.len()];
        for (k, &u) in input.iter().enumerate() {
            for (s, o) in out.iter_mut().enumerate() {
                o[k] = w
                    .iter()
                    .enumerate()
                    .fold(self.d[s] * u, |y, (j, wj)| self.cy[(s, j)].mul_add(*wj, y));
            }
            for (i, wi) in next.iter_mut().enumerate() {
                *wi = w.iter().enumerate().fold(self.h[i] * u, |acc, (j, wj)| {
                    self.phi[(i, j)].mul_add(*wj, acc)
                });
            }
            std::mem::swap(&mut w, &mut next);
        }
    }
}
