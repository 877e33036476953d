//! The fit driver: progressive grid refinement then polish, for many
//! targets at once, as batches of work items for a [`Backend`].
//!
//! Jobs are formed from the plan alone (never from the number of workers)
//! and results are consumed in job order, so the outcome is bit-identical
//! however the jobs are spread.

use super::bounds::{at_bounds, widen, Bound, BoundRule};
use super::job::{GridJob, ModelSpec, PolishJob, ScoreJob};
use super::objective::{Objective, PointScore};
use super::FitError;
use crate::targets::{TargetKind, TargetView};
use crate::work::{self, Backend};

/// Search settings (defaults: 3 levels of 7 points per axis, 3 survivors,
/// bounds a factor 4 either side of the model's defaults, blocks of 1024
/// points, polish of at most 300 iterations, up to 4 widenings of a bound
/// an optimum sits at, never beyond a factor 100 either side of the
/// defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Grid levels (the first covers the bounds, each next one refines).
    pub levels: usize,
    /// Points per free parameter and level (odd, ≥ 3).
    pub points_per_axis: usize,
    /// Best points kept per level and refined at the next.
    pub survivors: usize,
    /// Bounds are [default / span, default · span].
    pub span: f64,
    /// Points per grid job.
    pub block: usize,
    /// Nelder–Mead iterations after the grid (0: no polish).
    pub polish_iters: u64,
    /// Searches re-run with re-centred, widened bounds when an optimum
    /// ends at a bound (0: never), see [`super::bounds`].
    pub widen_rounds: usize,
    /// The physical limit of widening: bounds never leave
    /// [default / limit, default · limit] (≥ span).
    pub limit: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            levels: 3,
            points_per_axis: 7,
            survivors: 3,
            span: 4.0,
            block: 1024,
            polish_iters: 300,
            widen_rounds: 4,
            limit: 100.0,
        }
    }
}

impl FitOptions {
    /// The settings the bounds rule ([`super::bounds`]) uses.
    pub fn bound_rule(&self) -> BoundRule {
        BoundRule {
            points_per_axis: self.points_per_axis,
            levels: self.levels,
            limit: self.limit,
        }
    }
}

/// Progress of a fit, for a bar or log lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Stage name (`grid level 1/3`, `polish`).
    pub stage: String,
    /// Jobs in the stage.
    pub jobs: usize,
    /// Model evaluations so far.
    pub evaluations: u64,
}

/// The fitted optimum of one target.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetFit {
    /// Target index.
    pub target: usize,
    /// Values of the free parameters.
    pub best: Vec<f64>,
    /// Scores at the optimum.
    pub score: PointScore,
    /// Model evaluations spent on this target.
    pub evaluations: u64,
    /// The search bounds of the final search, per free parameter.
    pub bounds: Vec<[f64; 2]>,
    /// Which bound each parameter ended at (within a grid step).
    pub at_bound: Vec<Option<Bound>>,
    /// Times the bounds were re-centred and widened for this target.
    pub widenings: usize,
}

/// Candidates of one target during the grid: (objective, point).
type Ranked = Vec<(f64, Vec<f64>)>;

/// Log-spaced grid axis of `p` points from `lo` to `hi`.
fn axis(lo: f64, hi: f64, p: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..p)
        .map(|i| (a + (b - a) * i as f64 / (p - 1) as f64).exp())
        .collect()
}

/// Every combination of the axes, the last axis fastest, appended to
/// `out` one point after another (`axes.len()` values each).
fn product(axes: &[Vec<f64>], out: &mut Vec<f64>) {
    let total: usize = axes.iter().map(Vec::len).product();
    out.reserve(total * axes.len());
    for mut k in 0..total {
        let at = out.len();
        out.resize(at + axes.len(), 0.0);
        for (x, ax) in out[at..].iter_mut().zip(axes).rev() {
            *x = ax[k % ax.len()];
            k /= ax.len();
        }
    }
}

/// Keeps the `n` best distinct points of `(objective, point)` candidates;
/// ties go to the smaller point, so the choice does not depend on
/// evaluation order. The candidates borrow their points: only the kept
/// ones are copied. A selection into the `n` kept (a point always has the
/// same objective, so a repeat ranks next to its first): sorting every
/// candidate of a level to keep three would cost far more.
fn best_n(ranked: Vec<(f64, &[f64])>, n: usize) -> Ranked {
    let order = |a: &(f64, &[f64]), b: &(f64, &[f64])| {
        b.0.total_cmp(&a.0)
            .then_with(|| a.1.partial_cmp(b.1).unwrap_or(std::cmp::Ordering::Equal))
    };
    let mut kept: Vec<(f64, &[f64])> = Vec::with_capacity(n + 1);
    for c in ranked {
        // After every kept candidate that ranks before or with `c`.
        let at = kept.partition_point(|k| order(k, &c).is_le());
        if at >= n || (at > 0 && kept[at - 1].1 == c.1) {
            continue;
        }
        kept.insert(at, c);
        kept.truncate(n);
    }
    kept.into_iter().map(|(o, p)| (o, p.to_vec())).collect()
}

/// What to fit: a model, its free parameters with their defaults (the
/// centres of the log-spaced bounds), the targets and the objective.
#[derive(Clone, Debug, PartialEq)]
pub struct FitPlan {
    /// The model.
    pub model: ModelSpec,
    /// Names of the free parameters.
    pub free: Vec<String>,
    /// Their defaults (> 0).
    pub defaults: Vec<f64>,
    /// Target indices into the published store.
    pub targets: Vec<usize>,
    /// What is maximised.
    pub objective: Objective,
    /// Search settings.
    pub options: FitOptions,
}

/// Fits the plan's model to each of its targets, reporting progress after
/// every batch of jobs. A target whose optimum ends at a bound is searched
/// again with re-centred, widened bounds ([`super::bounds`]), up to
/// `widen_rounds` times; the better of the two optima is kept.
pub fn fit_targets(
    plan: &FitPlan,
    exec: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<TargetFit>, FitError> {
    let FitPlan {
        free,
        defaults,
        options: opts,
        ..
    } = plan;
    if free.is_empty() || free.len() != defaults.len() {
        return Err(FitError::Plan(
            "a fit needs at least one free parameter with a default".into(),
        ));
    }
    if opts.points_per_axis < 3
        || opts.points_per_axis % 2 == 0
        || opts.levels == 0
        || opts.survivors == 0
        || opts.span <= 1.0
        || opts.limit.is_nan()
        || opts.limit < opts.span
    {
        return Err(FitError::Plan(
            "grid options: points per axis odd and >= 3, levels and survivors >= 1, span > 1, limit >= span"
                .into(),
        ));
    }
    if let Some(i) = defaults.iter().position(|v| v.is_nan() || *v <= 0.0) {
        return Err(FitError::Plan(format!(
            "parameter `{}` has default {} (log-spaced bounds need > 0)",
            free[i], defaults[i]
        )));
    }
    let first: Vec<[f64; 2]> = defaults
        .iter()
        .map(|d| [d / opts.span, d * opts.span])
        .collect();
    let mut fits = search(
        plan,
        &plan.targets,
        &vec![first; plan.targets.len()],
        "",
        progress,
        exec,
    )?;
    for round in 1..=opts.widen_rounds {
        // Targets with a parameter at a bound that can still move.
        let mut todo = Vec::new();
        let mut bounds = Vec::new();
        for (i, f) in fits.iter().enumerate() {
            if let Some(b) = widen(
                &opts.bound_rule(),
                defaults,
                &f.best,
                &f.bounds,
                &f.at_bound,
            ) {
                todo.push(i);
                bounds.push(b);
            }
        }
        if todo.is_empty() {
            break;
        }
        let targets: Vec<usize> = todo.iter().map(|&i| fits[i].target).collect();
        let label = format!("widened bounds {round}: ");
        let refits = search(plan, &targets, &bounds, &label, progress, exec)?;
        for (&i, mut r) in todo.iter().zip(refits) {
            let old = &fits[i];
            r.evaluations += old.evaluations;
            r.widenings = old.widenings + 1;
            // The old optimum lies inside the new bounds: keep the better
            // point (ties to the old), with the new bounds.
            if old.score.objective >= r.score.objective {
                r.best = old.best.clone();
                r.score = old.score.clone();
                r.at_bound = at_bounds(&opts.bound_rule(), &r.best, &r.bounds);
            }
            fits[i] = r;
        }
    }
    Ok(fits)
}

/// [`fit_targets`] of a population, then every subject target polished
/// once more from the population average's optimum ([`polish_from`]):
/// `population` when given (a shard of subjects fitted after the shard
/// holding the population), else the fit of the plan's population target
/// (none: no second start).
pub fn fit_population(
    plan: &FitPlan,
    view: &TargetView,
    population: Option<&[f64]>,
    exec: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<TargetFit>, FitError> {
    let mut fits = fit_targets(plan, exec, progress)?;
    let is_population = |f: &TargetFit| -> Result<bool, FitError> {
        Ok(view.meta(f.target)?.kind == TargetKind::Population)
    };
    let mut start = population.map(<[f64]>::to_vec);
    let mut subjects = Vec::new();
    for (i, f) in fits.iter().enumerate() {
        if is_population(f)? {
            start.get_or_insert_with(|| f.best.clone());
        } else {
            subjects.push(i);
        }
    }
    if let Some(start) = start {
        polish_from(plan, &mut fits, &subjects, &start, exec, progress)?;
    }
    Ok(fits)
}

/// A second start for the fits `which`: a polish from `start` (clamped
/// into each target's bounds), kept where it scores higher. A grid of a
/// few points per axis can put one subject's best point in a side basin (a
/// spring at its bound, a damper doing its work) while the basin of its
/// population's average scores higher: this start finds it.
fn polish_from(
    plan: &FitPlan,
    fits: &mut [TargetFit],
    which: &[usize],
    start: &[f64],
    exec: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), FitError> {
    let opts = &plan.options;
    if which.is_empty() || opts.polish_iters == 0 {
        return Ok(());
    }
    let jobs: Vec<PolishJob> = which
        .iter()
        .map(|&i| {
            let f = &fits[i];
            PolishJob {
                model: plan.model.clone(),
                target: f.target,
                free: plan.free.clone(),
                start: start
                    .iter()
                    .zip(&f.bounds)
                    .map(|(c, b)| c.clamp(b[0], b[1]))
                    .collect(),
                lower: f.bounds.iter().map(|b| b[0]).collect(),
                upper: f.bounds.iter().map(|b| b[1]).collect(),
                max_iters: opts.polish_iters,
                objective: plan.objective.clone(),
            }
        })
        .collect();
    for (&i, p) in which.iter().zip(work::run(exec, &jobs)?) {
        let f = &mut fits[i];
        f.evaluations += p.evaluations;
        if p.score.objective > f.score.objective {
            f.at_bound = at_bounds(&opts.bound_rule(), &p.best, &f.bounds);
            f.best = p.best;
            f.score = p.score;
        }
    }
    progress(&Progress {
        stage: "polish from the population's optimum".into(),
        jobs: jobs.len(),
        evaluations: fits.iter().map(|f| f.evaluations).sum(),
    });
    Ok(())
}

/// The bounds of one search: per target, the lower and upper bound of
/// each free parameter.
struct SearchBox {
    lower: Vec<Vec<f64>>,
    upper: Vec<Vec<f64>>,
}

impl SearchBox {
    fn of(bounds: &[Vec<[f64; 2]>]) -> Self {
        let side = |k: usize| -> Vec<Vec<f64>> {
            bounds
                .iter()
                .map(|b| b.iter().map(|x| x[k]).collect())
                .collect()
        };
        SearchBox {
            lower: side(0),
            upper: side(1),
        }
    }
}

/// The grid points of target `ti` at level `level`, flat: the whole
/// log-spaced grid at level 0, then `p` points per axis around each
/// survivor, `step[i]` apart (log), clamped into the bounds, each point once.
fn level_points(
    bounds: &SearchBox,
    ti: usize,
    level: usize,
    p: usize,
    step: &[f64],
    survivors: &Ranked,
) -> Vec<f64> {
    let (lower, upper) = (&bounds.lower[ti], &bounds.upper[ti]);
    let d = lower.len();
    let mut points = Vec::new();
    if level == 0 {
        let axes: Vec<Vec<f64>> = (0..d).map(|i| axis(lower[i], upper[i], p)).collect();
        product(&axes, &mut points);
        return points;
    }
    let mut around = Vec::new();
    for (_, centre) in survivors {
        let axes: Vec<Vec<f64>> = (0..d)
            .map(|i| {
                let half = (p / 2) as f64;
                let mut a: Vec<f64> = (0..p)
                    .map(|k| {
                        (centre[i].ln() + (k as f64 - half) * step[i])
                            .exp()
                            .clamp(lower[i], upper[i])
                    })
                    .collect();
                a.dedup();
                a
            })
            .collect();
        product(&axes, &mut around);
    }
    // The survivors' neighbourhoods overlap: each point once, in order.
    let mut rows: Vec<&[f64]> = around.chunks(d).collect();
    rows.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    rows.dedup();
    points.reserve(rows.len() * d);
    rows.into_iter().for_each(|r| points.extend_from_slice(r));
    points
}

/// What a grid leaves: each target's survivors (best first) and
/// evaluations, and the evaluations over all targets.
struct GridOutcome {
    survivors: Vec<Ranked>,
    evaluations: Vec<u64>,
    total: u64,
}

/// The grid levels of one search of `targets` within `bounds`, each
/// level's points sent in blocks of [`FitOptions::block`].
fn grid(
    plan: &FitPlan,
    targets: &[usize],
    bounds: &SearchBox,
    label: &str,
    progress: &mut dyn FnMut(&Progress),
    exec: &mut dyn Backend,
) -> Result<GridOutcome, FitError> {
    let (free, opts) = (&plan.free, &plan.options);
    let p = opts.points_per_axis;
    // Log step of the current level, per target and axis.
    let mut step: Vec<Vec<f64>> = bounds
        .lower
        .iter()
        .zip(&bounds.upper)
        .map(|(lo, up)| {
            lo.iter()
                .zip(up)
                .map(|(l, u)| (u / l).ln() / (p - 1) as f64)
                .collect()
        })
        .collect();
    let mut out = GridOutcome {
        survivors: vec![Vec::new(); targets.len()],
        evaluations: vec![0u64; targets.len()],
        total: 0,
    };
    for level in 0..opts.levels {
        let mut jobs = Vec::new();
        let mut owner = Vec::new();
        for (ti, &t) in targets.iter().enumerate() {
            let points = level_points(bounds, ti, level, p, &step[ti], &out.survivors[ti]);
            for block in points.chunks(opts.block.max(1) * free.len()) {
                jobs.push(GridJob {
                    model: plan.model.clone(),
                    target: t,
                    free: free.to_vec(),
                    points: block.to_vec(),
                    objective: plan.objective.clone(),
                });
                owner.push(ti);
            }
        }
        let results = work::run(exec, &jobs)?;
        let mut ranked: Vec<Vec<(f64, &[f64])>> = vec![Vec::new(); targets.len()];
        for ((objectives, &ti), job) in results.iter().zip(&owner).zip(&jobs) {
            out.evaluations[ti] += objectives.len() as u64;
            out.total += objectives.len() as u64;
            let points = job.points.chunks(free.len());
            ranked[ti].extend(objectives.iter().copied().zip(points));
        }
        // Survivors are re-ranked together with the new level's points.
        let kept: Vec<Ranked> = ranked
            .into_iter()
            .zip(&out.survivors)
            .map(|(mut r, old)| {
                r.extend(old.iter().map(|(o, q)| (*o, q.as_slice())));
                best_n(r, opts.survivors)
            })
            .collect();
        out.survivors = kept;
        progress(&Progress {
            stage: format!("{label}grid level {}/{}", level + 1, opts.levels),
            jobs: jobs.len(),
            evaluations: out.total,
        });
        // The next level spans one step either side of each survivor.
        step.iter_mut()
            .flatten()
            .for_each(|s| *s *= 2.0 / (p - 1) as f64);
    }
    Ok(out)
}

/// The final point of each target from its grid start: polished within
/// its bounds, or (no polish) only scored. Per target: (best, score,
/// evaluations).
fn finish(
    plan: &FitPlan,
    targets: &[usize],
    starts: &[Vec<f64>],
    bounds: &SearchBox,
    exec: &mut dyn Backend,
) -> Result<Vec<(Vec<f64>, PointScore, u64)>, FitError> {
    let opts = &plan.options;
    if opts.polish_iters > 0 {
        let jobs: Vec<PolishJob> = targets
            .iter()
            .zip(starts)
            .enumerate()
            .map(|(ti, (&t, start))| PolishJob {
                model: plan.model.clone(),
                target: t,
                free: plan.free.clone(),
                start: start.clone(),
                lower: bounds.lower[ti].clone(),
                upper: bounds.upper[ti].clone(),
                max_iters: opts.polish_iters,
                objective: plan.objective.clone(),
            })
            .collect();
        let polished = work::run(exec, &jobs)?.into_iter();
        return Ok(polished.map(|p| (p.best, p.score, p.evaluations)).collect());
    }
    let jobs: Vec<ScoreJob> = targets
        .iter()
        .zip(starts)
        .map(|(&t, start)| ScoreJob {
            model: plan.model.clone(),
            target: t,
            free: plan.free.clone(),
            point: start.clone(),
            objective: plan.objective.clone(),
        })
        .collect();
    let scored = work::run(exec, &jobs)?.into_iter().zip(starts);
    Ok(scored.map(|(s, start)| (start.clone(), s, 1)).collect())
}

/// One grid-and-polish search of `targets`, `bounds[i]` the bounds of
/// `targets[i]`; progress stages are prefixed with `label`.
fn search(
    plan: &FitPlan,
    targets: &[usize],
    bounds: &[Vec<[f64; 2]>],
    label: &str,
    progress: &mut dyn FnMut(&Progress),
    exec: &mut dyn Backend,
) -> Result<Vec<TargetFit>, FitError> {
    let opts = &plan.options;
    let boxed = SearchBox::of(bounds);
    let grid = grid(plan, targets, &boxed, label, progress, exec)?;
    let starts: Vec<Vec<f64>> = grid.survivors.iter().map(|s| s[0].1.clone()).collect();
    let finals = finish(plan, targets, &starts, &boxed, exec)?;
    let mut total = grid.total;
    let mut fits = Vec::new();
    for (i, (best, score, n)) in finals.into_iter().enumerate() {
        total += n;
        fits.push(TargetFit {
            target: targets[i],
            at_bound: at_bounds(&opts.bound_rule(), &best, &bounds[i]),
            best,
            score,
            evaluations: grid.evaluations[i] + n,
            bounds: bounds[i].clone(),
            widenings: 0,
        });
    }
    progress(&Progress {
        stage: if opts.polish_iters > 0 {
            format!("{label}polish")
        } else {
            format!("{label}final")
        },
        jobs: targets.len(),
        evaluations: total,
    });
    Ok(fits)
}

#[cfg(test)]
mod tests {
    use super::{best_n, product};

    /// The survivors: the best objectives first, ties to the smaller point,
    /// a point seen twice (a survivor re-ranked with the next level's
    /// points) kept once, as a sort and a dedup of every candidate did.
    #[test]
    fn best_n_keeps_the_best_distinct_points_in_rank_order() {
        let (a, b, c, d) = ([1.0, 2.0], [1.0, 3.0], [0.5, 9.0], [2.0, 0.1]);
        let ranked: Vec<(f64, &[f64])> = vec![
            (0.5, &a),
            (0.9, &b),
            (0.9, &c),
            (0.5, &a),
            (0.7, &d),
            (0.9, &b),
            (0.1, &[3.0, 3.0]),
        ];
        let expect = |v: &[(f64, &[f64])]| -> Vec<(f64, Vec<f64>)> {
            v.iter().map(|(o, p)| (*o, p.to_vec())).collect()
        };
        assert_eq!(
            best_n(ranked.clone(), 3),
            expect(&[(0.9, &c), (0.9, &b), (0.7, &d)])
        );
        assert_eq!(
            best_n(ranked.clone(), 5),
            expect(&[
                (0.9, &c),
                (0.9, &b),
                (0.7, &d),
                (0.5, &a),
                (0.1, &[3.0, 3.0])
            ])
        );
        assert_eq!(best_n(ranked, 1), expect(&[(0.9, &c)]));
    }

    /// The grid's points: every combination, the last axis fastest, axes
    /// of different lengths (deduplicated refinement axes), appended after
    /// what the buffer holds.
    #[test]
    fn product_orders_the_last_axis_fastest() {
        let axes = vec![vec![1.0, 2.0], vec![10.0], vec![5.0, 6.0, 7.0]];
        let expected: Vec<Vec<f64>> = [1.0, 2.0]
            .iter()
            .flat_map(|&a| [5.0, 6.0, 7.0].map(|c| vec![a, 10.0, c]))
            .collect();
        let flat = |axes: &[Vec<f64>]| {
            let mut out = vec![-1.0];
            product(axes, &mut out);
            out
        };
        assert_eq!(flat(&axes), [vec![-1.0], expected.concat()].concat());
        assert_eq!(flat(&[vec![1.0], vec![]]), vec![-1.0]);
    }
}
