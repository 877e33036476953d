//! Mass, damping and stiffness matrices and the state-space form of a model.

use super::{Model, ModelError, Node};
use nalgebra::{Complex, DMatrix, DVector, SMatrix, SVector};
use std::ops::IndexMut;

/// Complex seat-to-site transmissibility, one entry per body site.
pub type SiteResponse = DVector<Complex<f64>>;

/// The linear(ised) matrices of a model for one parameter vector.
///
/// Nonlinear springs enter `k`/`c` with their small-deflection values;
/// delayed feedbacks are left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrices {
    /// Mass matrix M (n × n).
    pub m: DMatrix<f64>,
    /// Damping matrix C (n × n).
    pub c: DMatrix<f64>,
    /// Stiffness matrix K (n × n).
    pub k: DMatrix<f64>,
    /// 1 for translations (which move with the seat), 0 for rotations.
    pub base: DVector<f64>,
    /// Site weights W (sites × n): site accelerations are `W · q̈_abs`.
    pub w: DMatrix<f64>,
}

/// [`Matrices`] of a model with `N` degrees of freedom, M, C, K and the
/// base vector held on the stack ([`Matrices::fixed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct FixedMatrices<const N: usize> {
    /// Mass matrix M.
    pub m: SMatrix<f64, N, N>,
    /// Damping matrix C.
    pub c: SMatrix<f64, N, N>,
    /// Stiffness matrix K.
    pub k: SMatrix<f64, N, N>,
    /// 1 for translations, 0 for rotations.
    pub base: SVector<f64, N>,
    /// Site weights W (sites × N).
    pub w: DMatrix<f64>,
}

/// A degree of freedom's entry of the base vector: translations move with
/// the seat, rotations do not.
fn base_entry(d: &super::Dof) -> f64 {
    match d.kind {
        super::DofKind::Translation => 1.0,
        super::DofKind::Rotation => 0.0,
    }
}

/// Adds the model's entries for `values` into zeroed `[M, C, K]` and W,
/// whether they live on the heap ([`Matrices::new`]) or on the stack
/// ([`Matrices::fixed`]).
fn assemble<M, W>(model: &Model, values: &[f64], [m, c, k]: [&mut M; 3], w: &mut W)
where
    M: IndexMut<(usize, usize), Output = f64>,
    W: IndexMut<(usize, usize), Output = f64>,
{
    for (i, d) in model.dofs.iter().enumerate() {
        m[(i, i)] = d.inertia.eval(values);
    }
    for cpl in &model.couplings {
        let v = cpl.value.eval(values);
        m[(cpl.a, cpl.b)] += v;
        m[(cpl.b, cpl.a)] += v;
    }
    // Each rigid head linearised about rest: its static moment couples
    // joint and pitch, its offset adds to the inertia about the joint.
    for h in &model.heads {
        let (mass, ef, eu) = (
            h.mass.eval(values),
            h.com_forward.eval(values),
            h.com_up.eval(values),
        );
        m[(h.joint, h.pitch)] += mass * ef;
        m[(h.pitch, h.joint)] += mass * ef;
        m[(h.pitch, h.pitch)] += mass * (ef * ef + eu * eu);
    }
    for l in &model.links {
        for (mat, coef) in [(&mut *k, l.k), (&mut *c, l.c)] {
            let v = coef.eval(values);
            mat[(l.b, l.b)] += v;
            if let Node::Dof(a) = l.a {
                mat[(a, a)] += v;
                mat[(a, l.b)] -= v;
                mat[(l.b, a)] -= v;
            }
        }
    }
    for (s, site) in model.sites.iter().enumerate() {
        for &(dof, coef) in &site.terms {
            w[(s, dof)] += coef.eval(values);
        }
    }
}

impl Matrices {
    /// Builds the matrices of `model` for the parameter vector `values`.
    pub fn new(model: &Model, values: &[f64]) -> Result<Self, ModelError> {
        model.check_values(values)?;
        let n = model.dofs.len();
        let (mut m, mut c, mut k) = (
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, n),
            DMatrix::zeros(n, n),
        );
        let mut w = DMatrix::zeros(model.sites.len(), n);
        assemble(model, values, [&mut m, &mut c, &mut k], &mut w);
        let base = DVector::from_iterator(n, model.dofs.iter().map(base_entry));
        Ok(Matrices { m, c, k, base, w })
    }

    /// [`Matrices::new`] for a model of exactly `N` degrees of freedom, with
    /// M, C, K and the base vector on the stack: the grid builds the matrices
    /// once per point, and `new`'s five heap matrices (allocated zeroed,
    /// then freed) were ≈ 3 % of a 150-subject dataset's CPU. Same entries,
    /// summed in the same order, so the same bits.
    pub fn fixed<const N: usize>(
        model: &Model,
        values: &[f64],
    ) -> Result<FixedMatrices<N>, ModelError> {
        model.check_values(values)?;
        assert_eq!(
            model.dofs.len(),
            N,
            "Matrices::fixed for a model of another size"
        );
        let (mut m, mut c, mut k) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        let mut w = DMatrix::zeros(model.sites.len(), N);
        assemble(model, values, [&mut m, &mut c, &mut k], &mut w);
        let base = SVector::from_iterator(model.dofs.iter().map(base_entry));
        Ok(FixedMatrices { m, c, k, base, w })
    }

    /// Number of degrees of freedom.
    pub fn dofs(&self) -> usize {
        self.m.nrows()
    }

    /// Continuous state-space form `ẋ = A x + B u`, `y = Cy x` with state
    /// `x = [y; ẏ]` (relative coordinates), input `u` the seat acceleration
    /// and outputs the absolute site accelerations. There is no feed-through:
    /// the absolute acceleration is `−M⁻¹(K y + C ẏ)`.
    ///
    /// Fails when M is singular.
    pub fn state_space(&self) -> Option<StateSpace> {
        let n = self.dofs();
        let minv = self.m.clone().try_inverse()?;
        let mk = -(&minv * &self.k);
        let mc = -(&minv * &self.c);
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        a.view_mut((0, n), (n, n)).fill_with_identity();
        a.view_mut((n, 0), (n, n)).copy_from(&mk);
        a.view_mut((n, n), (n, n)).copy_from(&mc);
        let mut b = DVector::zeros(2 * n);
        b.rows_mut(n, n).copy_from(&(-&self.base));
        let mut acc = DMatrix::zeros(n, 2 * n);
        acc.view_mut((0, 0), (n, n)).copy_from(&mk);
        acc.view_mut((0, n), (n, n)).copy_from(&mc);
        let cy = &self.w * acc;
        Some(StateSpace { a, b, cy })
    }

    /// The derivative of every matrix with respect to parameter `index` at
    /// `values`. Each entry is linear in any one parameter (a sum of
    /// parameters, or of products of two different ones for mass shares), so
    /// the difference quotient over a finite step is exact up to rounding
    /// (but for a rigid head's offsets, which enter its inertia squared).
    pub fn derivative(model: &Model, values: &[f64], index: usize) -> Result<Self, ModelError> {
        let here = Matrices::new(model, values)?;
        let step = values[index].abs().max(1.0);
        let mut moved = values.to_vec();
        moved[index] += step;
        let there = Matrices::new(model, &moved)?;
        Ok(Matrices {
            m: (there.m - &here.m) / step,
            c: (there.c - &here.c) / step,
            k: (there.k - &here.k) / step,
            base: here.base,
            w: (there.w - &here.w) / step,
        })
    }

    /// Complex seat-to-site transmissibility of every site at `freq_hz`,
    /// from M, C, K directly: `(K − ω²M + jωC) Y = −M·base` for a unit seat
    /// acceleration gives the relative motion, and the sites read
    /// `W (−ω² Y + base)`. The same response as
    /// [`StateSpace::frequency_response`] from an n × n instead of a 2n × 2n
    /// solve and no inverse of M (the frequency-domain fits evaluate it
    /// millions of times). `None` when the dynamic stiffness is singular.
    pub fn site_response(&self, freq_hz: f64) -> Option<SiteResponse> {
        self.site_response_sensitivities(freq_hz, &[])
            .map(|(h, _)| h)
    }

    /// [`Matrices::site_response`] and its derivatives along `directions`
    /// (each the [`Matrices::derivative`] for one parameter):
    /// `dY = Z⁻¹ (−dM·base − dZ·Y)` with the same factorisation of Z.
    pub fn site_response_sensitivities(
        &self,
        freq_hz: f64,
        directions: &[Matrices],
    ) -> Option<(SiteResponse, Vec<SiteResponse>)> {
        let w = 2.0 * std::f64::consts::PI * freq_hz;
        let n = self.dofs();
        let dynamic = |m: &Matrices| {
            DMatrix::from_fn(n, n, |i, j| {
                Complex::new(m.k[(i, j)] - w * w * m.m[(i, j)], w * m.c[(i, j)])
            })
        };
        let load = |m: &Matrices| {
            DVector::from_fn(n, |i, _| Complex::new(-(m.m.row(i) * &self.base)[0], 0.0))
        };
        let lu = dynamic(self).lu();
        let y = lu.solve(&load(self))?;
        let acc = y.map(|v| v * (-w * w)) + self.base.map(|v| Complex::new(v, 0.0));
        let sites = |w_mat: &DMatrix<f64>, a: &DVector<Complex<f64>>| {
            DVector::from_fn(w_mat.nrows(), |s, _| {
                (0..n).map(|i| a[i] * w_mat[(s, i)]).sum::<Complex<f64>>()
            })
        };
        let h = sites(&self.w, &acc);
        let mut dh = Vec::with_capacity(directions.len());
        for d in directions {
            let dy = lu.solve(&(load(d) - dynamic(d) * &y))?;
            let dacc = dy.map(|v| v * (-w * w));
            dh.push(sites(&self.w, &dacc) + sites(&d.w, &acc));
        }
        Some((h, dh))
    }

    /// Undamped natural frequencies, Hz, ascending (eigenvalues of M⁻¹K).
    pub fn natural_frequencies_hz(&self) -> Option<Vec<f64>> {
        // M is symmetric positive definite: with M = LLᵀ the problem
        // K φ = λ M φ becomes the symmetric L⁻¹ K L⁻ᵀ ψ = λ ψ.
        let chol = self.m.clone().cholesky()?;
        let linv = chol.l().try_inverse()?;
        let s = &linv * &self.k * linv.transpose();
        let s = (&s + s.transpose()) * 0.5;
        let mut f: Vec<f64> = s
            .symmetric_eigenvalues()
            .iter()
            .map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        f.sort_by(f64::total_cmp);
        Some(f)
    }
}

/// Continuous state-space model `ẋ = A x + B u`, `y = Cy x`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSpace {
    /// State matrix (2n × 2n).
    pub a: DMatrix<f64>,
    /// Input vector (2n).
    pub b: DVector<f64>,
    /// Output matrix (sites × 2n).
    pub cy: DMatrix<f64>,
}

impl StateSpace {
    /// Frequency response `Cy (jωI − A)⁻¹ B` of every site at `freq_hz`, as
    /// (magnitude, phase in degrees) per site: the seat-to-site
    /// transmissibility.
    pub fn frequency_response(&self, freq_hz: f64) -> Option<Vec<(f64, f64)>> {
        let n = self.a.nrows();
        let w = 2.0 * std::f64::consts::PI * freq_hz;
        let mut m: DMatrix<Complex<f64>> = self.a.map(|v| Complex::new(-v, 0.0));
        for i in 0..n {
            m[(i, i)] += Complex::new(0.0, w);
        }
        let b = self.b.map(|v| Complex::new(v, 0.0));
        let x = m.lu().solve(&b)?;
        let cy = self.cy.map(|v| Complex::new(v, 0.0));
        let h = cy * x;
        Some(h.iter().map(|z| (z.norm(), z.arg().to_degrees())).collect())
    }
}
