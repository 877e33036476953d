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
//! (for up to 4 DOF a hand-written balanced Taylor series, [`foh_taylor`];
//! for larger models nalgebra's Padé scaling-and-squaring `exp`).
//!
//! The recurrence runs on the shifted state `w[k] = x[k] − Γb u[k]`:
//! `w[k+1] = Φ w[k] + h u[k]` with `h = Φ Γb + Γa − Γb`, and
//! `y[k] = Cy w[k] + d u[k]` with `d = Cy Γb`, from `w[0] = −Γb u[0]` (rest).
//! The same outputs with one input term per state instead of two, and no
//! look-ahead at `u[k+1]`: the grid search's kernel does 40 instead of 42
//! vector operations per sample of the 2-DOF model.

use super::SimError;
use crate::metrics::SimSums;
use crate::model::{FixedMatrices, Matrices, Model, StateSpace};
use nalgebra::{DMatrix, DVector, Dyn, SMatrix, SVector};

/// The FOH terms `(Φ, Γa, Γb)` of `ẋ = A x + B u` for period `dt`.
fn foh(a: &DMatrix<f64>, b: &DVector<f64>, dt: f64) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    macro_rules! fixed {
        ($n:literal) => {{
            let (p, ga, gb) = foh_taylor::<$n>(
                &SMatrix::from_iterator(a.iter().copied()),
                &SVector::from_iterator(b.iter().copied()),
                dt,
            );
            (
                DMatrix::from_iterator($n, $n, p.iter().copied()),
                DVector::from_iterator($n, ga.iter().copied()),
                DVector::from_iterator($n, gb.iter().copied()),
            )
        }};
    }
    match a.nrows() {
        2 => fixed!(2),
        4 => fixed!(4),
        6 => fixed!(6),
        8 => fixed!(8),
        _ => {
            let (phi, mut g) = foh_pade(a, std::slice::from_ref(b), dt);
            let (ga, gb) = g.remove(0);
            (phi, ga, gb)
        }
    }
}

/// `(Γa, Γb)` of one held input.
pub(super) type Held = (DVector<f64>, DVector<f64>);

/// The FOH terms read off nalgebra's Padé exponential of the block matrix
/// (module docs), for several held inputs at once: `Φ` and `(Γa, Γb)` per
/// column of `held`, from the exponential of
/// `[[A·dt, B·dt, 0], [0, 0, I], [0, 0, 0]]`. The general path, the
/// reference of [`foh_taylor`], and the discretisation of the delayed
/// feedback's sub-steps (`super::delayed`).
pub(super) fn foh_pade(
    a: &DMatrix<f64>,
    held: &[DVector<f64>],
    dt: f64,
) -> (DMatrix<f64>, Vec<Held>) {
    let (n, m) = (a.nrows(), held.len());
    let mut big = DMatrix::zeros(n + 2 * m, n + 2 * m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    for (i, b) in held.iter().enumerate() {
        big.view_mut((0, n + i), (n, 1)).copy_from(&(b * dt));
        big[(n + i, n + m + i)] = 1.0;
    }
    let e = big.exp();
    let g = (0..m)
        .map(|i| {
            (
                e.view((0, n + i), (n, 1)).column(0).into_owned(),
                e.view((0, n + m + i), (n, 1)).column(0).into_owned(),
            )
        })
        .collect();
    (e.view((0, 0), (n, n)).into_owned(), g)
}

/// The FOH terms of the small models (up to 4 DOF) on the stack.
///
/// Hand-written: the grid search discretises every point, and with
/// nalgebra's exponential of the `(n+2)²` block matrix (norm estimation,
/// Padé solve, heap matrices around it) `Discrete::new` took 1.27 µs per
/// 2-DOF point, a sixth of the whole evaluation; with this, 0.84 µs
/// (`cargo bench --bench fit`, `fit/discretise_2dof`). Here the block
/// structure is used directly. With
/// `A' = A dt / 2^s`, `B' = B dt / 2^s` and `c = 2^-s`, the exponential of
/// the scaled block matrix is `[[e^{A'}, φ₁(A') B', c φ₂(A') B'], [0, 1, c],
/// [0, 0, 1]]` with `φ₁ = Σ A'^k/(k+1)!` and `φ₂ = Σ A'^k/(k+2)!`, summed as
/// Taylor series until a term no longer changes any entry; `s` squarings
/// of that block (`P ← P²`, `a ← P a + a`, `b ← P b + c a + b`, `c ← 2c`)
/// give the terms for `dt`. `s` makes `‖A'‖₁ ≤ 1/2` after balancing. A test
/// holds it to nalgebra's result within 1e-13 relative over the grid's
/// ranges.
fn foh_taylor<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    dt: f64,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, SVector<f64, N>) {
    let mut a = SMatrix::<f64, N, N>::from_iterator(a.iter().map(|v| v * dt));
    let mut b = SVector::<f64, N>::from_iterator(b.iter().map(|v| v * dt));
    // Balancing `D⁻¹ A D` by powers of two (exact: no rounding) shrinks the
    // norm, inflated by the stiffness terms, and with it the squarings
    // whose rounding would dominate the error (1e-12 against 1e-14).
    let d = balance(&mut a);
    for i in 0..N {
        b[i] /= d[i];
    }
    let norm = a
        .column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    // A NaN norm leaves s = 0 and the NaNs propagate to the output, where
    // the simulation reports divergence; 64 squarings cover any sane norm.
    let mut s = 0;
    while s < 64 && norm * 0.5f64.powi(s) > 0.5 {
        s += 1;
    }
    let c0 = 0.5f64.powi(s);
    let a = a * c0;
    let b = b * c0;
    let mut p = SMatrix::<f64, N, N>::identity();
    let mut term = p;
    let mut v = b;
    let mut ga = v;
    let mut gb = v * 0.5;
    for k in 1..=40 {
        let kf = k as f64;
        term = (a * term) / kf;
        v = (a * v) / (kf + 1.0);
        let (p1, ga1, gb1) = (p + term, ga + v, gb + v / (kf + 2.0));
        let done = p1 == p && ga1 == ga && gb1 == gb;
        (p, ga, gb) = (p1, ga1, gb1);
        if done {
            break;
        }
    }
    gb *= c0;
    let mut c = c0;
    for _ in 0..s {
        gb = p * gb + ga * c + gb;
        ga = p * ga + ga;
        p = p * p;
        c *= 2.0;
    }
    for i in 0..N {
        ga[i] *= d[i];
        gb[i] *= d[i];
        for j in 0..N {
            p[(i, j)] *= d[i] / d[j];
        }
    }
    (p, ga, gb)
}

/// Balances `a` in place to `D⁻¹ a D` with `D` a diagonal of powers of
/// two (LAPACK's `gebal` without permutations) and returns `D`'s diagonal.
fn balance<const N: usize>(a: &mut SMatrix<f64, N, N>) -> [f64; N] {
    let mut d = [1.0; N];
    for _ in 0..8 {
        let mut changed = false;
        for i in 0..N {
            let c: f64 = (0..N).filter(|&j| j != i).map(|j| a[(j, i)].abs()).sum();
            let r: f64 = (0..N).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum();
            if !(c > 0.0 && r > 0.0 && (c + r).is_finite()) {
                continue;
            }
            // f: the power of two with c·f² closest to r within a factor 2.
            let mut f = 1.0;
            while c * f * f * 2.0 < r && f < 1e150 {
                f *= 2.0;
            }
            while c * f * f > 2.0 * r && f > 1e-150 {
                f *= 0.5;
            }
            if c * f + r / f < 0.95 * (c + r) {
                for j in 0..N {
                    a[(j, i)] *= f;
                    a[(i, j)] /= f;
                }
                d[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// [`Discrete::new`] of an `N`-DOF model (`S = 2N` states, up to 4 DOF) on
/// the stack: the steps of [`Matrices::state_space`] and
/// [`Discrete::from_state_space`], the same nalgebra operations on the same
/// shapes, so the same bits (nalgebra multiplies static and dynamic
/// matrices with one code below its `matrixmultiply` threshold of more than
/// 5 rows and columns, and inverts up to 4 × 4 in closed form for both).
/// Hand-written for the grid, which discretises every point: the heap
/// matrices of those two steps, ≈ 15 a point, made most of the
/// allocation's 7.7 % of a 150-subject fit's CPU. `None` when M is
/// singular.
fn small<const N: usize, const S: usize>(mats: &FixedMatrices<N>, dt: f64) -> Option<Discrete> {
    debug_assert_eq!(S, 2 * N);
    let minv = mats.m.try_inverse()?;
    let mk = -(minv * mats.k);
    let mc = -(minv * mats.c);
    let mut a = SMatrix::<f64, S, S>::zeros();
    a.fixed_view_mut::<N, N>(0, N).fill_with_identity();
    a.fixed_view_mut::<N, N>(N, 0).copy_from(&mk);
    a.fixed_view_mut::<N, N>(N, N).copy_from(&mc);
    let mut b = SVector::<f64, S>::zeros();
    for i in 0..N {
        b[N + i] = -mats.base[i];
    }
    let mut acc = SMatrix::<f64, N, S>::zeros();
    acc.fixed_view_mut::<N, N>(0, 0).copy_from(&mk);
    acc.fixed_view_mut::<N, N>(0, N).copy_from(&mc);
    let sites = mats.w.nrows();
    let cy = (&mats.w * acc).reshape_generic(Dyn(sites), Dyn(S));
    let (phi, ga, gb) = foh_taylor::<S>(&a, &b, dt);
    let h = phi * gb + (ga - gb);
    Some(Discrete {
        d: &cy * gb,
        phi: DMatrix::from_column_slice(S, S, phi.as_slice()),
        h: DVector::from_column_slice(h.as_slice()),
        g1: DVector::from_column_slice(gb.as_slice()),
        cy,
    })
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
    /// Discretises the linear `model` with parameter vector `values` for
    /// period `dt` s. Errors: a nonlinear model ([`SimError::Nonlinear`]:
    /// discretising it would silently linearise it), a singular mass matrix.
    pub fn new(model: &Model, values: &[f64], dt: f64) -> Result<Self, SimError> {
        if let Some(element) = model.nonlinear_element() {
            return Err(SimError::Nonlinear {
                model: model.name.clone(),
                element,
            });
        }
        let small = match model.dofs.len() {
            1 => small::<1, 2>(&Matrices::fixed(model, values)?, dt),
            2 => small::<2, 4>(&Matrices::fixed(model, values)?, dt),
            3 => small::<3, 6>(&Matrices::fixed(model, values)?, dt),
            4 => small::<4, 8>(&Matrices::fixed(model, values)?, dt),
            _ => super::matrices(model, values)?
                .state_space()
                .map(|ss| Self::from_state_space(&ss, dt)),
        };
        small.ok_or_else(|| SimError::SingularMass(model.name.clone()))
    }

    /// Discretises a continuous state-space model for period `dt` s.
    pub fn from_state_space(ss: &StateSpace, dt: f64) -> Self {
        let (phi, ga, gb) = foh(&ss.a, &ss.b, dt);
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
        self.run_best(input, &mut History(out));
    }

    /// Runs the recurrence from rest on `input` and returns, per output row
    /// of `rows`, the sums of that row against the matching target of
    /// `targets`: the bits of [`SimSums::of`] on the rows [`Self::run_into`]
    /// writes (over the shorter of input and target), without storing the
    /// history (the polish scores one system at a time, and allocating and
    /// zeroing its history, ≈ 100 kB, per step is avoided).
    pub fn sums(&self, input: &[f64], rows: &[usize], targets: &[&[f64]]) -> Vec<SimSums> {
        assert_eq!(rows.len(), targets.len(), "one target per output row");
        let mut sink = Sums {
            rows,
            targets,
            sums: vec![SimSums::default(); rows.len()],
        };
        self.run_best(input, &mut sink);
        sink.sums
    }

    fn run_best<O: Outputs>(&self, input: &[f64], out: &mut O) {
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
    unsafe fn run_fma<O: Outputs>(&self, input: &[f64], out: &mut O) {
        self.run_impl(input, out)
    }

    #[inline(always)]
    fn run_impl<O: Outputs>(&self, input: &[f64], out: &mut O) {
        match self.states() {
            2 => self.run_fixed::<2, O>(input, out),
            4 => self.run_fixed::<4, O>(input, out),
            6 => self.run_fixed::<6, O>(input, out),
            8 => self.run_fixed::<8, O>(input, out),
            _ => self.run_dynamic(input, out),
        }
    }

    /// The recurrence on stack arrays for the small models (several times
    /// faster than indexing the dynamic matrices). Index loops, no folds:
    /// closures are not inlined into the FMA build, where every `mul_add`
    /// of theirs was a call of the library's `fma`.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn run_fixed<const N: usize, O: Outputs>(&self, input: &[f64], out: &mut O) {
        let mut phi = [[0.0; N]; N];
        let mut h = [0.0; N];
        for i in 0..N {
            for j in 0..N {
                phi[i][j] = self.phi[(i, j)];
            }
            h[i] = self.h[i];
        }
        let cy: Vec<([f64; N], f64)> = (0..out.rows())
            .map(|o| {
                let s = out.row(o);
                (std::array::from_fn(|j| self.cy[(s, j)]), self.d[s])
            })
            .collect();
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w = [0.0; N];
        for i in 0..N {
            w[i] = -(self.g1[i] * u0);
        }
        let mut next = [0.0; N];
        for (k, &u) in input.iter().enumerate() {
            for (o, (c, d)) in cy.iter().enumerate() {
                let mut y = d * u;
                for j in 0..N {
                    y = c[j].mul_add(w[j], y);
                }
                out.put(o, k, y);
            }
            for i in 0..N {
                let mut acc = h[i] * u;
                for j in 0..N {
                    acc = phi[i][j].mul_add(w[j], acc);
                }
                next[i] = acc;
            }
            w = next;
        }
    }

    /// The recurrence on the dynamic matrices (models beyond 4 DOF), in
    /// index loops like [`Self::run_fixed`] and inlined into the FMA build
    /// like it.
    #[inline(always)]
    fn run_dynamic<O: Outputs>(&self, input: &[f64], out: &mut O) {
        let n = self.states();
        let u0 = input.first().copied().unwrap_or(0.0);
        let mut w: Vec<f64> = self.g1.iter().map(|g| -(g * u0)).collect();
        let mut next = vec![0.0; n];
        for (k, &u) in input.iter().enumerate() {
            for o in 0..out.rows() {
                let s = out.row(o);
                let mut y = self.d[s] * u;
                for (j, &wj) in w.iter().enumerate() {
                    y = self.cy[(s, j)].mul_add(wj, y);
                }
                out.put(o, k, y);
            }
            for (i, wi) in next.iter_mut().enumerate() {
                let mut acc = self.h[i] * u;
                for (j, &wj) in w.iter().enumerate() {
                    acc = self.phi[(i, j)].mul_add(wj, acc);
                }
                *wi = acc;
            }
            std::mem::swap(&mut w, &mut next);
        }
    }
}

/// Where the recurrence's outputs go, sample by sample: the one loop of
/// [`Discrete`] feeds both a stored history and running sums. Its methods
/// are inlined into the FMA build (`#[inline(always)]`), so that their
/// `mul_add`s are instructions there.
trait Outputs {
    /// Output rows computed.
    fn rows(&self) -> usize;
    /// The model's output row (site) of the `o`-th computed row.
    fn row(&self, o: usize) -> usize;
    /// Takes sample `k` of the `o`-th computed row.
    fn put(&mut self, o: usize, k: usize, y: f64);
}

/// Every site's history, `out[site][sample]`.
struct History<'a>(&'a mut [Vec<f64>]);

impl Outputs for History<'_> {
    #[inline(always)]
    fn rows(&self) -> usize {
        self.0.len()
    }
    #[inline(always)]
    fn row(&self, o: usize) -> usize {
        o
    }
    #[inline(always)]
    fn put(&mut self, o: usize, k: usize, y: f64) {
        self.0[o][k] = y;
    }
}

/// Running sums of some rows against their targets ([`Discrete::sums`]).
struct Sums<'a> {
    rows: &'a [usize],
    targets: &'a [&'a [f64]],
    sums: Vec<SimSums>,
}

impl Outputs for Sums<'_> {
    #[inline(always)]
    fn rows(&self) -> usize {
        self.rows.len()
    }
    #[inline(always)]
    fn row(&self, o: usize) -> usize {
        self.rows[o]
    }
    #[inline(always)]
    fn put(&mut self, o: usize, k: usize, y: f64) {
        if let Some(&m) = self.targets[o].get(k) {
            self.sums[o].push(y, m);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::library::{
        bump_2dof_for_mass, coermann_1dof, suggs_3dof, wan_schimmels_4dof,
    };

    /// Largest entry difference relative to the largest entry.
    fn rel(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    /// `Discrete::sums` (the polish's path: no stored history) gives
    /// exactly `SimSums::of` of the rows `run_into` writes, on 1- to 4-DOF
    /// models and on a 3-state system (the dynamic path), for any order
    /// and subset of rows and a target shorter than the input.
    #[test]
    fn sums_equal_the_stored_history_scored() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut systems: Vec<Discrete> = [
            coermann_1dof(),
            bump_2dof_for_mass(80.0),
            suggs_3dof(),
            wan_schimmels_4dof(),
        ]
        .iter()
        .map(|m| Discrete::new(m, &m.values(), 1e-3).unwrap())
        .collect();
        systems.push(Discrete {
            phi: DMatrix::from_fn(3, 3, |i, j| if i == j { 0.9 } else { 0.05 }),
            h: DVector::from_vec(vec![0.1, -0.2, 0.3]),
            g1: DVector::from_vec(vec![0.01, 0.02, -0.03]),
            cy: DMatrix::from_fn(2, 3, |i, j| (i + 2 * j) as f64 * 0.25 - 0.5),
            d: DVector::from_vec(vec![0.4, -0.1]),
        });
        assert!(systems.iter().any(|d| d.states() == 3));
        let len = 500;
        let input: Vec<f64> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
        let targets: Vec<Vec<f64>> = (0..4)
            .map(|c| {
                let n = if c == 1 { len - 7 } else { len };
                (0..n).map(|_| rng.random_range(-2.0..2.0)).collect()
            })
            .collect();
        for d in &systems {
            let sites = d.cy.nrows();
            let mut all = vec![vec![0.0; len]; sites];
            d.run_into(&input, &mut all);
            let rows: Vec<usize> = (0..sites).rev().chain(0..1).collect();
            let t: Vec<&[f64]> = targets[..rows.len().min(4)]
                .iter()
                .map(|t| t.as_slice())
                .collect();
            let rows = &rows[..t.len()];
            let want: Vec<SimSums> = rows
                .iter()
                .zip(&t)
                .map(|(&r, m)| SimSums::of(&all[r], m))
                .collect();
            assert_eq!(d.sums(&input, rows, &t), want, "{} states", d.states());
            assert!(want.iter().all(|s| s.sum_sq > 0.0));
        }
    }

    /// The stack path of `Discrete::new` (up to 4 DOF) gives exactly the
    /// bits of the heap path through `Matrices::state_space` and
    /// `Discrete::from_state_space`, over the grid's range of parameters.
    #[test]
    fn small_models_discretise_to_the_bits_of_the_state_space_path() {
        for model in [
            coermann_1dof(),
            bump_2dof_for_mass(80.0),
            suggs_3dof(),
            wan_schimmels_4dof(),
        ] {
            for f in [0.25, 1.0, 4.0] {
                let v: Vec<f64> = model
                    .params
                    .iter()
                    .map(|p| if p.free { p.value * f } else { p.value })
                    .collect();
                let ss = crate::sim::matrices(&model, &v)
                    .unwrap()
                    .state_space()
                    .unwrap();
                let heap = Discrete::from_state_space(&ss, 1e-3);
                assert_eq!(
                    Discrete::new(&model, &v, 1e-3).unwrap(),
                    heap,
                    "{} f {f}",
                    model.name
                );
            }
        }
    }

    /// The hand-written Taylor path agrees with nalgebra's Padé exponential
    /// of the block matrix over parameters scaled 1/4..4 (the grid's range)
    /// and sample rates from 62.5 Hz to 2 kHz, for 1 to 4 DOF. (Against a
    /// 50-digit mpmath `expm` of these 80 cases, once: Taylor worst 2.5e-14,
    /// Padé worst 3.5e-14 relative.)
    #[test]
    fn taylor_matches_nalgebra_pade() {
        let mut worst: f64 = 0.0;
        for model in [
            coermann_1dof(),
            bump_2dof_for_mass(80.0),
            suggs_3dof(),
            wan_schimmels_4dof(),
        ] {
            for f in [0.25, 0.5, 1.0, 2.0, 4.0] {
                for fs in [62.5, 200.0, 1000.0, 2000.0] {
                    // Masses stay; the free stiffnesses and dampings
                    // alternate up and down.
                    let v: Vec<f64> = model
                        .params
                        .iter()
                        .enumerate()
                        .map(|(i, p)| match (p.free, i % 2) {
                            (false, _) => p.value,
                            (true, 0) => p.value * f,
                            (true, _) => p.value / f,
                        })
                        .collect();
                    let Ok(Some(ss)) = crate::sim::matrices(&model, &v).map(|m| m.state_space())
                    else {
                        continue;
                    };
                    let (p, ga, gb) = foh(&ss.a, &ss.b, 1.0 / fs);
                    let (q, mut g) = foh_pade(&ss.a, std::slice::from_ref(&ss.b), 1.0 / fs);
                    let (qa, qb) = g.remove(0);
                    for (x, y) in [
                        (p.as_slice(), q.as_slice()),
                        (ga.as_slice(), qa.as_slice()),
                        (gb.as_slice(), qb.as_slice()),
                    ] {
                        let e = rel(x, y);
                        assert!(e < 1e-13, "{} f {f} fs {fs}: {e:e}", model.name);
                        worst = worst.max(e);
                    }
                }
            }
        }
        assert!(worst > 0.0, "the two paths are different computations");
    }
}
