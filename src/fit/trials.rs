//! Fitting trial by trial (seed 002): each trial simulated with its own
//! measured seat input, a subject's parameters from all its trials (one
//! objective summed over them), optionally one fit per trial, whose spread
//! over runs and roads is the parameters' honest uncertainty.
//!
//! The search is a deterministic multi-start Levenberg–Marquardt
//! ([`super::lm`]): the model's defaults, then a Halton set in the
//! log-spaced bounds; every start of every group is one [`LmJob`] on the
//! backend, and each group keeps its lowest cost (ties: the earlier start).
//! Jobs come from the plan alone and answers are read in job order, so the
//! result is bit-identical for any number of workers.

use super::bounds::{self, Bound, BoundRule};
use super::job::ModelSpec;
use super::lm::{halton, LmFit, LmJob};
use super::objective::{Objective, PointScore};
use super::search::Progress;
use super::FitError;
use crate::targets::{TargetKind, TargetView};
use crate::work::{self, Backend};
use serde::Serialize;

/// Multi-start settings (defaults: 8 starts, bounds a factor 4 either side
/// of the defaults, at most 40 accepted steps per start; a group whose
/// optimum ends at a bound refitted up to 4 times within re-centred bounds
/// twice as wide, never beyond default ÷ 100 to default × 100).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MultiStartOptions {
    /// Starts per group: the defaults, then Halton points.
    pub starts: usize,
    /// Bounds are [default / span, default · span].
    pub span: f64,
    /// Accepted Levenberg–Marquardt steps per start at most.
    pub max_iters: u64,
    /// Refits within re-centred, widened bounds when an optimum ends at a
    /// bound (0: none).
    pub widen_rounds: usize,
    /// Widened bounds never leave [default / limit, default · limit].
    pub limit: f64,
}

impl Default for MultiStartOptions {
    fn default() -> Self {
        MultiStartOptions {
            starts: 8,
            span: 4.0,
            max_iters: 40,
            widen_rounds: 4,
            limit: 100.0,
        }
    }
}

/// Trials fitted together: a subject's, or one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    /// A subject id, or `<subject>/<trial>`.
    pub id: String,
    /// Its trial targets.
    pub targets: Vec<usize>,
}

/// The groups of a store of trial targets: one per subject (its trials, in
/// store order), then with `per_trial` one per trial.
pub fn groups(view: &TargetView, per_trial: bool) -> Vec<Group> {
    let mut out = subject_groups(view);
    if per_trial {
        out.extend(trial_groups(view));
    }
    out
}

/// One group per trial target, in store order.
pub fn trial_groups(view: &TargetView) -> Vec<Group> {
    view.index
        .targets
        .iter()
        .enumerate()
        .filter(|(_, m)| m.kind == TargetKind::Trial)
        .map(|(i, m)| Group {
            id: m.id.clone(),
            targets: vec![i],
        })
        .collect()
}

/// One group per subject: its trial targets, in store order.
pub fn subject_groups(view: &TargetView) -> Vec<Group> {
    let trials: Vec<(usize, String)> = view
        .index
        .targets
        .iter()
        .enumerate()
        .filter(|(_, m)| m.kind == TargetKind::Trial)
        .map(|(i, m)| (i, m.subject.clone().unwrap_or_default()))
        .collect();
    let mut subjects: Vec<String> = Vec::new();
    for (_, s) in &trials {
        if !subjects.contains(s) {
            subjects.push(s.clone());
        }
    }
    subjects
        .iter()
        .map(|s| Group {
            id: s.clone(),
            targets: trials
                .iter()
                .filter(|(_, t)| t == s)
                .map(|(i, _)| *i)
                .collect(),
        })
        .collect()
}

/// What to fit.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialPlan {
    /// The model.
    pub model: ModelSpec,
    /// Names of the free parameters.
    pub free: Vec<String>,
    /// Their defaults (> 0), the centres of the bounds.
    pub defaults: Vec<f64>,
    /// The groups.
    pub groups: Vec<Group>,
    /// What is fitted.
    pub objective: Objective,
    /// Search settings.
    pub options: MultiStartOptions,
}

impl TrialPlan {
    /// The first search's bounds per parameter.
    pub fn first_bounds(&self) -> Vec<[f64; 2]> {
        let (lo, hi) = self.bounds();
        lo.into_iter().zip(hi).map(|(a, b)| [a, b]).collect()
    }

    /// Lower and upper bounds of the first search.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let s = self.options.span;
        (
            self.defaults.iter().map(|d| d / s).collect(),
            self.defaults.iter().map(|d| d * s).collect(),
        )
    }

    /// The starts: the defaults, then `starts - 1` Halton points in the
    /// log-spaced bounds.
    pub fn starts(&self) -> Vec<Vec<f64>> {
        let (lo, hi) = self.bounds();
        let mut out = vec![self.defaults.clone()];
        for u in halton(self.options.starts.saturating_sub(1), self.free.len()) {
            out.push(
                u.iter()
                    .enumerate()
                    .map(|(i, f)| (lo[i].ln() + f * (hi[i] / lo[i]).ln()).exp())
                    .collect(),
            );
        }
        out
    }
}

/// One group's fit.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupFit {
    /// The group.
    pub group: Group,
    /// The best start's answer.
    pub fit: LmFit,
    /// Which start it came from (0: the defaults).
    pub start: usize,
    /// Costs reached from every start, in start order.
    pub start_costs: Vec<f64>,
    /// Points reached from every start, in start order.
    pub start_points: Vec<Vec<f64>>,
    /// Trial simulations over all starts.
    pub evaluations: u64,
    /// The bounds of the search that found `fit` (widened where an optimum
    /// ended at a bound).
    pub bounds: Vec<[f64; 2]>,
    /// Which bound each parameter of `fit` ends at, if any.
    pub at_bound: Vec<Option<Bound>>,
    /// Widened refits made.
    pub widenings: usize,
}

impl GroupFit {
    /// Whether this is a single trial's fit (`--per-trial`), not a subject's.
    pub fn is_trial(&self) -> bool {
        self.group.targets.len() == 1 && self.group.id.contains('/')
    }
}

/// A Levenberg–Marquardt optimum within this relative distance of a bound
/// is at it (the search clamps to its bounds, so an optimum pushing
/// against one sits on it).
pub const AT_BOUND: f64 = 1e-3;

/// Which bound, if any, each value of `best` is at within `bounds`.
pub fn at_bounds(best: &[f64], bounds: &[[f64; 2]]) -> Vec<Option<Bound>> {
    bounds::at_bounds_within(best, bounds, |_| AT_BOUND)
}

/// Fits every group of `plan` from every start.
pub fn fit_groups(
    plan: &TrialPlan,
    backend: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<GroupFit>, FitError> {
    if plan.free.is_empty() || plan.free.len() != plan.defaults.len() {
        return Err(FitError::Plan(
            "a fit needs at least one free parameter with a default".into(),
        ));
    }
    if let Some(i) = plan.defaults.iter().position(|v| v.is_nan() || *v <= 0.0) {
        return Err(FitError::Plan(format!(
            "parameter `{}` has default {} (log-spaced bounds need > 0)",
            plan.free[i], plan.defaults[i]
        )));
    }
    if plan.options.starts == 0 || plan.options.span <= 1.0 {
        return Err(FitError::Plan(
            "multi-start options: at least one start, span > 1".into(),
        ));
    }
    let (lower, upper) = plan.bounds();
    let starts = plan.starts();
    let jobs: Vec<LmJob> = plan
        .groups
        .iter()
        .flat_map(|g| {
            starts.iter().map(|s| LmJob {
                model: plan.model.clone(),
                targets: g.targets.clone(),
                free: plan.free.clone(),
                start: s.clone(),
                lower: lower.clone(),
                upper: upper.clone(),
                max_iters: plan.options.max_iters,
                objective: plan.objective.clone(),
            })
        })
        .collect();
    let answers = work::run(backend, &jobs)?;
    let total: u64 = answers.iter().map(|a| a.evaluations).sum();
    progress(&Progress {
        stage: format!("multi-start ({} starts)", starts.len()),
        jobs: jobs.len(),
        evaluations: total,
    });
    let mut out = Vec::with_capacity(plan.groups.len());
    for (g, chunk) in plan.groups.iter().zip(answers.chunks(starts.len())) {
        let (start, best) = chunk
            .iter()
            .enumerate()
            .fold(None::<(usize, &LmFit)>, |b, (i, f)| match b {
                Some((_, bf)) if bf.cost <= f.cost => b,
                _ => Some((i, f)),
            })
            .ok_or_else(|| FitError::Plan("no start answered".into()))?;
        out.push(GroupFit {
            group: g.clone(),
            fit: best.clone(),
            start,
            start_costs: chunk.iter().map(|f| f.cost).collect(),
            start_points: chunk.iter().map(|f| f.best.clone()).collect(),
            evaluations: chunk.iter().map(|f| f.evaluations).sum(),
            at_bound: at_bounds(&best.best, &plan.first_bounds()),
            bounds: plan.first_bounds(),
            widenings: 0,
        });
    }
    widen(plan, &mut out, backend, progress)?;
    Ok(out)
}

/// Refits every group whose optimum ends at a bound that can still move
/// from that optimum within re-centred bounds twice as wide (the grid
/// path's rule, [`bounds::widen`]), up to `widen_rounds` times, keeping
/// the lower cost.
fn widen(
    plan: &TrialPlan,
    fits: &mut [GroupFit],
    backend: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(), FitError> {
    let rule = BoundRule {
        points_per_axis: 3,
        levels: 1,
        limit: plan.options.limit,
    };
    for round in 1..=plan.options.widen_rounds {
        let mut moved = Vec::new();
        let mut jobs = Vec::new();
        for (i, g) in fits.iter().enumerate() {
            let Some(b) = bounds::widen(&rule, &plan.defaults, &g.fit.best, &g.bounds, &g.at_bound)
            else {
                continue;
            };
            jobs.push(LmJob {
                model: plan.model.clone(),
                targets: g.group.targets.clone(),
                free: plan.free.clone(),
                start: g.fit.best.clone(),
                lower: b.iter().map(|v| v[0]).collect(),
                upper: b.iter().map(|v| v[1]).collect(),
                max_iters: plan.options.max_iters,
                objective: plan.objective.clone(),
            });
            moved.push((i, b));
        }
        if jobs.is_empty() {
            break;
        }
        let answers = work::run(backend, &jobs)?;
        progress(&Progress {
            stage: format!("widened bounds {round}"),
            jobs: jobs.len(),
            evaluations: answers.iter().map(|a| a.evaluations).sum(),
        });
        for ((i, b), fit) in moved.into_iter().zip(answers) {
            let g = &mut fits[i];
            g.evaluations += fit.evaluations;
            g.widenings += 1;
            g.bounds = b;
            if fit.cost < g.fit.cost {
                g.fit = fit;
            }
            g.at_bound = at_bounds(&g.fit.best, &g.bounds);
        }
    }
    Ok(())
}

/// One fit per trial of the `subjects`' groups, each from its subject's
/// optimum (one start: the subject fit already searched the bounds), in
/// the subjects' trial order: their spread over runs and roads is the
/// parameters' honest uncertainty.
pub fn fit_per_trial(
    plan: &TrialPlan,
    view: &TargetView,
    subjects: &[GroupFit],
    backend: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<GroupFit>, FitError> {
    let mut groups = Vec::new();
    let mut jobs = Vec::new();
    let mut group_bounds = Vec::new();
    for s in subjects {
        let lower: Vec<f64> = s.bounds.iter().map(|b| b[0]).collect();
        let upper: Vec<f64> = s.bounds.iter().map(|b| b[1]).collect();
        for &t in &s.group.targets {
            group_bounds.push(s.bounds.clone());
            groups.push(Group {
                id: view.meta(t)?.id.clone(),
                targets: vec![t],
            });
            jobs.push(LmJob {
                model: plan.model.clone(),
                targets: vec![t],
                free: plan.free.clone(),
                start: s.fit.best.clone(),
                lower: lower.clone(),
                upper: upper.clone(),
                max_iters: plan.options.max_iters,
                objective: plan.objective.clone(),
            });
        }
    }
    let answers = work::run(backend, &jobs)?;
    progress(&Progress {
        stage: "per-trial fits".into(),
        jobs: jobs.len(),
        evaluations: answers.iter().map(|a| a.evaluations).sum(),
    });
    Ok(groups
        .into_iter()
        .zip(answers)
        .zip(group_bounds)
        .map(|((group, fit), bounds)| GroupFit {
            start_costs: vec![fit.cost],
            start_points: vec![fit.best.clone()],
            evaluations: fit.evaluations,
            at_bound: at_bounds(&fit.best, &bounds),
            bounds,
            widenings: 0,
            group,
            fit,
            start: 0,
        })
        .collect())
}

/// Scores of each trial of `group` with the parameters `values` of `free`
/// (the published ones when `values` is empty): the assessment of seed 002.
pub fn score_group(
    model: &ModelSpec,
    view: &TargetView,
    group: &[usize],
    free: &[String],
    values: &[f64],
    objective: &Objective,
) -> Result<Vec<PointScore>, FitError> {
    let set = super::lm::TrialSet::new(model, view, group, free, objective)?;
    let point = if values.is_empty() {
        let m = model.build(view, group[0])?;
        free.iter()
            .map(|n| Ok(m.params[m.param_index(n)?].value))
            .collect::<Result<Vec<f64>, FitError>>()?
    } else {
        values.to_vec()
    };
    set.scores(&point)
}
