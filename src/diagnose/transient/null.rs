//! The null distribution of the gap statistic, made once the base model is
//! fitted.
//!
//! The null distribution of the gap statistic `Q = Σ residual² / Σ se²`
//! must include the fitting step: trial-to-trial scatter lies
//! partly in the model's own parameter space, so the fit half absorbs its
//! half's scatter into the fitted parameters and a *correct* model's
//! held-out residual carries both halves' scatter while the floor counts
//! only the test half's (Q ≈ 2 under the null, not 1). [`Design::set_null`]
//! makes the null by a parametric bootstrap of the whole held-out
//! procedure: synthetic trials are the base model's prediction plus each
//! subject's own trial-residual deviations (from the subject's mean
//! residual, scaled by √(n/(n − 1)) to the sample variance), permuted over
//! the trials and sign-flipped at random (so that the two halves' scatter
//! is independent, as in the data); the refit of the fit half from the
//! optimum is the linearised least-squares step of the RMSD objective
//! (Gauss–Newton with the log-parameter sensitivities of the fit-half
//! prediction, channel weights reweighted at the refit as the objective's
//! gradient does), and the synthetic test half is scored with the
//! sensitivities of the test-half prediction against the floor of its own
//! synthetic trials. The linear step stands for the polish's refit
//! because the scatter moves the parameters by a few percent; the
//! calibration is checked end to end by the false-alarm rate on generated
//! `none` campaigns (`tests/diagnose_null.rs`).

use super::design::{Design, NullStats};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::stats::{self, solve_psd};
use nalgebra::{DMatrix, DVector};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the base model's predictions of one subject's half averages move
/// with its free parameters at the fit-half optimum: what the linearised
/// refit of the null needs ([`Design::set_null`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// `∂ prediction / ∂ ln θ_p` of the fit-half average, `[p][k][sample]`
    /// (k: position among the scored channels).
    pub fit: Vec<Vec<Vec<f64>>>,
    /// The same for the test-half average.
    pub test: Vec<Vec<Vec<f64>>>,
    /// `Σ measured²` of the fit-half average per scored channel (the RMSD
    /// objective's normaliser).
    pub fit_energy: Vec<f64>,
}

impl Design {
    /// Sets the null distribution of `Q` per scored channel by the
    /// parametric bootstrap of the module doc (`null_splits` replicates,
    /// seeded: deterministic): `residuals` as for [`Design::set_floor`],
    /// `sens[s]` subject `s`'s sensitivities at its fit-half optimum.
    pub fn set_null(
        &mut self,
        residuals: &[Vec<Vec<Vec<f64>>>],
        sens: &[Sensitivity],
    ) -> Result<(), DiagnoseError> {
        if residuals.len() != self.subjects.len() || sens.len() != self.subjects.len() {
            return Err(DiagnoseError::Design(format!(
                "null: {} residual sets and {} sensitivities for {} subjects",
                residuals.len(),
                sens.len(),
                self.subjects.len()
            )));
        }
        let pools: Vec<Pool> = self
            .subjects
            .iter()
            .zip(residuals)
            .zip(sens)
            .map(|((s, r), j)| Pool::new(&s.test_trials, r, j))
            .collect();
        self.null = bootstrap_null(&pools, self.null_splits);
        Ok(())
    }
}

/// One subject's part of the bootstrap: its scaled trial-residual
/// deviations, its split and the pieces of its linearised refit.
struct Pool<'a> {
    /// `(r_i − r̄) · √(n/(n − 1))`, `[trial][k][sample]`.
    dev: Vec<Vec<Vec<f64>>>,
    /// Positions of the test-half trials (the rest are the fit half).
    test: Vec<bool>,
    sens: &'a Sensitivity,
    /// `J_kᵀ J_k` of the fit-half sensitivities per channel.
    gram: Vec<DMatrix<f64>>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<'a> Pool<'a> {
    fn new(test_trials: &[usize], residuals: &[Vec<Vec<f64>>], sens: &'a Sensitivity) -> Self {
        let n = residuals.len();
        let scale = (n as f64 / (n as f64 - 1.0).max(1.0)).sqrt();
        let channels = residuals.first().map_or(0, Vec::len);
        let mean: Vec<Vec<f64>> = (0..channels)
            .map(|k| {
                let mut m = vec![0.0; residuals[0][k].len()];
                for r in residuals {
                    m.iter_mut()
                        .zip(&r[k])
                        .for_each(|(a, v)| *a += v / n as f64);
                }
                m
            })
            .collect();
        let dev = residuals
            .iter()
            .map(|trial| {
                trial
                    .iter()
                    .zip(&mean)
                    .map(|(r, m)| r.iter().zip(m).map(|(v, m)| (v - m) * scale).collect())
                    .collect()
            })
            .collect();
        let p = sens.fit.len();
        let gram = (0..channels)
            .map(|k| DMatrix::from_fn(p, p, |i, j| dot(&sens.fit[i][k], &sens.fit[j][k])))
            .collect();
        Pool {
            dev,
            test: (0..n).map(|i| test_trials.contains(&i)).collect(),
            sens,
            gram,
        }
    }

    /// The refit's step `δ` (log parameters) from the fit-half residual
    /// `e[k][sample]`: the RMSD objective `Σ_k sqrt(E_k / M_k)` is
    /// stationary where `Σ_k J_kᵀ (e_k − J_k δ) / sqrt(E_k M_k) = 0`, so
    /// weighted least squares reweighted at its own refit (three rounds).
    fn refit_step(&self, e: &[Vec<f64>]) -> DVector<f64> {
        let p = self.sens.fit.len();
        let jte: Vec<DVector<f64>> = e
            .iter()
            .enumerate()
            .map(|(k, ek)| DVector::from_fn(p, |i, _| dot(&self.sens.fit[i][k], ek)))
            .collect();
        let ete: Vec<f64> = e.iter().map(|ek| dot(ek, ek)).collect();
        let mut delta = DVector::zeros(p);
        for _ in 0..3 {
            let mut a = DMatrix::zeros(p, p);
            let mut b = DVector::zeros(p);
            for k in 0..e.len() {
                let energy =
                    ete[k] - 2.0 * delta.dot(&jte[k]) + (&self.gram[k] * &delta).dot(&delta);
                let w = 1.0 / (energy.max(1e-300) * self.sens.fit_energy[k]).sqrt();
                a += &self.gram[k] * w;
                b += &jte[k] * w;
            }
            delta = solve_psd(a, &b);
        }
        delta
    }
}

/// The bootstrap null of `Q` per channel over `pools` (one per subject):
/// per replicate and subject, the trials' deviations permuted and
/// sign-flipped, the fit half refitted ([`Pool::refit_step`]), the test
/// half's residual against the floor of its own synthetic trials; with
/// each subject's mean held-out residual energy.
fn bootstrap_null(pools: &[Pool], replicates: usize) -> Vec<NullStats> {
    let channels = pools
        .first()
        .and_then(|p| p.dev.first())
        .map_or(0, Vec::len);
    let mut rng = ChaCha8Rng::seed_from_u64(0x6469_6167);
    let mut q = vec![Vec::with_capacity(replicates); channels];
    let mut energy = vec![Vec::with_capacity(replicates); channels];
    let mut expected = vec![vec![0.0; pools.len()]; channels];
    for _ in 0..replicates {
        let mut num = vec![0.0; channels];
        let mut den = vec![0.0; channels];
        for (s, pool) in pools.iter().enumerate() {
            let n = pool.dev.len();
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            let signs: Vec<f64> = (0..n)
                .map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 })
                .collect();
            let n_test = pool.test.iter().filter(|&&t| t).count() as f64;
            let n_fit = n as f64 - n_test;
            let len = pool.dev[0][0].len();
            let mut e_fit = vec![vec![0.0; len]; channels];
            let mut e_test = vec![vec![0.0; len]; channels];
            for (j, &i) in order.iter().enumerate() {
                let (half, m) = if pool.test[j] {
                    (&mut e_test, n_test)
                } else {
                    (&mut e_fit, n_fit)
                };
                for (h, d) in half.iter_mut().zip(&pool.dev[i]) {
                    h.iter_mut()
                        .zip(d)
                        .for_each(|(a, v)| *a += signs[j] * v / m);
                }
            }
            let delta = pool.refit_step(&e_fit);
            for k in 0..channels {
                // The floor: se² of the synthetic test half's mean.
                for (j, &i) in order.iter().enumerate().filter(|(j, _)| pool.test[*j]) {
                    den[k] += pool.dev[i][k]
                        .iter()
                        .zip(&e_test[k])
                        .map(|(v, m)| (signs[j] * v - m).powi(2))
                        .sum::<f64>()
                        / (n_test * (n_test - 1.0));
                }
                let mut r = e_test[k].clone();
                for (p, dp) in delta.iter().enumerate() {
                    r.iter_mut()
                        .zip(&pool.sens.test[p][k])
                        .for_each(|(a, j)| *a -= dp * j);
                }
                let e = dot(&r, &r);
                num[k] += e;
                expected[k][s] += e / replicates as f64;
            }
        }
        for k in 0..channels {
            q[k].push(num[k] / den[k]);
            energy[k].push(num[k]);
        }
    }
    let level = 1.0 - stats::GAP_ALPHA / channels.max(1) as f64;
    q.into_iter()
        .zip(&energy)
        .zip(expected)
        .map(|((q, e), expected_energy)| NullStats {
            critical: stats::quantile(&q, level),
            n_eff: satterthwaite(e),
            q,
            expected_energy,
        })
        .collect()
}

/// Satterthwaite's degrees of freedom `2 mean² / var` of a positive
/// statistic's replicates.
fn satterthwaite(v: &[f64]) -> f64 {
    let (mean, sd) = stats::mean_sd(v);
    2.0 * mean * mean / (sd * sd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{ChiSquared, Distribution, StandardNormal};

    #[test]
    fn satterthwaite_recovers_the_degrees_of_freedom_of_a_scaled_chi_square() {
        // 3·χ²₁₂: mean 36, variance 9·24 — ν = 2·36²/216 = 12.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let chi = ChiSquared::new(12.0).unwrap();
        let v: Vec<f64> = (0..20_000).map(|_| 3.0 * chi.sample(&mut rng)).collect();
        let nu = satterthwaite(&v);
        assert!((nu - 12.0).abs() < 0.5, "{nu}");
    }

    /// Regression (the truths that lost significance): `n_eff`
    /// is the freedom of the held-out residual energy, not that of `Q`,
    /// whose floor from four test trials widens it. White trial deviations,
    /// no parameter to refit: the reference is the Satterthwaite ν of the
    /// test half's residual energy over the bootstrap's exact distribution
    /// (every choice of four of the eight deviations for the test half,
    /// every sign of each, equally likely), enumerated here.
    #[test]
    fn null_n_eff_counts_the_residual_energy_not_the_floor() {
        let (trials, len) = (8, 60);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let residuals: Vec<Vec<Vec<f64>>> = (0..trials)
            .map(|_| vec![(0..len).map(|_| StandardNormal.sample(&mut rng)).collect()])
            .collect();
        // One parameter the predictions do not depend on: the refit stays put.
        let sens = Sensitivity {
            fit: vec![vec![vec![0.0; len]]],
            test: vec![vec![vec![0.0; len]]],
            fit_energy: vec![1.0],
        };
        let test: Vec<usize> = (1..trials).step_by(2).collect();
        let pools = vec![Pool::new(&test, &residuals, &sens)];
        let dev: Vec<&[f64]> = pools[0].dev.iter().map(|t| t[0].as_slice()).collect();
        let mut exact = Vec::new();
        for set in (0u32..1 << trials).filter(|m| m.count_ones() == 4) {
            let chosen: Vec<usize> = (0..trials).filter(|i| set >> i & 1 == 1).collect();
            for signs in 0u32..16 {
                let mut e = vec![0.0; len];
                for (b, &i) in chosen.iter().enumerate() {
                    let s = if signs >> b & 1 == 1 { -0.25 } else { 0.25 };
                    e.iter_mut().zip(dev[i]).for_each(|(a, v)| *a += s * v);
                }
                exact.push(dot(&e, &e));
            }
        }
        let reference = satterthwaite(&exact);
        let null = bootstrap_null(&pools, 4000);
        let n = null[0].n_eff;
        assert!((n / reference - 1.0).abs() < 0.1, "{n} against {reference}");
        // Q's own spread says markedly fewer.
        let (m, sd) = stats::mean_sd(&null[0].q);
        let from_q = 2.0 * m * m / (sd * sd);
        assert!(from_q < 0.85 * reference, "{from_q} against {reference}");
    }
}
