//! Sim-to-real gap diagnosis: where a fitted base model misses the
//! measured averages beyond their noise floor, which unmodelled effect of
//! the catalogue (`shared/EFFECTS.md`) closes the gap, and by how much.
//!
//! The bump study (seed 000) fitted a 2-DOF model and found the trunk
//! "correlated less", suggesting a more complex trunk and Hill-type
//! muscles; the multibody study (seed 001) names the seat foam's
//! nonlinearity. This module turns such suspicions into a test on the data:
//!
//! 1. [`design()`]: a held-out split of each subject's trials (fit half, test
//!    half), the noise floor (SE of the test-half average, per sample and
//!    per frequency) and a split-half null distribution of the gap statistic.
//! 2. The base model is fitted per subject on the fit half
//!    ([`crate::fit::fit_targets`] through any [`Backend`]); its held-out
//!    residual is located ([`analysis`]): per channel, channel × window,
//!    channel × band, coherence with the input, parameter drift with
//!    excitation strength (per-trial refits against peak seat acceleration).
//! 3. Every candidate effect is fitted the same way (a coarse grid over its
//!    extra parameters from the base optimum and from the published base
//!    values, then Nelder–Mead polishes of all parameters from the best
//!    grid points, all as worker jobs) and scored on the test halves.
//!    Rank: a held-out likelihood-ratio statistic with a BIC-like penalty.
//!
//! Every decision rests on the data's own floor and held-out scores; the
//! tests and their thresholds are stated in [`stats`] and in the report.

pub mod analysis;
pub mod candidates;
pub mod design;
pub mod plots;
mod report;
pub mod stats;

pub use design::{design, Design, SubjectSplit};
pub use report::{Candidate, ChannelShrink, Diagnosis, Holdout, Remaining, Tests, Uncertain};

use crate::fit::{
    fit_targets, Criterion, FitError, FitOptions, FitPlan, GridJob, ModelSpec, Objective,
    PolishJob, Polished, TargetView,
};
use crate::model::effects::Effect;
use crate::work::{self, Backend};
use analysis::Gap;
use std::collections::BTreeMap;
use thiserror::Error;

/// Errors of the diagnosis.
#[derive(Debug, Error)]
pub enum DiagnoseError {
    /// A fit, a model or a job failed.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A target is missing or inconsistent.
    #[error(transparent)]
    Targets(#[from] crate::targets::TargetError),
    /// A model could not be built.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// Averaging failed.
    #[error(transparent)]
    Preprocess(#[from] crate::preprocess::PreprocessError),
    /// A spectrum could not be estimated.
    #[error(transparent)]
    Dsp(#[from] crate::dsp::DspError),
    /// The data do not allow the diagnosis.
    #[error("diagnosis: {0}")]
    Design(String),
}

/// Settings of a diagnosis.
#[derive(Clone, Debug, PartialEq)]
pub struct DiagnoseOptions {
    /// Base model (a name of the model library).
    pub model: String,
    /// Candidate effects.
    pub candidates: Vec<Effect>,
    /// Random re-splits for the null distribution of the gap statistic.
    pub null_splits: usize,
    /// Search of the base model on each fit half.
    pub base_fit: FitOptions,
    /// Polish iterations of candidates with linear springs (a recurrence).
    pub linear_polish_iters: u64,
    /// Polish iterations of candidates with nonlinear springs (RK4, ~100× dearer).
    pub nonlinear_polish_iters: u64,
    /// Polish iterations of the per-trial base refits (amplitude drift).
    pub trial_polish_iters: u64,
    /// Validation only: an effect with each subject's true values (a
    /// generated set's key), refitted from them by the candidates' polish
    /// and reported beside the verdict, which it does not enter.
    pub reference: Option<Reference>,
}

/// The true effect and per-subject values of a generated dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// The injected effect (not `none`).
    pub effect: Effect,
    /// Per subject id, every parameter's true value by name.
    pub subjects: BTreeMap<String, BTreeMap<String, f64>>,
}

impl Default for DiagnoseOptions {
    /// The bump study's model, all five candidates, 400 re-splits, the
    /// fit's default search for the base, 400 / 80 / 150 polish iterations,
    /// no reference.
    fn default() -> Self {
        DiagnoseOptions {
            model: "bump-2dof".into(),
            candidates: Effect::CANDIDATES.to_vec(),
            null_splits: 400,
            base_fit: FitOptions::default(),
            linear_polish_iters: 400,
            nonlinear_polish_iters: 80,
            trial_polish_iters: 150,
            reference: None,
        }
    }
}

/// Predicted outputs `[channel][sample]` at `sites` of `spec` for `target`
/// with the parameters `free` set to `values`.
fn predict(
    view: &TargetView,
    spec: &ModelSpec,
    target: usize,
    free: &[String],
    values: &[f64],
    sites: &[String],
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    let mut m = spec.build(view, target)?;
    for (n, v) in free.iter().zip(values) {
        m.set_param(n, *v)?;
    }
    let r = crate::sim::simulate(&m, view.index.fs_hz, view.input(target)?)?;
    sites
        .iter()
        .map(|s| {
            r.site(s)
                .map(<[f64]>::to_vec)
                .ok_or_else(|| DiagnoseError::Design(format!("model has no site `{s}`")))
        })
        .collect()
}

/// Held-out predictions of every subject's test half and their gap.
struct Scored {
    gap: Gap,
    /// Predictions `[subject][k][sample]` (k: position in `scored`).
    model: Vec<Vec<Vec<f64>>>,
}

fn score(
    d: &Design,
    view: &TargetView,
    scored: &[usize],
    spec: &ModelSpec,
    free: &[String],
    values: &[Vec<f64>],
) -> Result<Scored, DiagnoseError> {
    let sites: Vec<String> = scored.iter().map(|&c| d.channels[c].clone()).collect();
    let mut measured = Vec::new();
    let mut model = Vec::new();
    let mut inputs = Vec::new();
    for (s, v) in d.subjects.iter().zip(values) {
        model.push(predict(view, spec, s.test, free, v, &sites)?);
        measured.push(
            scored
                .iter()
                .map(|&c| view.output(s.test, c))
                .collect::<Result<Vec<_>, _>>()?,
        );
        inputs.push(view.input(s.test)?);
    }
    Ok(Scored {
        gap: analysis::gap(d, scored, &measured, &model, &inputs)?,
        model,
    })
}

fn uncertain(v: &[f64]) -> Uncertain {
    let (mean, sd) = stats::mean_sd(v);
    Uncertain {
        mean,
        sd,
        se: sd / (v.len() as f64).sqrt(),
    }
}

fn polish_job(
    spec: ModelSpec,
    target: usize,
    free: Vec<String>,
    start: Vec<f64>,
    (lower, upper): (Vec<f64>, Vec<f64>),
    max_iters: u64,
    objective: &Objective,
) -> PolishJob {
    // Start strictly inside the bounds (the polish works in log space).
    let start = start
        .iter()
        .zip(lower.iter().zip(&upper))
        .map(|(s, (l, u))| s.clamp(*l, *u))
        .collect();
    PolishJob {
        model: spec,
        target,
        free,
        start,
        lower,
        upper,
        max_iters,
        objective: objective.clone(),
    }
}

/// Polishes per subject of a candidate simulated by a recurrence: from the
/// best grid points, since the fit is multimodal (the reflex delay, the
/// spine mode against the base modes) and these polishes are cheap; RK4
/// candidates polish the best point only.
const POLISH_STARTS: usize = 8;

/// Runs the diagnosis of design `d` with `opts`, every fit through `exec`.
pub fn diagnose(
    d: &mut Design,
    exec: &mut dyn Backend,
    opts: &DiagnoseOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Diagnosis, DiagnoseError> {
    let store = d.store.clone();
    let view = store.view();
    let spec = ModelSpec::named(&opts.model);
    let first = d.subjects[0].fit;
    let base = spec.build(&view, first)?;
    let scored: Vec<usize> = (0..d.channels.len())
        .filter(|&c| base.site_index(&d.channels[c]).is_ok())
        .collect();
    if scored.is_empty() {
        return Err(DiagnoseError::Design(format!(
            "model `{}` has no site among the channels {:?}",
            opts.model, d.channels
        )));
    }
    let objective = Objective {
        criterion: Criterion::Rmsd,
        weights: scored
            .iter()
            .map(|&c| (d.channels[c].clone(), 1.0))
            .collect(),
    };
    let free: Vec<String> = base
        .free_indices()
        .iter()
        .map(|&i| base.params[i].name.clone())
        .collect();
    let mut evaluations = 0u64;

    // 1. The base model on every fit half.
    let plan = FitPlan {
        model: spec.clone(),
        free: free.clone(),
        defaults: base
            .free_indices()
            .iter()
            .map(|&i| base.params[i].value)
            .collect(),
        targets: d.subjects.iter().map(|s| s.fit).collect(),
        objective: objective.clone(),
        options: opts.base_fit.clone(),
    };
    progress("base model: fit halves");
    let fits = fit_targets(&plan, exec, &mut |p| progress(&format!("base {}", p.stage)))?;
    evaluations += fits.iter().map(|f| f.evaluations).sum::<u64>();
    let base_opt: Vec<Vec<f64>> = fits.iter().map(|f| f.best.clone()).collect();
    // Per-trial residuals of the base model (subject's fit-half optimum,
    // each trial's own input): the noise floor and the coherence.
    let sites: Vec<String> = scored.iter().map(|&c| d.channels[c].clone()).collect();
    let mut inputs = Vec::new();
    let mut by_subject = Vec::new();
    for (s, opt) in d.subjects.iter().zip(&base_opt) {
        let mut mine = Vec::new();
        let mut theirs = Vec::new();
        for &t in &s.trials {
            let pred = predict(&view, &spec, t, &free, opt, &sites)?;
            let res = scored
                .iter()
                .zip(pred)
                .map(|(&c, p)| {
                    Ok(view
                        .output(t, c)?
                        .iter()
                        .zip(p)
                        .map(|(m, p)| m - p)
                        .collect())
                })
                .collect::<Result<Vec<Vec<f64>>, FitError>>()?;
            theirs.push(view.input(t)?);
            mine.push(res);
        }
        inputs.push(theirs);
        by_subject.push(mine);
    }
    d.set_floor(&sites, &by_subject)?;
    let d: &Design = d;
    let base_scored = score(d, &view, &scored, &spec, &free, &base_opt)?;
    let span = opts.base_fit.span;
    let bounds = |v: &[f64]| -> (Vec<f64>, Vec<f64>) {
        (
            v.iter().map(|x| x / span).collect(),
            v.iter().map(|x| x * span).collect(),
        )
    };

    // 2. Per-trial refits of the base model: drift with excitation strength.
    progress("base model: per-trial refits");
    let mut jobs = Vec::new();
    for (s, opt) in d.subjects.iter().zip(&base_opt) {
        let (lo, hi) = bounds(opt);
        for &t in &s.trials {
            jobs.push(polish_job(
                spec.clone(),
                t,
                free.clone(),
                opt.clone(),
                (lo.clone(), hi.clone()),
                opts.trial_polish_iters,
                &objective,
            ));
        }
    }
    let results = work::run(exec, &jobs)?;
    evaluations += results.iter().map(|p| p.evaluations).sum::<u64>();
    let mut it = results.into_iter().map(|p| p.best);
    let trial_values: Vec<Vec<Vec<f64>>> = d
        .subjects
        .iter()
        .map(|s| it.by_ref().take(s.trials.len()).collect())
        .collect();
    let peaks: Vec<Vec<f64>> = d.subjects.iter().map(|s| s.peaks.clone()).collect();
    let amplitude = analysis::drift(&free, &peaks, &trial_values);
    let coherence = analysis::coherence(d, &scored, &inputs, &by_subject)?;

    // 3. Candidates: a grid over the extra parameters from two starts of
    // the base parameters — the base optimum (which may have bent to mimic
    // the missing effect) and the library's published values — …
    progress("candidates: grids");
    let mut cand = Vec::new();
    let mut grid_jobs = Vec::new();
    let mut starts = Vec::new();
    for &e in &opts.candidates {
        let cspec = ModelSpec {
            name: opts.model.clone(),
            effects: vec![e],
            set: Vec::new(),
        };
        let mut axes_of = Vec::new();
        for (s, opt) in d.subjects.iter().zip(&base_opt) {
            let m = cspec.build(&view, s.fit)?;
            let axes = candidates::axes(e, &m);
            let published = free
                .iter()
                .map(|n| Ok(m.params[m.param_index(n)?].value))
                .collect::<Result<Vec<f64>, crate::model::ModelError>>()?;
            for start in [opt.clone(), published] {
                grid_jobs.push(GridJob {
                    model: ModelSpec {
                        set: free.iter().cloned().zip(start.iter().copied()).collect(),
                        ..cspec.clone()
                    },
                    target: s.fit,
                    free: axes.iter().map(|a| a.name.to_string()).collect(),
                    points: candidates::grid_points(&axes),
                    objective: objective.clone(),
                });
                starts.push(start);
            }
            axes_of.push(axes);
        }
        cand.push((e, cspec, axes_of));
    }
    let grid = work::run(exec, &grid_jobs)?;
    // …then a polish of base and extra parameters together from the best.
    progress("candidates: polish");
    let mut jobs = Vec::new();
    // Polishes per group (one candidate's starts for one subject), in order.
    let mut groups = Vec::new();
    let mut k = 0;
    for (_, cspec, axes_of) in &cand {
        for (s, axes) in d.subjects.iter().zip(axes_of) {
            let mut ranked: Vec<(f64, Vec<f64>)> = Vec::new();
            for j in [k, k + 1] {
                let (scores, points) = (&grid[j], &grid_jobs[j].points);
                evaluations += scores.len() as u64;
                for (sc, p) in scores.iter().zip(points) {
                    let mut start = starts[j].clone();
                    start.extend(p.iter().copied());
                    ranked.push((sc.objective, start));
                }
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
            let mut names = free.clone();
            names.extend(axes.iter().map(|a| a.name.to_string()));
            let fast = cspec.build(&view, s.fit)?.has_linear_links();
            let (iters, n_starts) = if fast {
                (opts.linear_polish_iters, POLISH_STARTS)
            } else {
                (opts.nonlinear_polish_iters, 1)
            };
            groups.push(n_starts.min(ranked.len()));
            for (_, start) in ranked.into_iter().take(n_starts) {
                jobs.push(polish_job(
                    cspec.clone(),
                    s.fit,
                    names.clone(),
                    start,
                    (lo.clone(), hi.clone()),
                    iters,
                    &objective,
                ));
            }
            k += 2;
        }
    }
    // The reference: its effect polished from the true values, bounded
    // like a candidate (the base a span either side, the extras by their
    // axes, widened to hold the truth).
    let reference = match &opts.reference {
        None => None,
        Some(r) => {
            let rspec = ModelSpec {
                name: opts.model.clone(),
                effects: vec![r.effect],
                set: Vec::new(),
            };
            let mut names = free.clone();
            names.extend(r.effect.param_names().iter().map(|n| n.to_string()));
            for s in &d.subjects {
                let missing = |what: &str| {
                    DiagnoseError::Design(format!(
                        "the reference has no {what} for subject `{}`",
                        s.id
                    ))
                };
                let truth = r.subjects.get(&s.id).ok_or_else(|| missing("values"))?;
                let start = names
                    .iter()
                    .map(|n| {
                        truth
                            .get(n)
                            .copied()
                            .ok_or_else(|| missing(&format!("`{n}`")))
                    })
                    .collect::<Result<Vec<f64>, _>>()?;
                let m = rspec.build(&view, s.fit)?;
                let (mut lo, mut hi) = bounds(&start[..free.len()]);
                for (a, v) in candidates::axes(r.effect, &m)
                    .iter()
                    .zip(&start[free.len()..])
                {
                    lo.push(a.lower.min(*v));
                    hi.push(a.upper.max(*v));
                }
                let iters = if m.has_linear_links() {
                    opts.linear_polish_iters
                } else {
                    opts.nonlinear_polish_iters
                };
                groups.push(1);
                jobs.push(polish_job(
                    rspec.clone(),
                    s.fit,
                    names.clone(),
                    start,
                    (lo, hi),
                    iters,
                    &objective,
                ));
            }
            Some((r.effect, rspec, names))
        }
    };
    // Per group the best polish by the fit half's objective (ties: the
    // earlier start) goes on.
    let mut kept = Vec::new();
    let mut polished = Vec::new();
    let results = work::run(exec, &jobs)?;
    let mut first = jobs.into_iter().zip(results);
    for &n in &groups {
        let mut pick: Option<(f64, PolishJob, Polished)> = None;
        for (job, res) in first.by_ref().take(n) {
            evaluations += res.evaluations;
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
    // Nelder–Mead stalls in long valleys (base and extra parameters trade
    // off); one restart from its own optimum costs little for the
    // candidates simulated by a recurrence (linear springs, delayed
    // feedback included) and moves them on. RK4 ones keep one pass.
    let mut again = Vec::new();
    let mut which = Vec::new();
    for (i, (job, res)) in kept.iter().zip(&polished).enumerate() {
        if job.model.build(&view, job.target)?.has_linear_links() {
            again.push(polish_job(
                job.model.clone(),
                job.target,
                job.free.clone(),
                res.best.clone(),
                (job.lower.clone(), job.upper.clone()),
                job.max_iters,
                &objective,
            ));
            which.push(i);
        }
    }
    for (i, r) in which.into_iter().zip(work::run(exec, &again)?) {
        evaluations += r.evaluations;
        polished[i] = r;
    }
    let mut results = polished.into_iter();
    let mut finish = |e: Effect, spec: &ModelSpec, names: &[String]| {
        let mut best = Vec::new();
        for _ in &d.subjects {
            match results.next() {
                Some(p) => best.push(p.best),
                None => {
                    return Err(DiagnoseError::Design(
                        "candidate polish: missing result".into(),
                    ))
                }
            }
        }
        let sc = score(d, &view, &scored, spec, names, &best)?;
        let mut parameters = BTreeMap::new();
        for (i, n) in names.iter().enumerate() {
            let v: Vec<f64> = best.iter().map(|b| b[i]).collect();
            parameters.insert(n.clone(), uncertain(&v));
        }
        let c = report::candidate(
            e,
            names.len() - free.len(),
            parameters,
            &base_scored.gap,
            sc.gap,
            d,
            &amplitude,
            &coherence,
        );
        Ok::<_, DiagnoseError>((c, sc.model))
    };
    let mut out = Vec::new();
    let mut predictions = BTreeMap::new();
    for (e, cspec, axes_of) in &cand {
        let mut names = free.clone();
        names.extend(axes_of[0].iter().map(|a| a.name.to_string()));
        let (c, model) = finish(*e, cspec, &names)?;
        predictions.insert(e.name().to_string(), model);
        out.push(c);
    }
    let reference = reference
        .map(|(e, rspec, names)| finish(e, &rspec, &names).map(|r| r.0))
        .transpose()?;
    let mut base_parameters = BTreeMap::new();
    for (i, n) in free.iter().enumerate() {
        let v: Vec<f64> = base_opt.iter().map(|b| b[i]).collect();
        base_parameters.insert(n.clone(), uncertain(&v));
    }
    let plot_data = plots::PlotData::new(d, &view, &scored, base_scored.model, predictions)?;
    Ok(report::assemble(
        d,
        &opts.model,
        base_scored.gap,
        base_parameters,
        coherence,
        amplitude,
        out,
        reference,
        evaluations,
        plot_data,
    ))
}
