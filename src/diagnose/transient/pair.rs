//! Stage 5: when no single effect leaves every channel within its null,
//! the best two combinable singles fitted together, scored like a
//! candidate and tested against the first of them alone.

use super::base::Base;
use super::candidate::{pair_candidate, pair_test};
use super::design::Design;
use super::grids::Planned;
use super::polish::restart_polishes;
use super::report::{Candidate, PairTest};
use super::score::fitted;
use super::verdict::pair_wanted;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::fit::{ModelSpec, PolishJob, Polished};
use crate::model::effects::Effect;

/// The single candidates' polishes, for the pair stage: the planned
/// effects and, per effect then subject, the kept job and its result.
pub(super) struct Singles<'p> {
    /// The candidates, in order.
    pub planned: &'p [Planned],
    /// The kept jobs.
    pub jobs: &'p [PolishJob],
    /// Their results.
    pub polished: Vec<Polished>,
}

/// The best pair fitted, scored and tested against its first effect
/// alone, when one is wanted ([`pair_wanted`]): the first of the seconds
/// whose combined model builds (two effects may claim the same site, e.g.
/// head-rotation and muscle-reflex).
pub(super) fn best_pair(
    cx: &mut Context,
    d: &Design,
    base: &Base,
    ranked: &[(Effect, Candidate)],
    singles: &Singles,
) -> Result<Option<(Candidate, PairTest)>, DiagnoseError> {
    let pair = pair_wanted(&base.gap, ranked).and_then(|(a, seconds)| {
        seconds.into_iter().map(|b| (a, b)).find(|&(a, b)| {
            cx.with_effects(vec![a, b])
                .build(&cx.view, d.subjects[0].fit)
                .is_ok()
        })
    });
    let Some(pair) = pair else {
        return Ok(None);
    };
    cx.note("candidates: best pair");
    let (spec, names, polished) = pair_polishes(cx, d, pair, singles)?;
    let best: Vec<Vec<f64>> = polished.into_iter().map(|p| p.best).collect();
    let (fit, _) = fitted(cx, d, &spec, &names, &best)?;
    let candidate = pair_candidate(d, base, pair, fit);
    let single = ranked
        .iter()
        .find(|(e, _)| *e == pair.0)
        .map(|(e, c)| (*e, c))
        .ok_or_else(|| DiagnoseError::Design("pair: its single was not ranked".into()))?;
    let test = pair_test(d, single, &candidate);
    Ok(Some((candidate, test)))
}

/// Stage 5a: the effects `(a, b)` fitted together per subject, from `a`'s
/// optimum (base and `a`'s extras) with `b`'s extras from `b`'s optimum;
/// the base bounded by the union of both candidates' bounds, each extra by
/// its own; restarted once ([`restart_polishes`]).
/// Returns the model, the parameter names and the polishes per subject.
fn pair_polishes(
    cx: &mut Context,
    d: &Design,
    (a, b): (Effect, Effect),
    singles: &Singles,
) -> Result<(ModelSpec, Vec<String>, Vec<Polished>), DiagnoseError> {
    let ns = d.subjects.len();
    let nf = cx.free.len();
    let group = |e: Effect| {
        singles
            .planned
            .iter()
            .position(|p| p.effect == e)
            .ok_or_else(|| DiagnoseError::Design(format!("pair: {} was not fitted", e.name())))
    };
    let (ga, gb) = (group(a)?, group(b)?);
    let spec = cx.with_effects(vec![a, b]);
    let mut names = singles.jobs[ga * ns].free.clone();
    names.extend(singles.jobs[gb * ns].free[nf..].iter().cloned());
    let mut jobs = Vec::with_capacity(ns);
    for (i, sub) in d.subjects.iter().enumerate() {
        let (ja, jb) = (&singles.jobs[ga * ns + i], &singles.jobs[gb * ns + i]);
        let (ra, rb) = (
            &singles.polished[ga * ns + i],
            &singles.polished[gb * ns + i],
        );
        let mut start = ra.best.clone();
        start.extend_from_slice(&rb.best[nf..]);
        let join = |x: &[f64], y: &[f64], f: fn(f64, f64) -> f64| -> Vec<f64> {
            let mut v: Vec<f64> = x[..nf]
                .iter()
                .zip(&y[..nf])
                .map(|(p, q)| f(*p, *q))
                .collect();
            v.extend_from_slice(&x[nf..]);
            v.extend_from_slice(&y[nf..]);
            v
        };
        let iters = cx.polish_iters(&spec.build(&cx.view, sub.fit)?);
        jobs.push(cx.polish_job(
            spec.clone(),
            sub.fit,
            (names.clone(), start),
            (
                join(&ja.lower, &jb.lower, f64::min),
                join(&ja.upper, &jb.upper, f64::max),
            ),
            iters,
        ));
    }
    let mut polished = cx.run(&jobs)?;
    cx.evaluations += polished.iter().map(|p| p.evaluations).sum::<u64>();
    restart_polishes(cx, &mut jobs, &mut polished)?;
    Ok((spec, names, polished))
}
