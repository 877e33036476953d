//! The candidates refitted on the fit runs (multi-start Levenberg–Marquardt
//! per subject, every run with its own seat input) and scored on the test
//! runs. Candidates whose model is not a linear state space (delayed
//! feedback, nonlinear springs) are not fitted: the trial-by-trial
//! Levenberg–Marquardt simulates by a linear recurrence; they are listed
//! with that reason.

use super::design::ContinuousDesign;
use super::gap::{closed, correct_levels, gap, TestRuns};
use super::report::{ContinuousCandidate, NotFitted};
use crate::diagnose::candidates::{self, Axis};
use crate::diagnose::context::{across_subjects, search_set, Context};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::ChannelGap;
use crate::fit::lm::halton;
use crate::fit::trials::MultiStartOptions;
use crate::fit::{LmJob, ModelSpec};
use std::collections::BTreeMap;

/// Starts per subject of a candidate's fit: the extras at their grid's
/// middle, then Halton points in their bounds, the base part at the base
/// optimum.
const CANDIDATE_STARTS: usize = 6;

/// Every candidate of the options fitted (or listed as not fitted, with
/// why) and scored against the base model's `base_gap` (optimum
/// `base_opt`); the fitted ones by the largest share closed first.
pub(super) fn refit_candidates(
    cx: &mut Context,
    d: &ContinuousDesign,
    runs: &TestRuns,
    base_opt: &[Vec<f64>],
    base_gap: &BTreeMap<String, ChannelGap>,
) -> Result<(Vec<ContinuousCandidate>, Vec<NotFitted>), DiagnoseError> {
    let mut candidates = Vec::new();
    let mut not_fitted = Vec::new();
    let opts = cx.opts;
    let correct = correct_levels(runs);
    for &e in &opts.candidates {
        // A candidate with a cheaper search form (the head linearised
        // about rest) is fitted in it: the trial-by-trial fit needs a
        // linear recurrence.
        let spec = ModelSpec {
            set: search_set(e),
            ..cx.with_effects(vec![e])
        };
        let m = match spec.build(&cx.view, d.subjects[0].runs[0]) {
            Ok(m) => m,
            Err(err) => {
                not_fitted.push(NotFitted {
                    effect: e,
                    reason: format!("the model does not build: {err}"),
                });
                continue;
            }
        };
        if !m.is_linear() {
            not_fitted.push(NotFitted {
                effect: e,
                reason: "not a linear state space (delayed feedback or nonlinear spring): the \
                         trial-by-trial Levenberg–Marquardt simulates runs by a linear recurrence"
                    .into(),
            });
            continue;
        }
        cx.note(&format!("candidate {}", e.name()));
        let axes = candidates::axes(e, &m);
        let mut names = cx.free.clone();
        names.extend(axes.iter().map(|a| a.name.to_string()));
        let jobs = lm_jobs(cx, d, (&spec, &names), &axes, base_opt);
        let answers = cx.run(&jobs)?;
        cx.evaluations += answers.iter().map(|a| a.evaluations).sum::<u64>();
        // Per subject the lowest cost (ties: the earlier start).
        let best: Vec<Vec<f64>> = answers
            .chunks(CANDIDATE_STARTS)
            .map(|c| {
                c.iter()
                    .fold(&c[0], |b, f| if f.cost < b.cost { f } else { b })
                    .best
                    .clone()
            })
            .collect();
        let g = gap(cx, d, runs, &spec, &names, &best)?;
        let shrink = closed(&cx.sites, base_gap, &g, &correct);
        candidates.push(ContinuousCandidate {
            effect: e,
            extra_parameters: axes.len(),
            parameters: across_subjects(&names, &best),
            gap_closed_fraction: shrink.fraction,
            gap_closed_interval: shrink.interval,
            remaining_significant: g.values().any(|c| c.significant),
            channels: g,
        });
    }
    // Largest share first; an undefined share (no gap above the level) last.
    candidates.sort_by(|a, b| {
        let key = |c: &ContinuousCandidate| {
            if c.gap_closed_fraction.is_nan() {
                f64::NEG_INFINITY
            } else {
                c.gap_closed_fraction
            }
        };
        key(b).total_cmp(&key(a))
    });
    Ok((candidates, not_fitted))
}

/// The fits of `spec` (`names` free: the base's, then the `axes`) per
/// subject on its fit runs, [`CANDIDATE_STARTS`] starts each, the base
/// part from `base_opt` bounded a span either side.
fn lm_jobs(
    cx: &Context,
    d: &ContinuousDesign,
    (spec, names): (&ModelSpec, &[String]),
    axes: &[Axis],
    base_opt: &[Vec<f64>],
) -> Vec<LmJob> {
    let mut jobs = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let (mut lower, mut upper) = cx.span_bounds(opt);
        lower.extend(axes.iter().map(|a| a.lower));
        upper.extend(axes.iter().map(|a| a.upper));
        let mid: Vec<f64> = axes.iter().map(|a| a.grid[a.grid.len() / 2]).collect();
        let mut extras = vec![mid];
        for u in halton(CANDIDATE_STARTS - 1, axes.len()) {
            extras.push(
                u.iter()
                    .zip(axes)
                    .map(|(f, a)| (a.lower.ln() + f * (a.upper / a.lower).ln()).exp())
                    .collect(),
            );
        }
        for x in extras {
            let mut start = opt.clone();
            start.extend(x);
            jobs.push(LmJob {
                model: spec.clone(),
                targets: sub.targets(false),
                free: names.to_vec(),
                start,
                lower: lower.clone(),
                upper: upper.clone(),
                max_iters: MultiStartOptions::default().max_iters,
                objective: cx.objective.clone(),
            });
        }
    }
    jobs
}
