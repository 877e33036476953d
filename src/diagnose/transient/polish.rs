//! Stage 3c–f: the candidates' polishes run, the best per subject kept,
//! restarted once, and finished in the full form of candidates searched
//! in a cheaper one; the reference's refit (validation only) among them.

use super::design::Design;
use crate::diagnose::candidates;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::options::Reference;
use crate::fit::{ModelSpec, PolishJob, Polished};
use crate::model::effects::Effect;

/// Stage 3c (validation only): the reference's effect polished from the
/// true values, bounded like a candidate (the base a span either side, the
/// extras by their axes, widened to hold the truth; an extra the key lacks
/// starts at the model's default); appends one group of
/// one polish per subject. Returns the effect, its model and its
/// parameter names.
pub(super) fn reference_polishes(
    cx: &Context,
    d: &Design,
    r: &Reference,
    jobs: &mut Vec<PolishJob>,
    groups: &mut Vec<usize>,
) -> Result<(Effect, ModelSpec, Vec<String>), DiagnoseError> {
    let free = &cx.free;
    let rspec = cx.with_effects(vec![r.effect]);
    let mut names = free.clone();
    names.extend(r.effect.param_names().iter().map(|n| n.to_string()));
    for sub in &d.subjects {
        let missing = |what: &str| {
            DiagnoseError::Design(format!(
                "the reference has no {what} for subject `{}`",
                sub.id
            ))
        };
        let truth = r.subjects.get(&sub.id).ok_or_else(|| missing("values"))?;
        let m = rspec.build(&cx.view, sub.fit)?;
        // An effect parameter the key does not hold (a generator that
        // keeps the head's geometry fixed) starts at the model's default.
        let start = names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                truth
                    .get(n)
                    .copied()
                    .or_else(|| (i >= free.len()).then(|| m.param(n)).flatten())
                    .ok_or_else(|| missing(&format!("`{n}`")))
            })
            .collect::<Result<Vec<f64>, _>>()?;
        let (mut lo, mut hi) = cx.span_bounds(&start[..free.len()]);
        for (a, v) in candidates::axes(r.effect, &m)
            .iter()
            .zip(&start[free.len()..])
        {
            lo.push(a.lower.min(*v));
            hi.push(a.upper.max(*v));
        }
        let iters = cx.polish_iters(&m);
        groups.push(1);
        jobs.push(cx.polish_job(
            rspec.clone(),
            sub.fit,
            (names.clone(), start),
            (lo, hi),
            iters,
        ));
    }
    Ok((r.effect, rspec, names))
}

/// Stage 3d: runs the polishes; per group the best by the fit half's
/// objective (ties: the earlier start) goes on, with its job.
pub(super) fn best_polishes(
    cx: &mut Context,
    jobs: Vec<PolishJob>,
    groups: &[usize],
) -> Result<(Vec<PolishJob>, Vec<Polished>), DiagnoseError> {
    let mut kept = Vec::new();
    let mut polished = Vec::new();
    let results = cx.run(&jobs)?;
    let mut first = jobs.into_iter().zip(results);
    for &n in groups {
        let mut pick: Option<(f64, PolishJob, Polished)> = None;
        for (job, res) in first.by_ref().take(n) {
            cx.evaluations += res.evaluations;
            let score = res.score.objective;
            if pick.as_ref().is_none_or(|p| score > p.0) {
                pick = Some((score, job, res));
            }
        }
        let (_, job, res) =
            pick.ok_or_else(|| DiagnoseError::Design("candidate polish: no start".into()))?;
        kept.push(job);
        polished.push(res);
    }
    Ok((kept, polished))
}

/// Stage 3e: Nelder–Mead stalls in long valleys (base and extra parameters
/// trade off) and its simplex shrinks there; one restart from its own
/// optimum with a fresh simplex moves it on. Every candidate gets it, RK4
/// ones too: the seat-separation candidate's 80 RK4 iterations over five
/// parameters left the base damping of one subject far from the truth's
/// refit (library-model seat-separation, seed 3, `seat_preload_n=250`, 4
/// subjects: c2 143 ± 106 N·s/m against the truth's refit 251 ± 9, the gap
/// closed 0.92 against 1.00). A restart is kept only
/// where it scores better on the fit half (it starts at its own best, so
/// it can only lose by a clamp at the bounds).
pub(super) fn restart_polishes(
    cx: &mut Context,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
) -> Result<(), DiagnoseError> {
    repolish(cx, kept, polished, true, |_, job| {
        Ok(Some(Again {
            model: job.model.clone(),
            max_iters: job.max_iters,
            freed: Vec::new(),
        }))
    })
}

/// Stage 3f: candidates searched in a cheaper form (a head linearised
/// about rest) polished once more in their full form (the large-angle
/// head, RK4) from their best, within the same bounds, the axes the search
/// held ([`candidates::held_in_search`]) freed from the model's defaults
/// within their axes' bounds; the full form's job and result replace the
/// search form's (their scores are of different models, so they are not
/// compared).
pub(super) fn finish_polishes(
    cx: &mut Context,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
) -> Result<(), DiagnoseError> {
    repolish(cx, kept, polished, false, |cx, job| {
        let form: Vec<&str> = job
            .model
            .effects
            .iter()
            .flat_map(|&e| candidates::search_form(e).iter().map(|&(n, _)| n))
            .collect();
        let searched = job
            .model
            .set
            .iter()
            .any(|(n, _)| form.contains(&n.as_str()));
        if !searched {
            return Ok(None);
        }
        let full = ModelSpec {
            set: job
                .model
                .set
                .iter()
                .filter(|(n, _)| !form.contains(&n.as_str()))
                .cloned()
                .collect(),
            ..job.model.clone()
        };
        let m = full.build(&cx.view, job.target)?;
        let mut freed = Vec::new();
        for &e in &job.model.effects {
            let held = candidates::held_in_search(e);
            for a in candidates::axes(e, &m) {
                if held.contains(&a.name) {
                    let v = m.params[m.param_index(a.name)?].value;
                    freed.push((a, v));
                }
            }
        }
        Ok(Some(Again {
            model: full,
            max_iters: cx.opts.nonlinear_polish_iters,
            freed,
        }))
    })
}

/// How [`repolish`] polishes a kept job again.
struct Again {
    /// The model polished.
    model: ModelSpec,
    /// Its iteration budget.
    max_iters: u64,
    /// Parameters freed besides the job's own, each with its start.
    freed: Vec<(candidates::Axis, f64)>,
}

/// Polishes again, from its own optimum and within the same bounds, every
/// kept job that `next` gives an [`Again`] for (its freed parameters
/// appended); the new job and result replace the old — with `only_better`,
/// only where the new result scores at least as well on the fit half.
fn repolish(
    cx: &mut Context,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
    only_better: bool,
    next: impl Fn(&Context, &PolishJob) -> Result<Option<Again>, DiagnoseError>,
) -> Result<(), DiagnoseError> {
    let mut again = Vec::new();
    let mut which = Vec::new();
    for (i, (job, res)) in kept.iter().zip(polished.iter()).enumerate() {
        if let Some(a) = next(cx, job)? {
            let (mut free, mut start) = (job.free.clone(), res.best.clone());
            let (mut lower, mut upper) = (job.lower.clone(), job.upper.clone());
            for (axis, v) in a.freed {
                free.push(axis.name.to_string());
                start.push(v);
                lower.push(axis.lower);
                upper.push(axis.upper);
            }
            again.push(cx.polish_job(
                a.model,
                job.target,
                (free, start),
                (lower, upper),
                a.max_iters,
            ));
            which.push(i);
        }
    }
    let results = cx.run(&again)?;
    for ((i, r), job) in which.into_iter().zip(results).zip(again) {
        cx.evaluations += r.evaluations;
        if !only_better || r.score.objective >= polished[i].score.objective {
            polished[i] = r;
            kept[i] = job;
        }
    }
    Ok(())
}
