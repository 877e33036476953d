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
use crate::sim::lanes::run_lanes;
use crate::sim::Discrete;
use crate::targets::TargetView;
use crate::work::Item;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// Start of every trial left out of the residuals and scores, s: the model
/// starts from rest, the measured body was already moving (a
/// well-damped body mode has decayed to under 1 % within a second).
pub const WARMUP_S: f64 = 1.0;

/// A step that lowers the cost by less than this share ends the search:
/// the NRMSDs then move by under 5·10⁻⁷ of themselves a step, far below
/// the three digits they are reported with and the 1 % the fit tests
/// allow. On a road30 set the starts reach this within 6–17 steps and
/// then only crawl along the k2–k3 valley, each step paid for with a
/// rejected one (with 1e-9 every start kept going for up to the 40 steps
/// allowed, for a cost 7·10⁻⁷ lower; docs/design/fit.md).
const REL_TOL: f64 = 1e-6;

/// Relative forward-difference step in log-parameter space.
const FD_STEP: f64 = 1e-6;

/// One trial of a group, ready to simulate.
struct Trial<'a> {
    model: Model,
    /// Whether the previous trial has the same model and parameter values
    /// (then its discretisations serve this trial too).
    shares_previous: bool,
    input: &'a [f64],
    /// Measured series of the scored channels.
    measured: Vec<&'a [f64]>,
    /// Model output rows of the scored channels.
    rows: Vec<usize>,
    /// Per scored channel, after the warm-up: the part of the residual
    /// that does not depend on the simulation (`g` in [`TrialSet`]'s
    /// `r = a·s + b + g`).
    offsets: Vec<Vec<f64>>,
    /// Per scored channel: the residual's scale `κ`.
    scales: Vec<f64>,
}

/// The residuals and scores of a model on a group of trial targets.
pub struct TrialSet<'a> {
    trials: Vec<Trial<'a>>,
    free: Vec<usize>,
    weights: Vec<f64>,
    criterion: Criterion,
    fs: f64,
    skip: usize,
    /// The simulated series of the last trial, kept between calls: each
    /// call would otherwise allocate and zero megabytes.
    series: RefCell<Vec<Vec<Vec<f64>>>>,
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
        let weights: Vec<f64> = objective.weights.iter().map(|(_, w)| *w).collect();
        let wsum: f64 = weights.iter().sum();
        if weights.is_empty() || wsum <= 0.0 {
            return Err(FitError::Plan("the objective scores no channel".into()));
        }
        let nt = targets.len() as f64;
        let mut trials = Vec::with_capacity(targets.len());
        let mut free_idx = Vec::new();
        for (i, &t) in targets.iter().enumerate() {
            let model = spec.build(view, t)?;
            // The recurrence below is the exact discretisation, which
            // refuses nonlinear models (`Discrete::new`); refused here too,
            // before any work, with the fit's own way out.
            if let Some(element) = model.nonlinear_element() {
                return Err(FitError::Plan(format!(
                    "model `{}` is nonlinear ({element}); the trial-by-trial fit of continuous \
                     records simulates linear models only (fit a linear model, or onset-align \
                     a transient set: --align onset)",
                    model.name
                )));
            }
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
            let shares_previous = trials.last().is_some_and(|p: &Trial| p.model == model);
            let (mut offsets, mut scales) = (Vec::new(), Vec::new());
            for (m, w) in measured.iter().zip(&weights) {
                let m = &m[skip..];
                let (k, g) = match objective.criterion {
                    Criterion::Rmsd => {
                        let k = (w / (wsum * nt)).sqrt() / sum8(m, |x| x * x).sqrt();
                        (k, m.iter().map(|x| -k * x).collect())
                    }
                    Criterion::Pcc => {
                        let k = (w / (2.0 * wsum * nt)).sqrt();
                        let (mean, inv) = centred(m);
                        (k, m.iter().map(|x| -k * ((x - mean) * inv)).collect())
                    }
                };
                scales.push(k);
                offsets.push(g);
            }
            trials.push(Trial {
                shares_previous,
                model,
                input,
                measured,
                rows,
                offsets,
                scales,
            });
        }
        Ok(TrialSet {
            trials,
            free: free_idx,
            weights,
            criterion: objective.criterion,
            fs,
            skip,
            series: RefCell::new(Vec::new()),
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

    /// The trial models discretised at each of `points`. Trials that share
    /// the previous trial's model (same subject, same masses) reuse its
    /// systems: `None` means "the same as before".
    fn discretise(&self, t: usize, points: &[Vec<f64>]) -> Result<Option<Vec<Discrete>>, FitError> {
        if self.trials[t].shares_previous {
            return Ok(None);
        }
        let tr = &self.trials[t];
        let systems = points
            .iter()
            .map(|point| {
                let mut v = tr.model.values();
                for (&i, &x) in self.free.iter().zip(point) {
                    v[i] = x;
                }
                Discrete::new(&tr.model, &v, 1.0 / self.fs)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Some(systems))
    }

    /// Simulates every trial at each of `points` (as lanes of one kernel)
    /// and hands `each` the trial and the scored series per point
    /// (`series[point][channel]`).
    fn for_each_trial(
        &self,
        points: &[Vec<f64>],
        mut each: impl FnMut(usize, &[Vec<Vec<f64>>]) -> Result<(), FitError>,
    ) -> Result<(), FitError> {
        let mut systems = Vec::new();
        let mut series = self.series.borrow_mut();
        for t in 0..self.trials.len() {
            if let Some(s) = self.discretise(t, points)? {
                systems = s;
            }
            let tr = &self.trials[t];
            run_lanes(&systems, tr.input, &tr.rows, &mut series);
            each(t, &series[..points.len()])?;
        }
        Ok(())
    }

    /// The coefficients `(a, b)` of the residual `r = a·s + b + g` of
    /// scored channel `c` for a simulated series `s` (after the warm-up):
    /// - `rmsd`: `a = κ`, `b = 0`, `g = −κ m` with `κ = sqrt(w_c / (W T)) / ‖m‖`;
    /// - `pcc`: `a = κ / ‖s − s̄‖`, `b = −a s̄`, `g = −κ (m − m̄) / ‖m − m̄‖`
    ///   with `κ = sqrt(w_c / (2 W T))`.
    fn coefficients(&self, scale: f64, s: &[f64]) -> (f64, f64) {
        match self.criterion {
            Criterion::Rmsd => (scale, 0.0),
            Criterion::Pcc => {
                let (mean, inv) = centred(s);
                (scale * inv, -(scale * inv) * mean)
            }
        }
    }

    /// Adds trial `t`'s share of the cost and, with stepped points, of
    /// `JᵀJ` and `Jᵀr` to `sums`, from the simulated series of its points
    /// (`series[0]` the base point, `series[i + 1]` stepped by `steps[i]`
    /// in log-parameter `i`). The residuals and the Jacobian's columns are
    /// formed a block of samples at a time and never stored whole: the
    /// block's columns stay in the cache while every product is taken.
    fn accumulate(&self, t: usize, series: &[Vec<Vec<f64>>], steps: &[f64], sums: &mut Sums) {
        let tr = &self.trials[t];
        let np = series.len();
        let inv: Vec<f64> = steps.iter().map(|h| 1.0 / h).collect();
        let mut buf = vec![0.0; np * BLOCK];
        for (c, (g, &scale)) in tr.offsets.iter().zip(&tr.scales).enumerate() {
            let coef: Vec<(f64, f64)> = series
                .iter()
                .map(|s| self.coefficients(scale, &s[c][self.skip..]))
                .collect();
            for from in (0..g.len()).step_by(BLOCK) {
                let len = BLOCK.min(g.len() - from);
                let g = &g[from..from + len];
                for (p, (a, b)) in coef.iter().enumerate() {
                    let s = &series[p][c][self.skip + from..self.skip + from + len];
                    let out = &mut buf[p * BLOCK..(p + 1) * BLOCK];
                    for n in 0..len {
                        out[n] = a * s[n] + b + g[n];
                    }
                    out[len..].fill(0.0);
                }
                let (r0, cols) = buf.split_at_mut(BLOCK);
                for (col, k) in cols.chunks_exact_mut(BLOCK).zip(&inv) {
                    for (x, r) in col.iter_mut().zip(r0.iter()) {
                        *x = (*x - r) * k;
                    }
                }
                sums.add(&buf, np);
            }
        }
    }

    /// The cost (sum of squared residuals over every trial) at `point`.
    pub fn cost(&self, point: &[f64]) -> Result<f64, FitError> {
        let mut sums = Sums::new(0);
        self.for_each_trial(std::slice::from_ref(&point.to_vec()), |t, series| {
            self.accumulate(t, series, &[], &mut sums);
            Ok(())
        })?;
        Ok(sums.cost())
    }

    /// Scores of every trial at `point` (after the warm-up), in group order.
    pub fn scores(&self, point: &[f64]) -> Result<Vec<PointScore>, FitError> {
        let wsum: f64 = self.weights.iter().sum();
        let mut out = Vec::with_capacity(self.trials.len());
        self.for_each_trial(std::slice::from_ref(&point.to_vec()), |t, series| {
            let mut pcc = Vec::new();
            let mut rmsd = Vec::new();
            for (s, m) in series[0].iter().zip(&self.trials[t].measured) {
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
            out.push(PointScore {
                objective: match self.criterion {
                    Criterion::Pcc => mean,
                    Criterion::Rmsd => 1.0 - mean,
                },
                pcc,
                rmsd,
            });
            Ok(())
        })?;
        Ok(out)
    }

    /// `JᵀJ`, `Jᵀr` and the cost at log-point `x` (forward differences in
    /// log space), accumulated trial by trial; also the evaluations spent.
    /// Each trial's base and stepped points run as lanes of one kernel
    /// ([`run_lanes`]): one pass over the seat input for the whole Jacobian.
    fn normal_equations(
        &self,
        x: &[f64],
        lower: &[f64],
        upper: &[f64],
    ) -> Result<(DMatrix<f64>, DVector<f64>, f64, u64), FitError> {
        let n = x.len();
        let mut points = vec![point_of(x, lower, upper)];
        let mut steps = vec![0.0; n];
        for (i, step) in steps.iter_mut().enumerate() {
            let mut xi = x.to_vec();
            // Step inwards at the upper bound so the point moves.
            let h = if x[i] + FD_STEP > upper[i].ln() {
                -FD_STEP
            } else {
                FD_STEP
            };
            xi[i] += h;
            *step = h;
            points.push(point_of(&xi, lower, upper));
        }
        let mut sums = Sums::new(n);
        self.for_each_trial(&points, |t, series| {
            self.accumulate(t, series, &steps, &mut sums);
            Ok(())
        })?;
        let (jtj, jtr) = sums.normal_equations();
        Ok((jtj, jtr, sums.cost(), ((n + 1) * self.trials.len()) as u64))
    }
}

/// Samples per block of [`TrialSet::accumulate`]: `n + 1` columns of it fit
/// in the first-level cache.
const BLOCK: usize = 256;

/// Running sums of the cost, `Jᵀr` and the lower triangle of `JᵀJ`, each in
/// eight interleaved partial sums (one per sample index mod 8): a fixed
/// order, so the same bits on any CPU, that the compiler vectorises, unlike
/// a single running sum.
struct Sums {
    n: usize,
    cost: [f64; 8],
    jtr: Vec<[f64; 8]>,
    jtj: Vec<[f64; 8]>,
}

impl Sums {
    fn new(n: usize) -> Self {
        Sums {
            n,
            cost: [0.0; 8],
            jtr: vec![[0.0; 8]; n],
            jtj: vec![[0.0; 8]; n * (n + 1) / 2],
        }
    }

    /// Adds one block: `buf` holds the residuals, then (when `np > 1`) the
    /// `np − 1` columns, [`BLOCK`] samples each.
    fn add(&mut self, buf: &[f64], np: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.add_avx2(buf, np) };
            }
        }
        self.add_impl(buf, np)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn add_avx2(&mut self, buf: &[f64], np: usize) {
        self.add_impl(buf, np)
    }

    // Index loops over the eight partial sums are the layout that
    // vectorises (no closures: they would not be built for AVX2).
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn add_impl(&mut self, buf: &[f64], np: usize) {
        let r0 = &buf[..BLOCK];
        products(&mut self.cost, r0, r0);
        if np > 1 {
            let mut pair = 0;
            for i in 0..self.n {
                let ci = &buf[(i + 1) * BLOCK..(i + 2) * BLOCK];
                products(&mut self.jtr[i], ci, r0);
                for j in 0..=i {
                    let cj = &buf[(j + 1) * BLOCK..(j + 2) * BLOCK];
                    products(&mut self.jtj[pair], ci, cj);
                    pair += 1;
                }
            }
        }
    }

    fn cost(&self) -> f64 {
        fold8(&self.cost)
    }

    fn normal_equations(&self) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.n;
        let mut jtj = DMatrix::zeros(n, n);
        let mut pair = 0;
        for i in 0..n {
            for j in 0..=i {
                let v = fold8(&self.jtj[pair]);
                jtj[(i, j)] = v;
                jtj[(j, i)] = v;
                pair += 1;
            }
        }
        (jtj, DVector::from_iterator(n, self.jtr.iter().map(fold8)))
    }
}

/// `acc[l] += Σ_k a[8k + l] · b[8k + l]`.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn products(acc: &mut [f64; 8], a: &[f64], b: &[f64]) {
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
}

/// The eight partial sums added pairwise.
fn fold8(acc: &[f64; 8]) -> f64 {
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]))
}

/// `Σ f(xᵢ)` in eight interleaved partial sums (as [`Sums`]).
// Whole chunks of eight then the rest: the same order as `acc[k % 8]`,
// in a layout that vectorises (the modulo kept every sum scalar).
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn sum8(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            acc[l] += f(c[l]);
        }
    }
    for (a, v) in acc.iter_mut().zip(chunks.remainder()) {
        *a += f(*v);
    }
    fold8(&acc)
}

/// The mean of `x` and the inverse norm of `x − x̄` (0 for a constant `x`).
fn centred(x: &[f64]) -> (f64, f64) {
    let mean = sum8(x, |v| v) / x.len() as f64;
    let norm = sum8(x, |v| (v - mean) * (v - mean)).sqrt();
    (mean, if norm > 0.0 { 1.0 / norm } else { 0.0 })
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

    /// A model with a hardening seat is refused with a message, not fitted
    /// as its small-deflection linear part.
    #[test]
    fn nonlinear_models_are_refused_not_linearised() {
        use crate::model::effects::Effect;
        let store = crate::fit::comfort::tests::store(2.0);
        let view = store.view();
        let objective = Objective {
            criterion: Criterion::Rmsd,
            weights: view
                .index
                .channels
                .iter()
                .map(|c| (c.clone(), 1.0))
                .collect(),
        };
        let linear = ModelSpec::named("bump-2dof");
        let free = vec!["k1".to_string()];
        assert!(TrialSet::new(&linear, &view, &[0], &free, &objective).is_ok());
        let hardening = ModelSpec {
            effects: vec![Effect::SeatNonlinearity],
            ..linear
        };
        let err = TrialSet::new(&hardening, &view, &[0], &free, &objective)
            .err()
            .expect("a nonlinear model must be refused");
        let msg = err.to_string();
        assert!(
            msg.contains("linear models only") && msg.contains("hardening spring"),
            "{msg}"
        );
    }
}
