//! Prediction-error estimation of ARMAX models, following MATLAB's `armax` (Ljung, *System
//! Identification*, 2nd ed., 1999, §10.2 and §11.4):
//!
//! 1. initial estimate by Hannan–Rissanen: a high-order ARX fit gives residuals ê, then a linear
//!    least-squares fit of y on lagged y, u and ê (plain ARX when `nc = 0`, which is already the
//!    optimum of the quadratic criterion);
//! 2. Levenberg–Marquardt-damped Gauss–Newton on the one-step-ahead prediction errors, with the
//!    gradient `ψ = φ / C(q)` obtained by filtering the regressors through `1/C`;
//! 3. after every step the roots of C outside the unit circle are reflected to `1/r̄`, which keeps
//!    the predictor stable and leaves the noise spectrum unchanged (MATLAB does the same).
//!
//! Hand-written because no crate does PEM ARMAX (shared/notes/CRATES.md); argmin's Gauss–Newton
//! has no damping or per-step projection, both of which this needs.

use super::checks::monic_roots;
use super::model::prediction_errors;
use super::resid::analyse;
use super::{ArmaxData, ArmaxError, ArmaxFit, ArmaxModel, ArmaxOptions, Orders, Termination};
use nalgebra::{Cholesky, Complex, DMatrix, DMatrixView, DVector, DVectorView};

/// Damping factor of the first Levenberg–Marquardt step (relative to diag(ψᵀψ)).
const LAMBDA_START: f64 = 1e-4;
/// Damping beyond which no descent direction exists in floating point.
const LAMBDA_MAX: f64 = 1e12;
/// Huber scale from the median absolute deviation of normal residuals (1/Φ⁻¹(0.75)).
const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// Estimates an ARMAX model of the given orders from one or more trials.
///
/// A pure function of its arguments: workers of an order search call it per candidate.
/// Errors: no trials, no parameters, invalid options, a trial shorter than
/// `start + 1`, at most as many prediction errors as parameters, or an input that is zero everywhere
/// while `nb > 0`.
pub fn fit(
    data: &[ArmaxData],
    orders: Orders,
    options: &ArmaxOptions,
) -> Result<ArmaxFit, ArmaxError> {
    options.check()?;
    let problem = Problem::new(data, orders, options)?;
    let mut theta = problem.initial_estimate();
    if !stabilize_c(&mut theta[orders.na + orders.nb..]) {
        theta[orders.na + orders.nb..].fill(0.0);
    }

    let mut errors = problem.errors(&theta);
    let scale = problem.huber_scale(&errors, options.limit_error);
    let mut loss = problem.criterion(&errors, scale);
    let mut lambda = LAMBDA_START;
    let mut iterations = 0;
    // The last normal equations are those of the final estimate: the report reuses their
    // quadratic Gauss–Newton Hessian for the covariance (one pass over the data fewer).
    let mut last;
    let termination = loop {
        let (h, g) = problem.normal_equations(&theta, &errors, scale);
        last = h;
        let h = &last;
        // Expected relative improvement of a full Gauss–Newton step (MATLAB's Tolerance test).
        if let Some(gn) = Cholesky::new(h.clone()) {
            let expected = g.dot(&gn.solve(&g)) / problem.n as f64;
            if loss.is_nan() || loss <= 0.0 || 100.0 * expected / loss <= options.tolerance_percent
            {
                break Termination::Converged;
            }
        }
        if iterations == options.max_iterations {
            break Termination::MaxIterations;
        }
        iterations += 1;
        let accepted = loop {
            if lambda > LAMBDA_MAX {
                break None;
            }
            let mut m = h.clone();
            for i in 0..m.nrows() {
                // A zero diagonal (a regressor that is identically zero) still gets damping.
                m[(i, i)] += lambda * h[(i, i)].max(f64::MIN_POSITIVE);
            }
            if let Some(ch) = Cholesky::new(m) {
                let step = ch.solve(&g);
                let mut trial: Vec<f64> =
                    theta.iter().zip(step.iter()).map(|(t, s)| t + s).collect();
                if stabilize_c(&mut trial[orders.na + orders.nb..]) {
                    let trial_errors = problem.errors(&trial);
                    let trial_loss = problem.criterion(&trial_errors, scale);
                    if trial_loss < loss {
                        break Some((trial, trial_errors, trial_loss));
                    }
                }
            }
            lambda *= 10.0;
        };
        match accepted {
            Some((t, e, l)) => {
                theta = t;
                errors = e;
                loss = l;
                lambda = (lambda / 10.0).max(f64::EPSILON);
            }
            None => break Termination::NoImprovement,
        }
    };
    let hessian = match scale {
        None => last,
        Some(_) => problem.normal_equations(&theta, &errors, None).0,
    };
    Ok(problem.report(theta, &errors, &hessian, iterations, termination))
}

/// Data, orders and the first predicted sample of every trial.
struct Problem<'a> {
    data: &'a [ArmaxData],
    orders: Orders,
    start: usize,
    /// Prediction errors over all trials.
    n: usize,
}

impl<'a> Problem<'a> {
    fn new(
        data: &'a [ArmaxData],
        orders: Orders,
        options: &ArmaxOptions,
    ) -> Result<Self, ArmaxError> {
        if data.is_empty() {
            return Err(ArmaxError::NoData);
        }
        let d = orders.parameters();
        if d == 0 {
            return Err(ArmaxError::NoParameters {
                orders: orders.to_string(),
            });
        }
        let start = options.start_for(orders)?;
        for (trial, x) in data.iter().enumerate() {
            if x.len() <= start {
                return Err(ArmaxError::TrialTooShort {
                    trial,
                    len: x.len(),
                    needed: start + 1,
                    orders: orders.to_string(),
                });
            }
        }
        let n = data.iter().map(|x| x.len() - start).sum();
        if n <= d {
            return Err(ArmaxError::TooManyParameters {
                orders: orders.to_string(),
                parameters: d,
                samples: n,
            });
        }
        if orders.nb > 0 && data.iter().all(|x| x.u().iter().all(|&u| u == 0.0)) {
            return Err(ArmaxError::InputNotExciting { nb: orders.nb });
        }
        Ok(Self {
            data,
            orders,
            start,
            n,
        })
    }

    /// Hannan–Rissanen initial estimate; see the module docs.
    fn initial_estimate(&self) -> Vec<f64> {
        let Orders { na, nb, nc, nk } = self.orders;
        let arx = |ehat: Option<&[Vec<f64>]>, first: usize| {
            least_squares(self.data, Orders { na, nb, nc, nk }, ehat, first)
        };
        if nc == 0 {
            return arx(None, self.start);
        }
        // High-order ARX: long enough to whiten C, short enough for the data; halve until it fits.
        let mut nh = (2 * na.max(nb).max(nc)).max(10);
        while nh > 0 {
            let high = Orders {
                na: nh,
                nb: nh,
                nc: 0,
                nk,
            };
            let first_h = high.initial_samples();
            let first = self.start.max(first_h + nc);
            if self.rows(first_h) > 4 * high.parameters()
                && self.rows(first) > 2 * self.orders.parameters()
            {
                let theta_h = least_squares(self.data, high, None, first_h);
                let model = split(&theta_h, high);
                let ehat: Vec<Vec<f64>> = self
                    .data
                    .iter()
                    .map(|x| model.residuals(x, first_h))
                    .collect();
                return arx(Some(&ehat), first);
            }
            nh /= 2;
        }
        // Too little data for any residual model: start from C = 1.
        let mut theta = least_squares(
            self.data,
            Orders {
                nc: 0,
                ..self.orders
            },
            None,
            self.start,
        );
        theta.extend(std::iter::repeat_n(0.0, nc));
        theta
    }

    /// Rows available when every trial starts predicting at `first`.
    fn rows(&self, first: usize) -> usize {
        self.data
            .iter()
            .map(|x| x.len().saturating_sub(first))
            .sum()
    }

    /// Prediction errors of every trial (zero before `start`).
    fn errors(&self, theta: &[f64]) -> Vec<Vec<f64>> {
        let model = split(theta, self.orders);
        self.data
            .iter()
            .map(|x| {
                let mut e = vec![0.0; x.len()];
                prediction_errors(&model, x.y(), x.u(), self.start, &mut e);
                e
            })
            .collect()
    }

    /// Residuals beyond `limit_error` robust standard deviations of the initial residuals are
    /// penalised linearly; `None` for the plain quadratic criterion.
    fn huber_scale(&self, errors: &[Vec<f64>], limit_error: f64) -> Option<f64> {
        if limit_error == 0.0 {
            return None;
        }
        let mut abs: Vec<f64> = errors
            .iter()
            .flat_map(|e| e[self.start..].iter().map(|v| v.abs()))
            .collect();
        abs.sort_by(f64::total_cmp);
        let mid = abs.len() / 2;
        let median = if abs.len() % 2 == 1 {
            abs[mid]
        } else {
            0.5 * (abs[mid - 1] + abs[mid])
        };
        let delta = limit_error * MAD_TO_SIGMA * median;
        (delta > 0.0).then_some(delta)
    }

    /// `V = (1/N) Σ ℓ(e)`, ℓ(e) = e² (Huber: `2δ|e| − δ²` beyond δ, continuous with slope).
    fn criterion(&self, errors: &[Vec<f64>], scale: Option<f64>) -> f64 {
        let l = |e: f64| match scale {
            Some(d) if e.abs() > d => 2.0 * d * e.abs() - d * d,
            _ => e * e,
        };
        errors
            .iter()
            .flat_map(|e| e[self.start..].iter())
            .map(|&e| l(e))
            .sum::<f64>()
            / self.n as f64
    }

    /// `(ψᵀWψ, ψᵀWe)` with `C(q) ψ(t) = φ(t)`, φ = [−y(t−1…t−na), u(t−nk…), e(t−1…t−nc)],
    /// `W` the Huber weights (identity for the quadratic criterion).
    fn normal_equations(
        &self,
        theta: &[f64],
        errors: &[Vec<f64>],
        scale: Option<f64>,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let Orders { na, nb, nc, nk } = self.orders;
        let d = self.orders.parameters();
        let c = &theta[na + nb..];
        let mut gram = Gram::new(d);
        let mut psi: Vec<f64> = Vec::new();
        let mut target: Vec<f64> = Vec::new();
        for (x, e) in self.data.iter().zip(errors) {
            let (y, u) = (x.y(), x.u());
            let rows = x.len() - self.start;
            psi.clear();
            psi.resize(rows * d, 0.0);
            target.clear();
            for r in 0..rows {
                let t = r + self.start;
                let (done, row) = psi.split_at_mut(r * d);
                let row = &mut row[..d];
                // Lags newest first, as slices (no per-element bounds checks): `t >= start`
                // covers every lag.
                let (ra, rest) = row.split_at_mut(na);
                let (rb, rc) = rest.split_at_mut(nb);
                for (p, v) in ra.iter_mut().zip(y[t - na..t].iter().rev()) {
                    *p = -v;
                }
                if nb > 0 {
                    rb.copy_from_slice(&u[t + 1 - nk - nb..t + 1 - nk]);
                    rb.reverse();
                }
                for (p, v) in rc.iter_mut().zip(e[t - nc..t].iter().rev()) {
                    *p = *v;
                }
                // ψ(t) -= Σ c_k ψ(t-k); ψ is zero before `start`, like e.
                match c.len().min(r) {
                    0 => {}
                    1 => subtract_lags::<1>(row, done, c),
                    2 => subtract_lags::<2>(row, done, c),
                    3 => subtract_lags::<3>(row, done, c),
                    lags => {
                        for (k, ck) in c.iter().enumerate().take(lags) {
                            let prev = &done[(r - k - 1) * d..(r - k) * d];
                            for (p, q) in row.iter_mut().zip(prev) {
                                *p -= ck * q;
                            }
                        }
                    }
                }
                target.push(e[t]);
            }
            if let Some(s) = scale {
                // Huber weights w = s/|e| beyond s: rows and targets scaled by √w give ψᵀWψ, ψᵀWe.
                for (r, t) in target.iter_mut().enumerate() {
                    if t.abs() > s {
                        let sw = (s / t.abs()).sqrt();
                        *t *= sw;
                        psi[r * d..(r + 1) * d].iter_mut().for_each(|p| *p *= sw);
                    }
                }
            }
            // The weights are applied to `psi` after the recursion, which needs the unweighted ψ.
            gram.add_rows(&psi, &target);
        }
        gram.finish()
    }

    /// Statistics of the final estimate.
    fn report(
        &self,
        theta: Vec<f64>,
        errors: &'a [Vec<f64>],
        hessian: &DMatrix<f64>,
        iterations: usize,
        termination: Termination,
    ) -> ArmaxFit {
        let n = self.n as f64;
        let d = self.orders.parameters() as f64;
        let sse: f64 = errors
            .iter()
            .flat_map(|e| e[self.start..].iter())
            .map(|e| e * e)
            .sum();
        let loss = sse / n;
        let noise_variance = sse / (n - d);
        let covariance = pseudo_inverse(hessian) * noise_variance;
        let std_errors = (0..covariance.nrows())
            .map(|i| covariance[(i, i)].max(0.0).sqrt())
            .collect();
        let model = split(&theta, self.orders);
        let start = self.start;
        let segment = |x: &'a [f64]| &x[start..];
        let mut fit_percent_prediction = Vec::with_capacity(self.data.len());
        let mut fit_percent_simulation = Vec::with_capacity(self.data.len());
        for (x, e) in self.data.iter().zip(errors) {
            let y = segment(x.y());
            let predicted: Vec<f64> = y.iter().zip(segment(e)).map(|(y, e)| y - e).collect();
            fit_percent_prediction.push(fit_percent(y, &predicted));
            fit_percent_simulation.push(fit_percent(y, &model.simulate(x.u())[self.start..]));
        }
        let segments: Vec<(&[f64], &[f64])> = self
            .data
            .iter()
            .zip(errors)
            .map(|(x, e)| (&e[self.start..], segment(x.u())))
            .collect();
        let gauss = n * ((2.0 * std::f64::consts::PI).ln() + 1.0);
        ArmaxFit {
            orders: self.orders,
            model,
            std_errors,
            covariance: (0..covariance.nrows())
                .map(|i| covariance.row(i).iter().copied().collect())
                .collect(),
            parameters: theta,
            noise_variance,
            loss,
            n_samples: self.n,
            start: self.start,
            fit_percent_prediction,
            fit_percent_simulation,
            aic: n * loss.ln() + 2.0 * d + gauss,
            bic: n * loss.ln() + d * n.ln() + gauss,
            fpe: loss * (1.0 + d / n) / (1.0 - d / n),
            residuals: analyse(&segments),
            iterations,
            termination,
            held_out_loss: None,
        }
    }
}

/// `row -= Σ_{k<K} c_k · (row k+1 before it)`, `done` the rows before `row`: each element
/// kept in a register over the K terms, subtracted in order of k (the same sums as term by
/// term over the row). A fixed K lets the compiler unroll it: this recursion was a third of an
/// order search's time with the row in memory between terms.
#[inline(always)]
fn subtract_lags<const K: usize>(row: &mut [f64], done: &[f64], c: &[f64]) {
    let d = row.len();
    let r = done.len() / d;
    let prev: [&[f64]; K] = std::array::from_fn(|k| &done[(r - k - 1) * d..(r - k) * d]);
    let ck: [f64; K] = std::array::from_fn(|k| c[k]);
    for (i, p) in row.iter_mut().enumerate() {
        let mut v = *p;
        for (c, q) in ck.iter().zip(&prev) {
            v -= c * q[i];
        }
        *p = v;
    }
}

/// Splits `[a…, b…, c…]` into a model.
pub(crate) fn split(theta: &[f64], orders: Orders) -> ArmaxModel {
    let (a, rest) = theta.split_at(orders.na);
    let (b, c) = rest.split_at(orders.nb);
    ArmaxModel {
        a: a.to_vec(),
        b: b.to_vec(),
        c: c.to_vec(),
        nk: orders.nk,
    }
}

/// MATLAB `compare` fit: `100 (1 − ‖y − ŷ‖ / ‖y − mean(y)‖)`.
pub(crate) fn fit_percent(y: &[f64], y_hat: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let err: f64 = y.iter().zip(y_hat).map(|(a, b)| (a - b) * (a - b)).sum();
    let spread: f64 = y.iter().map(|a| (a - mean) * (a - mean)).sum();
    100.0 * (1.0 - (err / spread).sqrt())
}

/// Linear least squares of `y(t)` on φ(t) = [−y lags, u lags, ê lags] for `t >= first` in every
/// trial (`ê` given when `orders.nc > 0`).
fn least_squares(
    data: &[ArmaxData],
    orders: Orders,
    ehat: Option<&[Vec<f64>]>,
    first: usize,
) -> Vec<f64> {
    let Orders { na, nb, nc, nk } = orders;
    let d = orders.parameters();
    let mut gram = Gram::new(d);
    let (mut rows, mut target) = (Vec::new(), Vec::new());
    for (trial, x) in data.iter().enumerate() {
        let (y, u) = (x.y(), x.u());
        rows.clear();
        target.clear();
        for t in first..x.len() {
            for i in 0..na {
                rows.push(-y[t - i - 1]);
            }
            for j in 0..nb {
                rows.push(u[t - nk - j]);
            }
            match ehat {
                Some(ehat) => rows.extend((0..nc).map(|k| ehat[trial][t - k - 1])),
                None => rows.extend(std::iter::repeat_n(0.0, nc)),
            }
            target.push(y[t]);
        }
        gram.add_rows(&rows, &target);
    }
    let (h, g) = gram.finish();
    (pseudo_inverse(&h) * g).iter().copied().collect()
}

/// Accumulates `Σ φφᵀ` and `Σ φ target` over blocks of rows with one matrix product per block
/// (nalgebra's gemm, which hands blocks of more than 5 columns to `matrixmultiply`: the normal
/// equations were 60 % of an order search when summed row by row).
struct Gram {
    h: DMatrix<f64>,
    g: DVector<f64>,
}

impl Gram {
    fn new(d: usize) -> Self {
        Self {
            h: DMatrix::zeros(d, d),
            g: DVector::zeros(d),
        }
    }

    /// Adds the rows of `rows` (row-major, `targets.len()` rows of `d` values).
    fn add_rows(&mut self, rows: &[f64], targets: &[f64]) {
        let (d, n) = (self.h.nrows(), targets.len());
        if n == 0 || d == 0 {
            return;
        }
        // Row-major n × d is column-major d × n: Φᵀ without a copy.
        let phi_t = DMatrixView::from_slice(rows, d, n);
        let phi = DMatrixView::from_slice_with_strides(rows, n, d, d, 1);
        self.h.gemm(1.0, &phi_t, &phi, 1.0);
        self.g
            .gemv(1.0, &phi_t, &DVectorView::from_slice(targets, n), 1.0);
    }

    /// `(H, g)`, H symmetrised (the product's halves may differ in the last bit).
    fn finish(self) -> (DMatrix<f64>, DVector<f64>) {
        let h = (&self.h + self.h.transpose()) * 0.5;
        (h, self.g)
    }
}

/// Pseudo-inverse of a symmetric positive semi-definite matrix, with Jacobi scaling so that the
/// rank cut (relative 1e-12) does not depend on the units of u and y.
fn pseudo_inverse(h: &DMatrix<f64>) -> DMatrix<f64> {
    let s = DVector::from_iterator(
        h.nrows(),
        (0..h.nrows()).map(|i| {
            if h[(i, i)] > 0.0 {
                1.0 / h[(i, i)].sqrt()
            } else {
                0.0
            }
        }),
    );
    let scaled = DMatrix::from_fn(h.nrows(), h.ncols(), |i, j| s[i] * h[(i, j)] * s[j]);
    let svd = scaled.svd(true, true);
    let cut = svd.singular_values.max() * 1e-12;
    let inv = svd
        .pseudo_inverse(cut)
        .unwrap_or_else(|_| DMatrix::zeros(h.nrows(), h.ncols()));
    DMatrix::from_fn(h.nrows(), h.ncols(), |i, j| s[i] * inv[(i, j)] * s[j])
}

/// Reflects roots of `1 + c1 z^-1 + … + c_n z^-n` outside the unit circle to `1/r̄`.
///
/// Returns false (leaving `c` as it is) when the roots cannot be computed: non-finite
/// coefficients or a Schur iteration that does not converge.
fn stabilize_c(c: &mut [f64]) -> bool {
    let Some(roots) = monic_roots(c) else {
        return false;
    };
    if roots.iter().all(|r| r.norm() <= 1.0) {
        return true;
    }
    let mut poly = vec![Complex::new(1.0, 0.0)];
    for r in roots.iter() {
        let r = if r.norm() > 1.0 { r.conj().inv() } else { *r };
        // poly *= (1 − r z^-1)
        poly.push(Complex::new(0.0, 0.0));
        for k in (1..poly.len()).rev() {
            let prev = poly[k - 1];
            poly[k] -= r * prev;
        }
    }
    for (ck, p) in c.iter_mut().zip(&poly[1..]) {
        *ck = p.re;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_keeps_stable_and_flips_unstable_roots() {
        // (1 − 2 z^-1)(1 − 0.5 z^-1) → both roots at 0.5: 1 − z^-1 + 0.25 z^-2.
        let mut c = vec![-2.5, 1.0];
        assert!(stabilize_c(&mut c));
        assert!(
            (c[0] + 1.0).abs() < 1e-12 && (c[1] - 0.25).abs() < 1e-12,
            "{c:?}"
        );
        let mut stable = vec![0.3, -0.1];
        stabilize_c(&mut stable);
        assert_eq!(stable, vec![0.3, -0.1]);
        // Complex pair of radius 1.25 → radius 0.8, same angle: 1 − 2·0.8 cos φ z^-1 + 0.64 z^-2.
        let phi: f64 = 0.7;
        let mut pair = vec![-2.0 * 1.25 * phi.cos(), 1.5625];
        stabilize_c(&mut pair);
        let mut bad = vec![f64::NAN, 1.0];
        assert!(!stabilize_c(&mut bad));
        assert!((pair[0] + 2.0 * 0.8 * phi.cos()).abs() < 1e-12 && (pair[1] - 0.64).abs() < 1e-12);
    }

    #[test]
    fn fit_percent_by_hand() {
        assert_eq!(fit_percent(&[1.0, -1.0], &[1.0, -1.0]), 100.0);
        assert_eq!(fit_percent(&[1.0, -1.0], &[0.0, 0.0]), 0.0);
    }
}
