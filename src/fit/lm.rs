//! Trial-by-trial least squares: a model fitted to a group of single
//! trials at once (a subject's rides, or one ride), each trial simulated
//! with its own measured seat input, by Levenberg–Marquardt on the residual
//! vector of all its trials from one start ([`LmJob`], one work item).
//!
//! Residuals, for trial `t` of `T`, scored channel `c` with weight `w_c`
//! (sum `W`), samples after the first [`WARMUP_S`]:
//! - `rmsd`: `sqrt(w_c / (W T)) · (s − m) / ‖m‖`, so the cost is the mean
//!   over trials of the weighted sum of squared normalised RMSDs (seed 002
//!   eq. 1);
//! - `pcc`: `sqrt(w_c / (2 W T)) · (ŝ − m̂)` with `x̂ = (x − x̄) / ‖x − x̄‖`,
//!   so the cost is the mean weighted `1 − PCC` (`‖ŝ − m̂‖² = 2 − 2 PCC`).
//!
//! The search runs in log-parameter space (stiffness and damping span
//! decades and stay positive), clamped to the bounds; sensitivities are
//! forward differences. Hand-written rather than the `levenberg-marquardt`
//! crate: that crate factorises the whole m × n Jacobian (MINPACK's QR),
//! here m ≈ 10⁶ residuals (9 rides × 3 channels × 32 768 samples), while
//! the normal equations need only the n × n `JᵀJ`, accumulated trial by
//! trial without storing `J`.

use super::job::ModelSpec;
use super::objective::{Criterion, Objective, PointScore};
use super::FitError;
use crate::metrics::Scores;
use crate::model::Model;
use crate::sim::Discrete;
use crate::targets::TargetView;
use crate::work::Item;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Start of every trial left out of the residuals and scores, s: the model
/// starts from rest, the measured body was already moving (a
/// well-damped body mode has decayed to under 1 % within a second).
pub const WARMUP_S: f64 = 1.0;

/// A step that lowers the cost by less than this share ends the search
/// (the scores then agree to far more digits than they are reported with).
const REL_TOL: f64 = 1e-9;

/// Relative forward-difference step in log-parameter space.
const FD_STEP: f64 = 1e-6;

/// One trial of a group, ready to simulate.
struct Trial<'a> {
    model: Model,
    input: &'a [f64],
    /// Measured series of the scored channels.
    measured: Vec<&'a [f64]>,
    /// Model output rows of the scored channels.
    rows: Vec<usize>,
}

/// The residuals and scores of a model on a group of trial targets.
pub struct TrialSet<'a> {
    trials: Vec<Trial<'a>>,
    free: Vec<usize>,
    weights: Vec<f64>,
    criterion: Criterion,
    fs: f64,
    skip: usize,
}

impl<'a> TrialSet<'a> {
    /// Prepares the trials `targets` of `view` for model `spec` with the
    /// parameters `free` varying. Errors: a channel the model or the
    /// targets lack, a trial shorter than the warm-up, an empty group.
    pub fn new(
        spec: &ModelSpec,
        view: &TargetView<'a>,
        targets: &[usize],
        free: &[String],
        objective: &Objective,
    ) -> Result<Self, FitError> {
        if targets.is_empty() {
            return Err(FitError::Plan(
                "a trial group needs at least one trial".into(),
            ));
        }
        let fs = view.index.fs_hz;
        let skip = (WARMUP_S * fs).round() as usize;
        let mut trials = Vec::with_capacity(targets.len());
        let mut free_idx = Vec::new();
        for (i, &t) in targets.iter().enumerate() {
            let model = spec.build(view, t)?;
            if i == 0 {
                free_idx = free
                    .iter()
                    .map(|n| model.param_index(n))
                    .collect::<Result<Vec<_>, _>>()?;
            }
            let mut measured = Vec::new();
            let mut rows = Vec::new();
            for (ch, _) in &objective.weights {
                let c = view.channel(ch).ok_or_else(|| {
                    FitError::Plan(format!(
                        "the targets have no channel `{ch}` (they have {:?})",
                        view.index.channels
                    ))
                })?;
                rows.push(model.site_index(ch)?);
                measured.push(view.output(t, c)?);
            }
            let input = view.input(t)?;
            if input.len() <= skip + 2 {
                return Err(FitError::Plan(format!(
                    "target `{}` has {} samples, fewer than the {WARMUP_S} s warm-up needs",
                    view.meta(t)?.id,
                    input.len()
                )));
            }
            trials.push(Trial {
                model,
                input,
                measured,
                rows,
            });
        }
        let weights: Vec<f64> = objective.weights.iter().map(|(_, w)| *w).collect();
        if weights.is_empty() || weights.iter().sum::<f64>() <= 0.0 {
            return Err(FitError::Plan("the objective scores no channel".into()));
        }
        Ok(TrialSet {
            trials,
            free: free_idx,
            weights,
            criterion: objective.criterion,
            fs,
            skip,
        })
    }

    /// Number of free parameters.
    pub fn dims(&self) -> usize {
        self.free.len()
    }

    /// Number of trials.
    pub fn len(&self) -> usize {
        self.trials.len()
    }

    /// Whether the group is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.trials.is_empty()
    }

    /// Simulated series of trial `t`'s scored channels at `point`.
    fn simulate(&self, t: usize, point: &[f64]) -> Result<Vec<Vec<f64>>, FitError> {
        let tr = &self.trials[t];
        let mut v = tr.model.values();
        for (&i, &x) in self.free.iter().zip(point) {
            v[i] = x;
        }
        let d = Discrete::new(&tr.model, &v, 1.0 / self.fs)?;
        let mut out = vec![vec![0.0; tr.input.len()]; d.cy.nrows()];
        d.run_into(tr.input, &mut out);
        Ok(tr
            .rows
            .iter()
            .map(|&r| std::mem::take(&mut out[r]))
            .collect())
    }

    /// Residuals of trial `t` at `point`, appended to `out`.
    fn residuals_into(&self, t: usize, point: &[f64], out: &mut Vec<f64>) -> Result<(), FitError> {
        let sims = self.simulate(t, point)?;
        let wsum: f64 = self.weights.iter().sum();
        let nt = self.trials.len() as f64;
        for ((s, m), w) in sims.iter().zip(&self.trials[t].measured).zip(&self.weights) {
            let (s, m) = (&s[self.skip..], &m[self.skip..]);
            match self.criterion {
                Criterion::Rmsd => {
                    let norm = m.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let k = (w / (wsum * nt)).sqrt() / norm;
                    out.extend(s.iter().zip(m).map(|(a, b)| k * (a - b)));
                }
                Criterion::Pcc => {
                    let centred = |x: &[f64]| {
                        let mean = x.iter().sum::<f64>() / x.len() as f64;
                        let norm = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>().sqrt();
                        (mean, if norm > 0.0 { 1.0 / norm } else { 0.0 })
                    };
                    let ((ms, ks), (mm, km)) = (centred(s), centred(m));
                    let k = (w / (2.0 * wsum * nt)).sqrt();
                    out.extend(
                        s.iter()
                            .zip(m)
                            .map(|(a, b)| k * ((a - ms) * ks - (b - mm) * km)),
                    );
                }
            }
        }
        Ok(())
    }

    /// The cost (sum of squared residuals over every trial) at `point`.
    pub fn cost(&self, point: &[f64]) -> Result<f64, FitError> {
        let mut r = Vec::new();
        let mut cost = 0.0;
        for t in 0..self.trials.len() {
            r.clear();
            self.residuals_into(t, point, &mut r)?;
            cost += r.iter().map(|v| v * v).sum::<f64>();
        }
        Ok(cost)
    }

    /// Scores of every trial at `point` (after the warm-up), in group order.
    pub fn scores(&self, point: &[f64]) -> Result<Vec<PointScore>, FitError> {
        let wsum: f64 = self.weights.iter().sum();
        (0..self.trials.len())
            .map(|t| {
                let sims = self.simulate(t, point)?;
                let mut pcc = Vec::new();
                let mut rmsd = Vec::new();
                for (s, m) in sims.iter().zip(&self.trials[t].measured) {
                    let sc = crate::metrics::scores(&m[self.skip..], &s[self.skip..]).or_else(
                        |_| -> Result<Scores, FitError> {
                            // A simulation that does not move has no correlation.
                            Ok(Scores {
                                pcc: 0.0,
                                rmsd: crate::metrics::rmsd(&m[self.skip..], &s[self.skip..])?,
                            })
                        },
                    )?;
                    pcc.push(sc.pcc);
                    rmsd.push(sc.rmsd);
                }
                let per = match self.criterion {
                    Criterion::Pcc => &pcc,
                    Criterion::Rmsd => &rmsd,
                };
                let mean = per
                    .iter()
                    .zip(&self.weights)
                    .map(|(v, w)| v * w)
                    .sum::<f64>()
                    / wsum;
                Ok(PointScore {
                    objective: match self.criterion {
                        Criterion::Pcc => mean,
                        Criterion::Rmsd => 1.0 - mean,
                    },
                    pcc,
                    rmsd,
                })
            })
            .collect()
    }

    /// `JᵀJ`, `Jᵀr` and the cost at log-point `x` (forward differences in
    /// log space), accumulated trial by trial; also the evaluations spent.
    fn normal_equations(
        &self,
        x: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<(DMatrix<f64>, DVector<f64>, f64, u64), FitError> {
        let n = x.len();
        let mut jtj = DMatrix::zeros(n, n);
        let mut jtr = DVector::zeros(n);
        let mut cost = 0.0;
        let base = point_of(x, lower, upper);
        let mut r0 = Vec::new();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); n];
        let mut steps = vec![0.0; n];
        for t in 0..self.trials.len() {
            r0.clear();
            self.residuals_into(t, &base, &mut r0)?;
            cost += r0.iter().map(|v| v * v).sum::<f64>();
            for (i, col) in cols.iter_mut().enumerate() {
                let mut xi = x.to_vec();
                // Step inwards at the upper bound so the point moves.
                let h = if x[i] + FD_STEP > upper[i].ln() {
                    -FD_STEP
                } else {
                    FD_STEP
                };
                xi[i] += h;
                steps[i] = h;
                col.clear();
                self.residuals_into(t, &point_of(&xi, lower, upper), col)?;
                col.iter_mut().zip(&r0).for_each(|(c, r)| *c = (*c - r) / h);
            }
            for i in 0..n {
                jtr[i] += dot(&cols[i], &r0);
                for j in 0..=i {
                    let v = dot(&cols[i], &cols[j]);
                    jtj[(i, j)] += v;
                    if i != j {
                        jtj[(j, i)] += v;
                    }
                }
            }
        }
        Ok((jtj, jtr, cost, ((n + 1) * self.trials.len()) as u64))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The parameter point of log-point `x`, clamped to the bounds.
fn point_of(x: &[f64], lower: &[f64], upper: &[f64]) -> Vec<f64> {
    x.iter()
        .zip(lower.iter().zip(upper))
        .map(|(l, (lo, hi))| l.exp().clamp(*lo, *hi))
        .collect()
}

/// What a Levenberg–Marquardt run found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmFit {
    /// Best point (values of the free parameters).
    pub best: Vec<f64>,
    /// Its cost (sum of squared residuals, see the module doc).
    pub cost: f64,
    /// Scores of each trial of the group at the best point.
    pub scores: Vec<PointScore>,
    /// Gauss–Newton `JᵀJ` in log-parameter space at the best point, row-major
    /// (its inverse times the residual variance is the local covariance).
    pub jtj: Vec<f64>,
    /// Residuals in the cost.
    pub residuals: u64,
    /// Accepted steps.
    pub iterations: u64,
    /// Trial simulations spent.
    pub evaluations: u64,
}

/// Minimises the cost of `set` from `start` inside [`lower`, `upper`] with
/// at most `max_iters` accepted steps.
pub fn levenberg_marquardt(
    set: &TrialSet,
    start: &[f64],
    lower: &[f64],
    upper: &[f64],
    max_iters: u64,
) -> Result<LmFit, FitError> {
    let n = set.dims();
    if start.len() != n
        || lower.len() != n
        || upper.len() != n
        || lower.iter().zip(upper).any(|(l, u)| !(*l > 0.0 && u >= l))
    {
        return Err(FitError::Plan(
            "Levenberg–Marquardt: start and bounds must match the free parameters, 0 < lower <= upper"
                .into(),
        ));
    }
    let mut x: Vec<f64> = point_of(
        &start.iter().map(|v| v.ln()).collect::<Vec<_>>(),
        lower,
        upper,
    )
    .iter()
    .map(|v| v.ln())
    .collect();
    let mut lambda = 1e-3;
    let mut evaluations = 0u64;
    let mut iterations = 0u64;
    let (mut jtj, mut jtr, mut cost, e) = set.normal_equations(&x, lower, upper)?;
    evaluations += e;
    'outer: while iterations < max_iters {
        // Up to 12 damping increases per step (λ grows 4× each).
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let delta = chol.solve(&(-&jtr));
            let trial: Vec<f64> = point_of(
                &x.iter()
                    .zip(delta.iter())
                    .map(|(a, b)| a + b)
                    .collect::<Vec<_>>(),
                lower,
                upper,
            )
            .iter()
            .map(|v| v.ln())
            .collect();
            let step = trial
                .iter()
                .zip(&x)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            if step < 1e-10 {
                break 'outer;
            }
            let c = set.cost(&point_of(&trial, lower, upper))?;
            evaluations += set.len() as u64;
            if c < cost {
                let relative = (cost - c) / cost.max(f64::MIN_POSITIVE);
                x = trial;
                iterations += 1;
                lambda = (lambda / 3.0).max(1e-12);
                let (a, b, c2, e) = set.normal_equations(&x, lower, upper)?;
                evaluations += e;
                (jtj, jtr, cost) = (a, b, c2);
                if relative < REL_TOL || step < 1e-9 {
                    break 'outer;
                }
                continue 'outer;
            }
            lambda *= 4.0;
        }
        break;
    }
    let best = point_of(&x, lower, upper);
    let scores = set.scores(&best)?;
    evaluations += set.len() as u64;
    let residuals = set
        .trials
        .iter()
        .map(|t| ((t.input.len() - set.skip) * t.rows.len()) as u64)
        .sum();
    Ok(LmFit {
        best,
        cost,
        scores,
        jtj: jtj.transpose().iter().copied().collect(),
        residuals,
        iterations,
        evaluations,
    })
}

/// Fit a model to a group of trial targets by Levenberg–Marquardt from one
/// start: one start of a multi-start search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmJob {
    /// The model.
    pub model: ModelSpec,
    /// The group's trial targets.
    pub targets: Vec<usize>,
    /// Names of the free parameters.
    pub free: Vec<String>,
    /// Start point.
    pub start: Vec<f64>,
    /// Lower bounds (> 0).
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
    /// Accepted steps at most.
    pub max_iters: u64,
    /// What is scored.
    pub objective: Objective,
}

impl Item for LmJob {
    const KIND: &'static str = "Lm";
    type Output = LmFit;
    type Error = FitError;

    fn evaluate(&self, view: &TargetView) -> Result<LmFit, FitError> {
        let set = TrialSet::new(
            &self.model,
            view,
            &self.targets,
            &self.free,
            &self.objective,
        )?;
        levenberg_marquardt(&set, &self.start, &self.lower, &self.upper, self.max_iters)
    }

    fn check(&self, fit: &LmFit) -> Result<(), String> {
        let n = self.free.len();
        let finite = fit.best.iter().chain(&fit.jtj).all(|v| v.is_finite())
            && fit.cost.is_finite()
            && fit.scores.iter().all(|s| {
                s.objective.is_finite() && s.pcc.iter().chain(&s.rmsd).all(|v| v.is_finite())
            });
        if fit.best.len() != n
            || fit.jtj.len() != n * n
            || fit.scores.len() != self.targets.len()
            || !finite
        {
            Err("Levenberg–Marquardt result is malformed or not finite".into())
        } else {
            Ok(())
        }
    }
}

/// `count` points of the Halton sequence in `dims` dimensions (bases the
/// first primes, the first point of the sequence skipped), each coordinate
/// in (0, 1): a space-filling, deterministic set of starts. Hand-written:
/// the radical inverse is five lines.
pub fn halton(count: usize, dims: usize) -> Vec<Vec<f64>> {
    const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];
    let base = |d: usize| {
        PRIMES.get(d).copied().unwrap_or_else(|| {
            // Beyond 16 dimensions: the next primes by trial division.
            (54u64..)
                .filter(|n| (2..*n).take_while(|p| p * p <= *n).all(|p| n % p != 0))
                .nth(d - PRIMES.len())
                .unwrap_or(2)
        })
    };
    (1..=count as u64)
        .map(|i| {
            (0..dims)
                .map(|d| {
                    let b = base(d);
                    let (mut f, mut r, mut k) = (1.0, 0.0, i);
                    while k > 0 {
                        f /= b as f64;
                        r += f * (k % b) as f64;
                        k /= b;
                    }
                    r
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_is_the_radical_inverse() {
        let h = halton(4, 2);
        assert_eq!(h[0], vec![0.5, 1.0 / 3.0]);
        assert_eq!(h[1], vec![0.25, 2.0 / 3.0]);
        assert_eq!(h[2], vec![0.75, 1.0 / 9.0]);
        assert_eq!(h[3], vec![0.125, 4.0 / 9.0]);
        assert_eq!(halton(1, 18)[0][17], 1.0 / 61.0);
    }
}
