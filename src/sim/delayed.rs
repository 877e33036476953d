//! Linear models with delayed feedback (EFFECTS.md `muscle-reflex`) at the
//! cost of a linear recurrence instead of RK4.
//!
//! With linear springs the equations are `ẋ = A x + B u(t) + Σ_f E_f g_f(t)`
//! with the feedback force `g_f(t) = L_f x(t − τ_f)` (`L_f`: gain and
//! velocity gain on the relative motion). Each sample period T is cut into
//! `r` sub-steps of `h = T/r ≤ τ`; over a sub-step the seat acceleration is
//! linear (exactly: the first-order hold of [`super::Discrete`]) and each
//! `g_f` is taken linear between its values at the sub-step ends, so one
//! exact discretisation with `1 + F` held inputs gives the step. `g_f` at a
//! delayed time is read from the history of `z_f = L_f x` by cubic Hermite
//! interpolation (`z_f` and `ż_f` are known at every sub-step; O(h⁴)).
//! The linear hold of `g_f` within a sub-step is the one approximation,
//! O((ωh)²) in the feedback force: `tests/sim_reference.rs` measures the
//! whole against RK4 at a fine step.
//!
//! Hand-written: no Rust crate integrates delay differential equations, and
//! the method of steps with an exact propagator is short.

use super::SimError;
use crate::model::Model;
use nalgebra::{DMatrix, DVector};

/// Sub-steps per sample at least (halves the hold error of 1 against 4).
const MIN_SUBSTEPS: usize = 2;

/// Most sub-steps per sample: a delay shorter than T / MAX_SUBSTEPS
/// (other than zero, which is folded into A exactly) is left to RK4.
const MAX_SUBSTEPS: usize = 64;

/// Most states of a model run here (the recurrence is built for each even
/// dimension up to it); larger models are left to RK4.
const MAX_DIM: usize = 16;

/// A linear model with delayed feedback, discretised for one sample
/// period; matrices flat and row-major for the loop.
struct Delayed {
    /// Sub-steps per sample.
    sub: usize,
    /// States (2n).
    dim: usize,
    /// Sub-step propagator and the held-input vectors of u and every g_f.
    phi: Vec<f64>,
    input: (DVector<f64>, DVector<f64>),
    feedback: Vec<Feedback>,
    /// Site accelerations: `cy x + Σ_f d_f g_f` (sites × dim).
    cy: Vec<f64>,
    sites: usize,
}

/// One delayed feedback force.
struct Feedback {
    /// `g = l · x(t − τ)`.
    l: DVector<f64>,
    /// `h·ż = rate · x + rate_u · u + Σ_f' rate_g[f'] g_f'` (`ż = l·ẋ`, so
    /// `rate = h Aᵀl`, `rate_u = h l·b`, `rate_g[f'] = h l·e_f'`).
    rate: Vec<f64>,
    rate_u: f64,
    rate_g: Vec<f64>,
    /// Its effect on the site accelerations.
    d: DVector<f64>,
    /// Held-input vectors of g at the sub-step start and end.
    g0: DVector<f64>,
    g1: DVector<f64>,
    /// τ / h.
    delay_steps: f64,
}

/// Simulates `model` (linear springs, delayed feedback) with `values` from
/// rest on `input` sampled at `fs_hz`; returns `accel[site][sample]`, or
/// `None` when a delay is too short for the sub-steps or the model has more
/// than [`MAX_DIM`] states (then RK4 is used).
pub(super) fn simulate(
    model: &Model,
    values: &[f64],
    fs_hz: f64,
    input: &[f64],
) -> Result<Option<Vec<Vec<f64>>>, SimError> {
    Ok(Delayed::new(model, values, 1.0 / fs_hz)?.map(|d| d.run(input)))
}

impl Delayed {
    fn new(model: &Model, values: &[f64], period: f64) -> Result<Option<Self>, SimError> {
        let mats = super::matrices(model, values)?;
        let ss = mats
            .state_space()
            .ok_or_else(|| SimError::SingularMass(model.name.clone()))?;
        let minv = mats
            .m
            .clone()
            .try_inverse()
            .ok_or_else(|| SimError::SingularMass(model.name.clone()))?;
        let n = mats.dofs();
        if 2 * n > MAX_DIM {
            return Ok(None);
        }
        let (mut a, mut cy) = (ss.a, ss.cy);
        let mut delayed = Vec::new();
        for fb in &model.feedbacks {
            // Force −g on `on`, +g on `reference` (as in the RK4 path).
            let mut push = DVector::zeros(n);
            push[fb.on] -= 1.0;
            push[fb.reference] += 1.0;
            let acc = &minv * &push;
            let mut e = DVector::zeros(2 * n);
            e.rows_mut(n, n).copy_from(&acc);
            let d = &mats.w * &acc;
            let mut l = DVector::zeros(2 * n);
            let (k, c) = (fb.gain.eval(values), fb.velocity_gain.eval(values));
            l[fb.on] += k;
            l[fb.reference] -= k;
            l[n + fb.on] += c;
            l[n + fb.reference] -= c;
            let tau = fb.delay_s.eval(values);
            if tau == 0.0 {
                a += &e * l.transpose();
                cy += &d * l.transpose();
            } else if tau < period / MAX_SUBSTEPS as f64 {
                return Ok(None);
            } else {
                delayed.push((l, e, d, tau));
            }
        }
        let shortest = delayed.iter().map(|f| f.3).fold(f64::INFINITY, f64::min);
        let sub = if shortest.is_finite() {
            MIN_SUBSTEPS.max((period / shortest).ceil() as usize)
        } else {
            1
        };
        let h = period / sub as f64;
        let mut held = vec![ss.b.clone()];
        held.extend(delayed.iter().map(|f| f.1.clone()));
        let (phi, mut gs) = super::discrete::foh_pade(&a, &held, h);
        let (ga, gb) = gs.remove(0);
        let input = (&ga - &gb, gb);
        let feedback = delayed
            .iter()
            .zip(gs)
            .map(|((l, _, d, tau), (ga, gb))| Feedback {
                rate: (a.transpose() * l * h).iter().copied().collect(),
                rate_u: h * l.dot(&ss.b),
                rate_g: delayed.iter().map(|o| h * l.dot(&o.1)).collect(),
                l: l.clone(),
                d: d.clone(),
                g0: &ga - &gb,
                g1: gb,
                delay_steps: tau / h,
            })
            .collect();
        let dim = 2 * n;
        let flat = |m: &DMatrix<f64>| {
            (0..m.nrows() * dim)
                .map(|i| m[(i / dim, i % dim)])
                .collect()
        };
        Ok(Some(Delayed {
            sub,
            dim,
            phi: flat(&phi),
            input,
            feedback,
            cy: flat(&cy),
            sites: cy.nrows(),
        }))
    }

    /// `g = z(j·h − τ)` from the history `z`, `zd` (`h·ż`), zero before the
    /// start. The caller guarantees the history reaches that time.
    fn delayed(f: &Feedback, j: usize, z: &[f64], zd: &[f64]) -> f64 {
        let pos = j as f64 - f.delay_steps;
        if pos <= 0.0 {
            return 0.0;
        }
        // `pos > 0`: truncation is the floor (`f64::floor` is a libm call
        // without SSE4.1, 1 % of a diagnosis).
        let i = pos as usize;
        let th = pos - i as f64;
        if th == 0.0 {
            return z[i];
        }
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th),
            th * (1.0 - th) * (1.0 - th),
            th * th * (3.0 - 2.0 * th),
            th * th * (th - 1.0),
        );
        h00 * z[i] + h10 * zd[i] + h01 * z[i + 1] + h11 * zd[i + 1]
    }

    /// Runs the recurrence from rest on `input`: on stack arrays of the
    /// state dimension (a type parameter, so the compiler unrolls the
    /// products; 1.7× faster than the run-time dimension in the bundled
    /// session's diagnosis), the same operations in the same order.
    fn run(&self, input: &[f64]) -> Vec<Vec<f64>> {
        match self.dim {
            2 => self.run_fixed::<2>(input),
            4 => self.run_fixed::<4>(input),
            6 => self.run_fixed::<6>(input),
            8 => self.run_fixed::<8>(input),
            10 => self.run_fixed::<10>(input),
            12 => self.run_fixed::<12>(input),
            14 => self.run_fixed::<14>(input),
            _ => self.run_fixed::<16>(input),
        }
    }

    fn run_fixed<const D: usize>(&self, input: &[f64]) -> Vec<Vec<f64>> {
        let (dim, r, nf) = (self.dim, self.sub, self.feedback.len());
        assert_eq!(dim, D, "Delayed::new keeps the dimension at most {MAX_DIM}");
        let arr = |v: &[f64]| -> [f64; D] { std::array::from_fn(|i| v[i]) };
        let rows = |m: &[f64], n: usize| -> Vec<[f64; D]> {
            (0..n).map(|i| arr(&m[i * D..(i + 1) * D])).collect()
        };
        let phi = rows(&self.phi, D);
        let cy = rows(&self.cy, self.sites);
        let (in0, in1) = (arr(self.input.0.as_slice()), arr(self.input.1.as_slice()));
        let fb: Vec<_> = self
            .feedback
            .iter()
            .map(|f| {
                (
                    arr(f.l.as_slice()),
                    arr(&f.rate),
                    arr(f.g0.as_slice()),
                    arr(f.g1.as_slice()),
                )
            })
            .collect();
        let frac = 1.0 / r as f64;
        let steps = input.len() * r;
        let mut z: Vec<Vec<f64>> = (0..nf).map(|_| Vec::with_capacity(steps + 1)).collect();
        let mut zd = z.clone();
        let mut out = vec![vec![0.0; input.len()]; self.sites];
        let mut x = [0.0; D];
        let mut g = vec![0.0; nf];
        let mut g_next = vec![0.0; nf];
        let dot = |a: &[f64; D], b: &[f64; D]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let dot_g = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        for (k, &u0) in input.iter().enumerate() {
            let u1 = input.get(k + 1).copied().unwrap_or(u0);
            for s in 0..r {
                let j = k * r + s;
                let uj = u0 + (u1 - u0) * (s as f64 * frac);
                let uj1 = u0 + (u1 - u0) * ((s + 1) as f64 * frac);
                if s == 0 {
                    for (site, o) in out.iter_mut().enumerate() {
                        o[k] = dot(&cy[site], &x)
                            + self
                                .feedback
                                .iter()
                                .zip(&g)
                                .map(|(f, gf)| f.d[site] * gf)
                                .sum::<f64>();
                    }
                }
                for (i, (f, (l, rate, _, _))) in self.feedback.iter().zip(&fb).enumerate() {
                    z[i].push(dot(l, &x));
                    zd[i].push(dot(rate, &x) + f.rate_u * uj + dot_g(&f.rate_g, &g));
                    g_next[i] = Self::delayed(f, j + 1, &z[i], &zd[i]);
                }
                let mut next: [f64; D] =
                    std::array::from_fn(|row| dot(&phi[row], &x) + in0[row] * uj + in1[row] * uj1);
                for ((_, _, f0, f1), (g0, g1)) in fb.iter().zip(g.iter().zip(&g_next)) {
                    for (row, nx) in next.iter_mut().enumerate() {
                        *nx += f0[row] * g0 + f1[row] * g1;
                    }
                }
                x = next;
                std::mem::swap(&mut g, &mut g_next);
            }
        }
        out
    }
}
