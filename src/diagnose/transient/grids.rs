//! Stage 3a–b: every candidate searched per subject — a coarse grid over
//! its extra parameters from two base starts, then polishes of all its
//! parameters from the best grid points lying apart.

use super::design::Design;
use crate::diagnose::candidates;
use crate::diagnose::context::{search_set, Context};
use crate::diagnose::error::DiagnoseError;
use crate::fit::{GridJob, ModelSpec, PolishJob};
use crate::model::effects::Effect;

/// Polishes per subject of a candidate simulated by a recurrence: from the
/// best grid points lying apart ([`candidates::spread_starts`]), since the
/// fit is multimodal (the reflex delay, the spine mode against the base
/// modes) and these polishes are cheap.
const POLISH_STARTS: usize = 8;

/// Polishes per subject of a candidate simulated by RK4 (about 30× dearer):
/// two, from grid points lying apart. One start missed the truth's optimum
/// on the library-model seat-separation campaign of the quick table (seed
/// 1, 4 subjects, `seat_preload_n=250`: 0.896 of the gap closed, the
/// truth's refit 1.001; two starts 0.977); the second start's cost on the
/// bundled campaign is in docs/measurements/.
const NONLINEAR_POLISH_STARTS: usize = 2;

/// A candidate effect, its model and its searched axes per subject
/// ([`candidates::search_axes`]).
pub(super) struct Planned {
    /// The effect.
    pub effect: Effect,
    /// The base model with the effect.
    pub spec: ModelSpec,
    /// The searched axes per subject.
    pub axes: Vec<Vec<candidates::Axis>>,
}

/// The grid jobs of stage 3 with their answers and the base start of each.
pub(super) struct Grids {
    jobs: Vec<GridJob>,
    results: Vec<Vec<f64>>,
    starts: Vec<Vec<f64>>,
}

/// Stage 3a: per candidate and subject, a grid over the extra parameters
/// from two starts of the base parameters — the base optimum (which may
/// have bent to mimic the missing effect) and the library's published
/// values.
pub(super) fn candidate_grids(
    cx: &mut Context,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<(Vec<Planned>, Grids), DiagnoseError> {
    let mut planned = Vec::new();
    let mut jobs = Vec::new();
    let mut starts = Vec::new();
    for &e in &cx.opts.candidates {
        let cspec = cx.with_effects(vec![e]);
        let mut axes_of = Vec::new();
        for (sub, opt) in d.subjects.iter().zip(base_opt) {
            let m = cspec.build(&cx.view, sub.fit)?;
            let axes = candidates::search_axes(e, &m);
            let published = cx
                .free
                .iter()
                .map(|n| Ok(m.params[m.param_index(n)?].value))
                .collect::<Result<Vec<f64>, crate::model::ModelError>>()?;
            for start in [opt.clone(), published] {
                let mut set: Vec<(String, f64)> =
                    cx.free.iter().cloned().zip(start.iter().copied()).collect();
                set.extend(search_set(e));
                jobs.push(GridJob {
                    model: ModelSpec {
                        set,
                        ..cspec.clone()
                    },
                    target: sub.fit,
                    free: axes.iter().map(|a| a.name.to_string()).collect(),
                    points: candidates::grid_points(&axes),
                    objective: cx.objective.clone(),
                });
                starts.push(start);
            }
            axes_of.push(axes);
        }
        planned.push(Planned {
            effect: e,
            spec: cspec,
            axes: axes_of,
        });
    }
    let results = cx.run(&jobs)?;
    Ok((
        planned,
        Grids {
            jobs,
            results,
            starts,
        },
    ))
}

/// Stage 3b: per candidate and subject, polishes of base and extra
/// parameters together from the best grid points of both starts; returns
/// the jobs and the number of polishes of each group (one candidate, one
/// subject), in order.
pub(super) fn candidate_polishes(
    cx: &mut Context,
    d: &Design,
    planned: &[Planned],
    grids: Grids,
) -> Result<(Vec<PolishJob>, Vec<usize>), DiagnoseError> {
    let span = cx.opts.base_fit.span;
    let Grids {
        jobs: grid_jobs,
        results: grid,
        starts,
    } = grids;
    let mut jobs = Vec::new();
    let mut groups = Vec::new();
    let mut k = 0;
    for p in planned {
        for (sub, axes) in d.subjects.iter().zip(&p.axes) {
            // (objective, base start, point index) of every grid point.
            let mut ranked: Vec<(f64, usize, usize)> = Vec::new();
            for j in [k, k + 1] {
                cx.evaluations += grid[j].len() as u64;
                ranked.extend(
                    grid[j]
                        .iter()
                        .enumerate()
                        .map(|(i, &objective)| (objective, j, i)),
                );
            }
            // Best first; the sort is stable, so ties keep the plan's order.
            ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
            if ranked.is_empty() {
                return Err(DiagnoseError::Design("candidate grid: no point".into()));
            }
            let lo_hi = |f: fn(f64, f64) -> f64, scale: f64| -> Vec<f64> {
                starts[k]
                    .iter()
                    .zip(&starts[k + 1])
                    .map(|(a, b)| f(*a, *b) * scale)
                    .collect()
            };
            let mut lo = lo_hi(f64::min, 1.0 / span);
            let mut hi = lo_hi(f64::max, span);
            lo.extend(axes.iter().map(|a| a.lower));
            hi.extend(axes.iter().map(|a| a.upper));
            let mut names = cx.free.clone();
            names.extend(axes.iter().map(|a| a.name.to_string()));
            let search = ModelSpec {
                set: search_set(p.effect),
                ..p.spec.clone()
            };
            let fast = search.build(&cx.view, sub.fit)?.simulated_by_recurrence();
            let (iters, n_starts) = if fast {
                (cx.opts.linear_polish_iters, POLISH_STARTS)
            } else {
                (cx.opts.nonlinear_polish_iters, NONLINEAR_POLISH_STARTS)
            };
            let order: Vec<(usize, usize)> = ranked.iter().map(|&(_, j, i)| (j, i)).collect();
            let chosen = candidates::spread_starts(axes, &order, n_starts);
            groups.push(chosen.len());
            for c in chosen {
                let (_, j, i) = ranked[c];
                let mut start = starts[j].clone();
                start.extend_from_slice(grid_jobs[j].point(i));
                jobs.push(cx.polish_job(
                    search.clone(),
                    sub.fit,
                    (names.clone(), start),
                    (lo.clone(), hi.clone()),
                    iters,
                ));
            }
            k += 2;
        }
    }
    Ok((jobs, groups))
}
