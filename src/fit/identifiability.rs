//! Identifiability of a fit: standard errors and correlations of the fitted
//! parameters from the Gauss–Newton covariance at the optimum.
//!
//! The fit maximises a weighted mean of per-channel scores. Near the
//! optimum each score is a sum of squared residuals `e_c` of channel `c`:
//!
//! * PCC: `e_c = y_c − (a ŝ_c + b)`, the measurement minus the best affine
//!   map of the simulation (`pcc² = 1 − |e_c|² / SST_c`), so the gain and
//!   offset are nuisance parameters projected out at every point
//!   (variable projection, Golub & Pereyra 1973: the Jacobian of the
//!   projected residual gives the covariance of the other parameters);
//! * RMSD: `e_c = y_c − ŝ_c` (`rmsd = |e_c| / |y_c|`).
//!
//! The objective's local quadratic weight of channel `c` is
//! `ω_c = w_c / (SST_c · pcc_c)` (PCC) or `w_c / (Σy_c² · rmsd_c)` (RMSD),
//! with `w_c` the channel's weight. With `J_c` the central finite-difference
//! Jacobian of `e_c` in log-parameters (relative step 1e-4), the covariance
//! of the log-parameters is the sandwich
//!
//! `Cov = A⁻¹ B A⁻¹`, `A = Σ ω_c J_cᵀJ_c`, `B = Σ ω_c² σ_c² (n_c / n_eff,c) J_cᵀJ_c`,
//!
//! where `σ_c² = |e_c|² / n_c · N / (N − p − q)` is the channel's residual
//! variance (`N = Σ n_c`, `p` free parameters, `q` nuisance parameters:
//! 2 per channel for PCC) and `n_eff,c` the channel's effective number of
//! independent samples (see [`effective_samples`]). With one channel this is
//! the textbook `σ² (JᵀJ)⁻¹ · n / n_eff`. Standard errors of the parameters
//! follow by the delta method (`se_i = θ_i √Cov_ii`); correlations are
//! `Cov_ij / √(Cov_ii Cov_jj)`. A singular `A` (a parameter that does not
//! change the residual) gives no standard errors.

use super::search::FitPlan;
use super::{Criterion, FitError, TargetView};
use crate::sim::simulate_with;
use nalgebra::DMatrix;

/// Pairs with |ρ| above this are flagged as not separately identifiable.
pub const STRONG_CORRELATION: f64 = 0.95;

/// Relative finite-difference step of the Jacobian (in log-parameters).
const STEP: f64 = 1e-4;

/// Standard errors and correlations of the fitted parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Identifiability {
    /// Standard error per free parameter, in its unit (`None`: not
    /// identifiable, the Gauss–Newton matrix is singular).
    pub se: Vec<Option<f64>>,
    /// Correlation matrix of the free parameters (`None` when singular).
    pub correlation: Option<Vec<Vec<f64>>>,
    /// Residual samples N.
    pub samples: usize,
    /// Effective independent samples Σ n_eff,c.
    pub effective_samples: f64,
}

impl Identifiability {
    /// The pairs `(i, j, ρ)`, `i < j`, with |ρ| > [`STRONG_CORRELATION`].
    pub fn strong_pairs(&self) -> Vec<(usize, usize, f64)> {
        let Some(c) = &self.correlation else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for (i, row) in c.iter().enumerate() {
            for (j, &r) in row.iter().enumerate().skip(i + 1) {
                if r.abs() > STRONG_CORRELATION {
                    out.push((i, j, r));
                }
            }
        }
        out
    }
}

/// Effective number of independent samples of a residual series:
/// `n / (1 + 2 Σ_{k=1}^{K} ρ_k)`, with `ρ_k` the sample autocorrelation
/// (mean removed, biased estimator) and `K` the last lag before the first
/// `ρ_k ≤ 0` (the initial positive sequence). Clipped to `[1, n]`.
pub fn effective_samples(e: &[f64]) -> f64 {
    let n = e.len();
    if n < 2 {
        return n as f64;
    }
    let mean = e.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = e.iter().map(|v| v - mean).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum();
    if c0 <= 0.0 {
        return n as f64;
    }
    let mut sum = 0.0;
    for k in 1..n {
        let rho = d[..n - k]
            .iter()
            .zip(&d[k..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / c0;
        if rho <= 0.0 {
            break;
        }
        sum += rho;
    }
    (n as f64 / (1.0 + 2.0 * sum)).clamp(1.0, n as f64)
}

/// `∂f[c][t] / ∂ln θ_i` of the multi-channel function `f` at `theta`,
/// `[i][c][t]`, by central differences of log step [`STEP`].
pub fn log_jacobian<E, F>(f: F, theta: &[f64]) -> Result<Vec<Vec<Vec<f64>>>, E>
where
    F: Fn(&[f64]) -> Result<Vec<Vec<f64>>, E>,
{
    let at = |i: usize, sign: f64| {
        let mut t = theta.to_vec();
        t[i] *= (sign * STEP).exp();
        f(&t)
    };
    let mut jac = Vec::with_capacity(theta.len());
    for i in 0..theta.len() {
        let (up, down) = (at(i, 1.0)?, at(i, -1.0)?);
        jac.push(
            up.iter()
                .zip(&down)
                .map(|(u, d)| {
                    u.iter()
                        .zip(d)
                        .map(|(a, b)| (a - b) / (2.0 * STEP))
                        .collect()
                })
                .collect(),
        );
    }
    Ok(jac)
}

/// The covariance of the module doc from a residual function: `residual(θ)`
/// returns one residual vector per channel, `weights[c]` is `ω_c`,
/// `nuisance` the number `q` of parameters projected out inside the
/// residual. `theta` must be positive (log-parameter differences).
pub fn gauss_newton<F>(
    residual: F,
    theta: &[f64],
    weights: &[f64],
    nuisance: usize,
) -> Result<Identifiability, FitError>
where
    F: Fn(&[f64]) -> Result<Vec<Vec<f64>>, FitError>,
{
    let p = theta.len();
    if theta.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(FitError::Plan(
            "identifiability: parameters must be finite and > 0".into(),
        ));
    }
    let e0 = residual(theta)?;
    if e0.len() != weights.len() {
        return Err(FitError::Plan(format!(
            "identifiability: {} residual channels for {} weights",
            e0.len(),
            weights.len()
        )));
    }
    // jac[i][c][t] = ∂e_c[t] / ∂ln θ_i.
    let jac = log_jacobian(&residual, theta)?;
    let samples: usize = e0.iter().map(Vec::len).sum();
    let dof = samples as f64 - (p + nuisance) as f64;
    if dof <= 0.0 {
        return Err(FitError::Plan(format!(
            "identifiability: {samples} residual samples for {} parameters",
            p + nuisance
        )));
    }
    let mut a = DMatrix::<f64>::zeros(p, p);
    let mut b = DMatrix::<f64>::zeros(p, p);
    let mut effective = 0.0;
    for (c, e) in e0.iter().enumerate() {
        let n = e.len() as f64;
        let n_eff = effective_samples(e);
        effective += n_eff;
        let var = e.iter().map(|v| v * v).sum::<f64>() / n * samples as f64 / dof;
        let w = weights[c];
        for i in 0..p {
            for j in 0..=i {
                let jtj: f64 = jac[i][c].iter().zip(&jac[j][c]).map(|(x, y)| x * y).sum();
                a[(i, j)] += w * jtj;
                b[(i, j)] += w * w * var * (n / n_eff) * jtj;
            }
        }
    }
    for i in 0..p {
        for j in 0..i {
            a[(j, i)] = a[(i, j)];
            b[(j, i)] = b[(i, j)];
        }
    }
    let Some(ainv) = a.cholesky().map(|c| c.inverse()) else {
        return Ok(Identifiability {
            se: vec![None; p],
            correlation: None,
            samples,
            effective_samples: effective,
        });
    };
    let cov = &ainv * b * &ainv;
    let sd: Vec<f64> = (0..p).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
    let correlation = (0..p)
        .map(|i| (0..p).map(|j| cov[(i, j)] / (sd[i] * sd[j])).collect())
        .collect();
    Ok(Identifiability {
        se: theta.iter().zip(&sd).map(|(t, s)| Some(t * s)).collect(),
        correlation: Some(correlation),
        samples,
        effective_samples: effective,
    })
}

/// The identifiability of the plan's fit of `target` at `best` (values of
/// the plan's free parameters), from the residuals of the plan's objective
/// (module doc).
pub fn of_fit(
    plan: &FitPlan,
    view: &TargetView,
    target: usize,
    best: &[f64],
) -> Result<Identifiability, FitError> {
    let model = plan.model.build(view, target)?;
    let free = plan
        .free
        .iter()
        .map(|n| model.param_index(n))
        .collect::<Result<Vec<_>, _>>()?;
    let mut channels = Vec::new();
    for (ch, w) in &plan.objective.weights {
        let c = view.require_channel(ch)?;
        channels.push((model.site_index(ch)?, view.output(target, c)?, *w));
    }
    let input = view.input(target)?;
    let fs = view.index.fs_hz;
    let pcc = plan.objective.criterion == Criterion::Pcc;
    let residual = |point: &[f64]| -> Result<Vec<Vec<f64>>, FitError> {
        let mut v = model.values();
        for (&i, &x) in free.iter().zip(point) {
            v[i] = x;
        }
        let sim = simulate_with(&model, &v, fs, input)?.accel;
        Ok(channels
            .iter()
            .map(|(row, y, _)| residual(plan.objective.criterion, y, &sim[*row]))
            .collect())
    };
    let e0 = residual(best)?;
    let wsum: f64 = channels.iter().map(|c| c.2).sum();
    let weights: Vec<f64> = channels
        .iter()
        .zip(&e0)
        .map(|((_, y, w), e)| {
            let ssr: f64 = e.iter().map(|v| v * v).sum();
            let n = y.len() as f64;
            let ss = if pcc {
                let m = y.iter().sum::<f64>() / n;
                y.iter().map(|v| (v - m).powi(2)).sum::<f64>()
            } else {
                y.iter().map(|v| v * v).sum::<f64>()
            };
            // The score at the optimum: pcc = √(1 − SSR/SST), rmsd = √(SSR/Σy²).
            let score = if pcc {
                (1.0 - ssr / ss).max(f64::MIN_POSITIVE).sqrt()
            } else {
                (ssr / ss).max(f64::MIN_POSITIVE).sqrt()
            };
            w / (wsum * ss * score)
        })
        .collect();
    let nuisance = if pcc { 2 * channels.len() } else { 0 };
    gauss_newton(residual, best, &weights, nuisance)
}

/// The residual of simulation `s` against measurement `y` under
/// `criterion`: for PCC the measurement less the best affine map of the
/// simulation (gain and offset are free in a correlation), for RMSD the
/// plain difference.
pub fn residual(criterion: Criterion, y: &[f64], s: &[f64]) -> Vec<f64> {
    match criterion {
        Criterion::Pcc => {
            let (ga, off) = affine_fit(s, y);
            y.iter().zip(s).map(|(y, s)| y - ga * s - off).collect()
        }
        Criterion::Rmsd => y.iter().zip(s).map(|(y, s)| y - s).collect(),
    }
}

/// Least-squares gain and offset of `y ≈ a s + b` (a = 0 for a constant `s`).
fn affine_fit(s: &[f64], y: &[f64]) -> (f64, f64) {
    let n = s.len() as f64;
    let (ms, my) = (s.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in s.iter().zip(y) {
        sxy += (a - ms) * (b - my);
        sxx += (a - ms) * (a - ms);
    }
    let a = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (a, my - a * ms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Smooth regressors (slow enough that their autocorrelation is near 1
    /// over the residual's correlation length, as a simulated response's
    /// sensitivities are).
    fn design(n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, 2, |t, j| {
            let x = t as f64 / n as f64;
            if j == 0 {
                1.0 + x
            } else {
                (std::f64::consts::TAU * x).sin()
            }
        })
    }

    fn ar1(n: usize, phi: f64, sd: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let normal = Normal::new(0.0, sd).unwrap();
        let mut e = vec![0.0; n];
        let mut prev = normal.sample(rng) / (1.0 - phi * phi).sqrt();
        for v in e.iter_mut() {
            prev = phi * prev + normal.sample(rng);
            *v = prev;
        }
        e
    }

    fn lls(x: &DMatrix<f64>, y: &[f64]) -> Vec<f64> {
        let xtx = x.transpose() * x;
        let xty = x.transpose() * DVector::from_column_slice(y);
        xtx.cholesky()
            .unwrap()
            .solve(&xty)
            .iter()
            .copied()
            .collect()
    }

    fn linear_residual<'a>(
        x: &'a DMatrix<f64>,
        y: &'a [f64],
    ) -> impl Fn(&[f64]) -> Result<Vec<Vec<f64>>, FitError> + 'a {
        move |th: &[f64]| {
            let pred = x * DVector::from_column_slice(th);
            Ok(vec![y
                .iter()
                .zip(pred.iter())
                .map(|(a, b)| a - b)
                .collect()])
        }
    }

    #[test]
    fn linear_least_squares_covariance_matches_the_analytic_one() {
        let n = 400;
        let x = design(n);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let truth = [2.0, 3.0];
        let noise = ar1(n, 0.6, 0.05, &mut rng);
        let y: Vec<f64> = (0..n)
            .map(|t| truth[0] * x[(t, 0)] + truth[1] * x[(t, 1)] + noise[t])
            .collect();
        let th = lls(&x, &y);
        let got = gauss_newton(linear_residual(&x, &y), &th, &[1.0], 0).unwrap();
        // Analytic: s² (XᵀX)⁻¹ · n / n_eff.
        let e: Vec<f64> = linear_residual(&x, &y)(&th).unwrap().remove(0);
        let s2 = e.iter().map(|v| v * v).sum::<f64>() / (n - 2) as f64;
        let n_eff = effective_samples(&e);
        let cov = (x.transpose() * &x).try_inverse().unwrap() * s2 * (n as f64 / n_eff);
        for i in 0..2 {
            let want = cov[(i, i)].sqrt();
            let se = got.se[i].unwrap();
            assert!((se - want).abs() < 1e-6 * want, "se {i}: {se} vs {want}");
        }
        let rho = cov[(0, 1)] / (cov[(0, 0)] * cov[(1, 1)]).sqrt();
        let c = got.correlation.as_ref().unwrap();
        assert!((c[0][1] - rho).abs() < 1e-6 && (c[1][0] - rho).abs() < 1e-6);
        assert!((c[0][0] - 1.0).abs() < 1e-12);
        assert_eq!(got.samples, n);
        assert!((got.effective_samples - n_eff).abs() < 1e-12);
    }

    #[test]
    fn effective_samples_of_ar1_noise_match_the_analytic_ratio() {
        // n_eff / n = (1 − φ) / (1 + φ) for an AR(1) process.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for phi in [0.0, 0.5, 0.9] {
            let n = 200_000;
            let e = ar1(n, phi, 1.0, &mut rng);
            let got = effective_samples(&e) / n as f64;
            let want = (1.0 - phi) / (1.0 + phi);
            assert!(
                (got - want).abs() < 0.05 * want + 0.01,
                "φ {phi}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn standard_errors_match_the_spread_of_refits_on_independent_noise() {
        // Monte Carlo: 1000 data sets with AR(1) noise (φ = 0.7), each
        // refitted; the mean SE must match the SD of the refits within 10 %
        // (the SD of 1000 refits is itself uncertain by ≈ 2.2 %).
        let (n, reps, phi) = (600, 1000, 0.7);
        let x = design(n);
        let truth = [2.0, 3.0];
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut fits = Vec::new();
        let mut ses = [0.0; 2];
        for _ in 0..reps {
            let noise = ar1(n, phi, 0.05, &mut rng);
            let y: Vec<f64> = (0..n)
                .map(|t| truth[0] * x[(t, 0)] + truth[1] * x[(t, 1)] + noise[t])
                .collect();
            let th = lls(&x, &y);
            let id = gauss_newton(linear_residual(&x, &y), &th, &[1.0], 0).unwrap();
            for (s, v) in ses.iter_mut().zip(&id.se) {
                *s += v.unwrap() / reps as f64;
            }
            fits.push(th);
        }
        for i in 0..2 {
            let m = fits.iter().map(|f| f[i]).sum::<f64>() / reps as f64;
            let sd =
                (fits.iter().map(|f| (f[i] - m).powi(2)).sum::<f64>() / (reps - 1) as f64).sqrt();
            assert!(
                (ses[i] / sd - 1.0).abs() < 0.10,
                "parameter {i}: mean SE {} vs SD of refits {sd}",
                ses[i]
            );
        }
    }

    #[test]
    fn a_parameter_without_effect_has_no_standard_error() {
        let residual = |th: &[f64]| Ok(vec![vec![th[0] - 1.0, th[0] - 2.0, th[0] + 0.5]]);
        let id = gauss_newton(residual, &[1.0, 5.0], &[1.0], 0).unwrap();
        assert_eq!(id.se, vec![None, None]);
        assert!(id.correlation.is_none());
    }

    #[test]
    fn collinear_parameters_are_flagged() {
        // e = y − (θ0 + 0.99 θ1 + small) x: θ0 and θ1 nearly interchangeable.
        let n = 200;
        let x: Vec<f64> = (0..n).map(|t| (t as f64 * 0.1).sin()).collect();
        let z: Vec<f64> = (0..n).map(|t| (t as f64 * 0.37).cos()).collect();
        let residual = |th: &[f64]| {
            Ok(vec![(0..n)
                .map(|t| {
                    (t as f64 * 0.7).sin() * 0.01
                        - (th[0] + 0.99 * th[1]) * x[t]
                        - th[1] * 0.01 * z[t]
                })
                .collect()])
        };
        let id = gauss_newton(residual, &[1.0, 1.0], &[1.0], 0).unwrap();
        let pairs = id.strong_pairs();
        assert_eq!(pairs.len(), 1, "{:?}", id.correlation);
        assert_eq!((pairs[0].0, pairs[0].1), (0, 1));
        assert!(pairs[0].2 < -0.95);
    }
}
