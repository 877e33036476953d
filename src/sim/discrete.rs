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

/// First-order-hold discretisation of `ẋ = A x + Σ_i b_i u_i` for period
/// `dt`: `Φ` and, per input, the vectors `(g0, g1)` applied to `u_i[k]` and
/// `u_i[k+1]`, from one exponential of the block matrix
/// `[[A·dt, B·dt, 0], [0, 0, I], [0, 0, 0]]`.
pub(super) fn foh(
    a: &DMatrix<f64>,
    held: &[DVector<f64>],
    dt: f64,
) -> (DMatrix<f64>, Vec<(DVector<f64>, DVector<f64>)>) {
    let (n, m) = (a.nrows(), held.len());
    let mut big = DMatrix::zeros(n + 2 * m, n + 2 * m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    for (i, b) in held.iter().enumerate() {
        big.view_mut((0, n + i), (n, 1)).copy_from(&(b * dt));
        big[(n + i, n + m + i)] = 1.0;
    }
    let e = exp(big);
    let phi = e.view((0, 0), (n, n)).into_owned();
    let g = (0..m)
        .map(|i| {
            let ga: DVector<f64> = e.view((0, n + i), (n, 1)).column(0).into_owned();
            let gb: DVector<f64> = e.view((0, n + m + i), (n, 1)).column(0).into_owned();
            (&ga - &gb, gb)
        })
        .collect();
    (phi, g)
}

/// A linear model discretised for one sample period.
#[derive(Clone, Debug, PartialEq)]
pub struct Discrete {
    /// State transition Φ (2n × 2n).
    pub phi: DMatrix<f64>,
    /// Input vector applied to `u[k]`.
    pub g0: DVector<f64>,
    /// Input vector applied to `u[k+1]`.
    pub g1: DVector<f64>,
    /// Output matrix (sites × 2n), absolute site accelerations.
    pub cy: DMatrix<f64>,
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
        let (phi, mut g) = foh(&ss.a, std::slice::from_ref(&ss.b), dt);
        let (g0, g1) = g.remove(0);
        Discrete {
            phi,
            g0,
            g1,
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
        let g0: [f64; N] = std::array::from_fn(|i| self.g0[i]);
        let g1: [f64; N] = std::array::from_fn(|i| self.g1[i]);
        let cy: Vec<[f64; N]> = (0..self.cy.nrows())
            .map(|s| std::array::from_fn(|j| self.cy[(s, j)]))
            .collect();
        let mut x = [0.0; N];
        for (k, &u) in input.iter().enumerate() {
            for (o, c) in out.iter_mut().zip(&cy) {
                o[k] = (0..N).fold(0.0, |y, j| c[j].mul_add(x[j], y));
            }
            let u1 = input.get(k + 1).copied().unwrap_or(u);
            x = std::array::from_fn(|i| {
                (0..N).fold(g1[i].mul_add(u1, g0[i] * u), |acc, j| {
                    phi[i][j].mul_add(x[j], acc)
                })
            });
        }
    }

    fn run_dynamic(&self, input: &[f64], out: &mut [Vec<f64>]) {
        let n = self.states();
        let mut x = vec![0.0; n];
        let mut next = vec![0.0; n];
        for (k, &u) in input.iter().enumerate() {
            for (s, o) in out.iter_mut().enumerate() {
                o[k] = (0..n).fold(0.0, |y, j| self.cy[(s, j)].mul_add(x[j], y));
            }
            let u1 = input.get(k + 1).copied().unwrap_or(u);
            for (i, xi) in next.iter_mut().enumerate() {
                let mut acc = self.g1[i].mul_add(u1, self.g0[i] * u);
                for (j, xj) in x.iter().enumerate() {
                    acc = self.phi[(i, j)].mul_add(*xj, acc);
                }
                *xi = acc;
            }
            std::mem::swap(&mut x, &mut next);
        }
    }
}
