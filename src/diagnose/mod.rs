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
//!    per frequency) and the gap statistic's null, a parametric bootstrap
//!    of the whole held-out procedure fitting included
//!    ([`Design::set_null`], after the base fit).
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
pub mod continuous;
pub mod design;
mod plot_data;
mod report;
pub mod stats;
mod verdict;

pub use design::{design, Design, Sensitivity, SubjectSplit};
pub use plot_data::PlotData;
pub use report::{
    Candidate, ChannelShrink, Diagnosis, Holdout, Remaining, RunnerUp, Tests, Uncertain,
    UnknownVerdict, Verdict,
};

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
    /// Bootstrap replicates (random re-splits) of the gap statistic's null.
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
    /// The bump study's model, all five candidates, 400 bootstrap replicates, the
    /// fit's default search for the base, 400 / 80 / 150 polish iterations,
    /// no reference.
    fn default() -> Self {
        DiagnoseOptions {
            model: "bump-2dof".into(),
            candidates: Effect::CANDIDATES.to_vec(),
            null_splits: 400,
            // The diagnosis keeps the fixed bounds its confusion table was
            // measured with: its candidates are bounded around the base
            // optimum, not around the defaults.
            base_fit: FitOptions {
                widen_rounds: 0,
                ..FitOptions::default()
            },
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

/// Held-out predictions and gap of `spec` with `free` set to `values[subject]`.
fn score(
    d: &Design,
    s: &Setup,
    spec: &ModelSpec,
    free: &[String],
    values: &[Vec<f64>],
) -> Result<Scored, DiagnoseError> {
    let view = &s.view;
    let mut measured = Vec::new();
    let mut model = Vec::new();
    let mut inputs = Vec::new();
    for (sub, v) in d.subjects.iter().zip(values) {
        model.push(predict(view, spec, sub.test, free, v, &s.sites)?);
        measured.push(
            s.scored
                .iter()
                .map(|&c| view.output(sub.test, c))
                .collect::<Result<Vec<_>, _>>()?,
        );
        inputs.push(view.input(sub.test)?);
    }
    Ok(Scored {
        gap: analysis::gap(d, &s.scored, &measured, &model, &inputs)?,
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

/// Each parameter `names[i]` across subjects (`values[subject][i]`).
fn across_subjects(names: &[String], values: &[Vec<f64>]) -> BTreeMap<String, Uncertain> {
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let v: Vec<f64> = values.iter().map(|b| b[i]).collect();
            (n.clone(), uncertain(&v))
        })
        .collect()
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

/// What every stage shares: the data, the base model, the scored channels
/// and the fits' objective.
struct Setup<'a> {
    view: TargetView<'a>,
    opts: &'a DiagnoseOptions,
    spec: ModelSpec,
    /// Design channel indices the model has a site for.
    scored: Vec<usize>,
    /// Their names.
    sites: Vec<String>,
    objective: Objective,
    /// The base model's free parameters.
    free: Vec<String>,
    /// Their published values.
    defaults: Vec<f64>,
}

/// A candidate effect, its model and its searched axes per subject
/// ([`candidates::search_axes`]).
struct Planned {
    effect: Effect,
    spec: ModelSpec,
    axes: Vec<Vec<candidates::Axis>>,
}

/// Runs the diagnosis of design `d` with `opts`, every fit through `exec`:
/// the base model on the fit halves ([`fit_base`]), the noise floor from its
/// per-trial residuals ([`trial_residuals`]), the drift of per-trial refits
/// ([`trial_refits`]), the candidates' grids ([`candidate_grids`]) and
/// polishes ([`candidate_polishes`], [`reference_polishes`],
/// [`best_polishes`], [`restart_polishes`]), each scored on the test halves
/// ([`score_fitted`]) and judged ([`verdict::judge`]); when no single
/// effect leaves the gap at the floor, the best pair is fitted
/// ([`pair_polishes`], [`score_pair`]) and reported.
pub fn diagnose(
    d: &mut Design,
    exec: &mut dyn Backend,
    opts: &DiagnoseOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Diagnosis, DiagnoseError> {
    let store = d.store.clone();
    let setup = setup(&d.channels, d.subjects[0].fit, store.view(), opts)?;
    let mut evaluations = 0u64;

    // 1. The base model on every fit half; its per-trial residuals give the
    // noise floor and the coherence.
    let base_opt = fit_base(&setup, d, exec, &mut evaluations, progress)?;
    let (inputs, residuals) = trial_residuals(&setup, d, &base_opt)?;
    d.set_floor(&setup.sites, &residuals)?;
    let sens = null_sensitivities(&setup, d, &base_opt)?;
    d.set_null(&residuals, &sens)?;
    let d: &Design = d;
    let base_scored = score(d, &setup, &setup.spec, &setup.free, &base_opt)?;

    // 2. Per-trial refits of the base model: drift with excitation strength.
    progress("base model: per-trial refits");
    let trial_values = trial_refits(&setup, d, &base_opt, exec, &mut evaluations)?;
    let peaks: Vec<Vec<f64>> = d.subjects.iter().map(|s| s.peaks.clone()).collect();
    let amplitude = analysis::drift(&setup.free, &peaks, &trial_values);
    let coherence = analysis::coherence(d, &setup.scored, &inputs, &residuals)?;

    // 3. Candidates: grids, then polishes from the best grid points, the
    // best polish per subject restarted once.
    progress("candidates: grids");
    let (planned, grids) = candidate_grids(&setup, d, &base_opt, exec)?;
    progress("candidates: polish");
    let (mut jobs, mut groups) = candidate_polishes(&setup, d, &planned, grids, &mut evaluations)?;
    let reference = match &opts.reference {
        None => None,
        Some(r) => Some(reference_polishes(&setup, d, r, &mut jobs, &mut groups)?),
    };
    let (mut kept, mut polished) = best_polishes(exec, jobs, &groups, &mut evaluations)?;
    restart_polishes(&setup, exec, &mut kept, &mut polished, &mut evaluations)?;
    finish_polishes(&setup, exec, &mut kept, &mut polished, &mut evaluations)?;
    let singles = Singles {
        planned: &planned,
        jobs: &kept,
        polished: polished.clone(),
    };

    // 4. Every candidate scored on the test halves, then judged.
    let mut polished = polished.into_iter();
    let mut scored = Vec::new();
    let mut predictions = BTreeMap::new();
    for (g, p) in planned.iter().enumerate() {
        // The kept jobs' own names: the full form frees axes the search held.
        let names = kept[g * d.subjects.len()].free.clone();
        let (c, model) = score_fitted(
            &setup,
            d,
            &base_scored.gap,
            &amplitude,
            &coherence,
            (p.effect, &p.spec, &names),
            &mut polished,
        )?;
        predictions.insert(p.effect.name().to_string(), model);
        scored.push((p.effect, c));
    }
    let reference = reference
        .map(|(e, rspec, names)| {
            score_fitted(
                &setup,
                d,
                &base_scored.gap,
                &amplitude,
                &coherence,
                (e, &rspec, &names),
                &mut polished,
            )
            .map(|r| r.0)
        })
        .transpose()?;
    let ranked = verdict::rank(scored);
    // The runner-up test compares the two best only (a swap keeps the two).
    let energies_of = ranked
        .iter()
        .take(2)
        .filter_map(|(_, c)| predictions.get(&c.effect).map(|m| (&c.effect, m)))
        .map(|(n, m)| Ok((n.clone(), subject_energies(d, &setup, m)?)))
        .collect::<Result<BTreeMap<String, Vec<Vec<f64>>>, DiagnoseError>>()?;
    let base_parameters = across_subjects(&setup.free, &base_opt);
    let plot_data = PlotData::new(
        d,
        &setup.view,
        &setup.scored,
        base_scored.model,
        predictions,
    )?;
    // 5. When no single effect leaves the gap at the floor: the best pair.
    let (ranked, runner_up) =
        verdict::settle(d, &base_scored.gap, ranked, &energies_of, &setup.sites);
    // The first of the seconds whose combined model builds (two effects
    // may claim the same site, e.g. head-rotation and muscle-reflex).
    let pair = verdict::pair_wanted(&base_scored.gap, &ranked).and_then(|(a, seconds)| {
        seconds.into_iter().map(|b| (a, b)).find(|&(a, b)| {
            ModelSpec {
                name: opts.model.clone(),
                effects: vec![a, b],
                set: Vec::new(),
            }
            .build(&setup.view, d.subjects[0].fit)
            .is_ok()
        })
    });
    let pair = match pair {
        None => None,
        Some(pair) => {
            progress("candidates: best pair");
            let fitted = pair_polishes(&setup, d, exec, pair, &singles, &mut evaluations)?;
            Some(score_pair(
                &setup,
                d,
                &base_scored.gap,
                &amplitude,
                &coherence,
                pair,
                fitted,
            )?)
        }
    };
    let (candidates, verdict) =
        verdict::judge(&base_scored.gap, ranked, pair.as_ref(), runner_up.as_ref());
    Ok(report::assemble(
        d,
        &opts.model,
        base_scored.gap,
        base_parameters,
        coherence,
        amplitude,
        candidates,
        verdict,
        reference,
        pair,
        runner_up,
        evaluations,
        plot_data,
    ))
}

/// Held-out residual energy `[subject][k]` of the test-half predictions
/// `model[subject][k][sample]` (k: position among the scored channels).
fn subject_energies(
    d: &Design,
    s: &Setup,
    model: &[Vec<Vec<f64>>],
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    d.subjects
        .iter()
        .zip(model)
        .map(|(sub, pred)| {
            s.scored
                .iter()
                .zip(pred)
                .map(|(&c, p)| {
                    let m = s.view.output(sub.test, c)?;
                    Ok(m.iter().zip(p).map(|(m, p)| (m - p) * (m - p)).sum())
                })
                .collect()
        })
        .collect()
}

/// The scored channels (those the base model has a site for), the RMSD
/// objective over them and the base model's free parameters.
/// `channels`: the design's output channels; `first`: a target to build
/// the model for.
fn setup<'a>(
    channels: &[String],
    first: usize,
    view: TargetView<'a>,
    opts: &'a DiagnoseOptions,
) -> Result<Setup<'a>, DiagnoseError> {
    let spec = ModelSpec::named(&opts.model);
    let base = spec.build(&view, first)?;
    let scored: Vec<usize> = (0..channels.len())
        .filter(|&c| base.site_index(&channels[c]).is_ok())
        .collect();
    if scored.is_empty() {
        return Err(DiagnoseError::Design(format!(
            "model `{}` has no site among the channels {:?}",
            opts.model, channels
        )));
    }
    let sites: Vec<String> = scored.iter().map(|&c| channels[c].clone()).collect();
    let objective = Objective {
        criterion: Criterion::Rmsd,
        weights: sites.iter().map(|c| (c.clone(), 1.0)).collect(),
    };
    let free = base
        .free_indices()
        .iter()
        .map(|&i| base.params[i].name.clone())
        .collect();
    let defaults = base
        .free_indices()
        .iter()
        .map(|&i| base.params[i].value)
        .collect();
    Ok(Setup {
        view,
        opts,
        spec,
        scored,
        sites,
        objective,
        free,
        defaults,
    })
}

/// Bounds a span either side of `v`.
fn span_bounds(s: &Setup, v: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let span = s.opts.base_fit.span;
    (
        v.iter().map(|x| x / span).collect(),
        v.iter().map(|x| x * span).collect(),
    )
}

/// Stage 1: the base model fitted on every subject's fit half (the fit's
/// grid search and polish); the optimum per subject.
fn fit_base(
    s: &Setup,
    d: &Design,
    exec: &mut dyn Backend,
    evaluations: &mut u64,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    let plan = FitPlan {
        model: s.spec.clone(),
        free: s.free.clone(),
        defaults: s.defaults.clone(),
        targets: d.subjects.iter().map(|s| s.fit).collect(),
        objective: s.objective.clone(),
        options: s.opts.base_fit.clone(),
    };
    progress("base model: fit halves");
    let fits = fit_targets(&plan, exec, &mut |p| progress(&format!("base {}", p.stage)))?;
    *evaluations += fits.iter().map(|f| f.evaluations).sum::<u64>();
    Ok(fits.into_iter().map(|f| f.best).collect())
}

/// Per-trial residuals `[subject][trial][channel][sample]` of the base
/// model (the subject's fit-half optimum, each trial's own input), with
/// the inputs `[subject][trial]`.
#[allow(clippy::type_complexity)]
fn trial_residuals<'v>(
    s: &Setup<'v>,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<(Vec<Vec<&'v [f64]>>, Vec<Vec<Vec<Vec<f64>>>>), DiagnoseError> {
    let view = &s.view;
    let mut inputs = Vec::new();
    let mut by_subject = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let mut mine = Vec::new();
        let mut theirs = Vec::new();
        for &t in &sub.trials {
            let pred = predict(view, &s.spec, t, &s.free, opt, &s.sites)?;
            let res = s
                .scored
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
    Ok((inputs, by_subject))
}

/// Log step of the sensitivities' central differences.
const SENSITIVITY_STEP: f64 = 1e-4;

/// Stage 1b: per subject, the sensitivities of the base model's fit- and
/// test-half predictions to its free parameters at the fit-half optimum
/// (central differences in ln θ), for the bootstrap null's linearised
/// refit ([`Design::set_null`]).
fn null_sensitivities(
    s: &Setup,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<Vec<Sensitivity>, DiagnoseError> {
    let mut out = Vec::with_capacity(d.subjects.len());
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let (fit, test) = (
            log_sensitivities(s, sub.fit, opt)?,
            log_sensitivities(s, sub.test, opt)?,
        );
        let fit_energy = s
            .scored
            .iter()
            .map(|&c| Ok(s.view.output(sub.fit, c)?.iter().map(|v| v * v).sum()))
            .collect::<Result<Vec<f64>, FitError>>()?;
        out.push(Sensitivity {
            fit,
            test,
            fit_energy,
        });
    }
    Ok(out)
}

/// `∂ prediction / ∂ ln θ_p` of the base model on `target` at `opt`,
/// `[p][k][sample]` (k: position among the scored channels), by central
/// differences.
fn log_sensitivities(
    s: &Setup,
    target: usize,
    opt: &[f64],
) -> Result<Vec<Vec<Vec<f64>>>, DiagnoseError> {
    let mut h = Vec::with_capacity(opt.len());
    for p in 0..opt.len() {
        let at = |sign: f64| {
            let mut v = opt.to_vec();
            v[p] *= (sign * SENSITIVITY_STEP).exp();
            predict(&s.view, &s.spec, target, &s.free, &v, &s.sites)
        };
        let (up, down) = (at(1.0)?, at(-1.0)?);
        h.push(
            up.iter()
                .zip(&down)
                .map(|(u, w)| {
                    u.iter()
                        .zip(w)
                        .map(|(a, b)| (a - b) / (2.0 * SENSITIVITY_STEP))
                        .collect()
                })
                .collect(),
        );
    }
    Ok(h)
}

/// Stage 2: the base model refitted on every trial from its subject's
/// optimum; the values `[subject][trial][parameter]`.
fn trial_refits(
    s: &Setup,
    d: &Design,
    base_opt: &[Vec<f64>],
    exec: &mut dyn Backend,
    evaluations: &mut u64,
) -> Result<Vec<Vec<Vec<f64>>>, DiagnoseError> {
    let mut jobs = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let (lo, hi) = span_bounds(s, opt);
        for &t in &sub.trials {
            jobs.push(polish_job(
                s.spec.clone(),
                t,
                s.free.clone(),
                opt.clone(),
                (lo.clone(), hi.clone()),
                s.opts.trial_polish_iters,
                &s.objective,
            ));
        }
    }
    let results = work::run(exec, &jobs)?;
    *evaluations += results.iter().map(|p| p.evaluations).sum::<u64>();
    let mut it = results.into_iter().map(|p| p.best);
    Ok(d.subjects
        .iter()
        .map(|s| it.by_ref().take(s.trials.len()).collect())
        .collect())
}

/// The grid jobs of stage 3 with their answers and the base start of each.
struct Grids {
    jobs: Vec<GridJob>,
    results: Vec<Vec<f64>>,
    starts: Vec<Vec<f64>>,
}

/// Stage 3a: per candidate and subject, a grid over the extra parameters
/// from two starts of the base parameters — the base optimum (which may
/// have bent to mimic the missing effect) and the library's published
/// values.
fn candidate_grids(
    s: &Setup,
    d: &Design,
    base_opt: &[Vec<f64>],
    exec: &mut dyn Backend,
) -> Result<(Vec<Planned>, Grids), DiagnoseError> {
    let mut planned = Vec::new();
    let mut jobs = Vec::new();
    let mut starts = Vec::new();
    for &e in &s.opts.candidates {
        let cspec = ModelSpec {
            name: s.opts.model.clone(),
            effects: vec![e],
            set: Vec::new(),
        };
        let mut axes_of = Vec::new();
        for (sub, opt) in d.subjects.iter().zip(base_opt) {
            let m = cspec.build(&s.view, sub.fit)?;
            let axes = candidates::search_axes(e, &m);
            let published = s
                .free
                .iter()
                .map(|n| Ok(m.params[m.param_index(n)?].value))
                .collect::<Result<Vec<f64>, crate::model::ModelError>>()?;
            for start in [opt.clone(), published] {
                let mut set: Vec<(String, f64)> =
                    s.free.iter().cloned().zip(start.iter().copied()).collect();
                set.extend(search_set(e));
                jobs.push(GridJob {
                    model: ModelSpec {
                        set,
                        ..cspec.clone()
                    },
                    target: sub.fit,
                    free: axes.iter().map(|a| a.name.to_string()).collect(),
                    points: candidates::grid_points(&axes),
                    objective: s.objective.clone(),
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
    let results = work::run(exec, &jobs)?;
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
fn candidate_polishes(
    s: &Setup,
    d: &Design,
    planned: &[Planned],
    grids: Grids,
    evaluations: &mut u64,
) -> Result<(Vec<PolishJob>, Vec<usize>), DiagnoseError> {
    let span = s.opts.base_fit.span;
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
                *evaluations += grid[j].len() as u64;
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
            let mut names = s.free.clone();
            names.extend(axes.iter().map(|a| a.name.to_string()));
            let search = ModelSpec {
                set: search_set(p.effect),
                ..p.spec.clone()
            };
            let fast = search.build(&s.view, sub.fit)?.simulated_by_recurrence();
            let (iters, n_starts) = if fast {
                (s.opts.linear_polish_iters, POLISH_STARTS)
            } else {
                (s.opts.nonlinear_polish_iters, NONLINEAR_POLISH_STARTS)
            };
            let order: Vec<(usize, usize)> = ranked.iter().map(|&(_, j, i)| (j, i)).collect();
            let chosen = candidates::spread_starts(axes, &order, n_starts);
            groups.push(chosen.len());
            for c in chosen {
                let (_, j, i) = ranked[c];
                let mut start = starts[j].clone();
                start.extend_from_slice(grid_jobs[j].point(i));
                jobs.push(polish_job(
                    search.clone(),
                    sub.fit,
                    names.clone(),
                    start,
                    (lo.clone(), hi.clone()),
                    iters,
                    &s.objective,
                ));
            }
            k += 2;
        }
    }
    Ok((jobs, groups))
}

/// Stage 3c (validation only): the reference's effect polished from the
/// true values, bounded like a candidate (the base a span either side, the
/// extras by their axes, widened to hold the truth; an extra the key lacks
/// starts at the model's default); appends one group of
/// one polish per subject. Returns the effect, its model and its
/// parameter names.
fn reference_polishes(
    s: &Setup,
    d: &Design,
    r: &Reference,
    jobs: &mut Vec<PolishJob>,
    groups: &mut Vec<usize>,
) -> Result<(Effect, ModelSpec, Vec<String>), DiagnoseError> {
    let free = &s.free;
    let rspec = ModelSpec {
        name: s.opts.model.clone(),
        effects: vec![r.effect],
        set: Vec::new(),
    };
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
        let m = rspec.build(&s.view, sub.fit)?;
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
        let (mut lo, mut hi) = span_bounds(s, &start[..free.len()]);
        for (a, v) in candidates::axes(r.effect, &m)
            .iter()
            .zip(&start[free.len()..])
        {
            lo.push(a.lower.min(*v));
            hi.push(a.upper.max(*v));
        }
        let iters = if m.simulated_by_recurrence() {
            s.opts.linear_polish_iters
        } else {
            s.opts.nonlinear_polish_iters
        };
        groups.push(1);
        jobs.push(polish_job(
            rspec.clone(),
            sub.fit,
            names.clone(),
            start,
            (lo, hi),
            iters,
            &s.objective,
        ));
    }
    Ok((r.effect, rspec, names))
}

/// Stage 3d: runs the polishes; per group the best by the fit half's
/// objective (ties: the earlier start) goes on, with its job.
fn best_polishes(
    exec: &mut dyn Backend,
    jobs: Vec<PolishJob>,
    groups: &[usize],
    evaluations: &mut u64,
) -> Result<(Vec<PolishJob>, Vec<Polished>), DiagnoseError> {
    let mut kept = Vec::new();
    let mut polished = Vec::new();
    let results = work::run(exec, &jobs)?;
    let mut first = jobs.into_iter().zip(results);
    for &n in groups {
        let mut pick: Option<(f64, PolishJob, Polished)> = None;
        for (job, res) in first.by_ref().take(n) {
            *evaluations += res.evaluations;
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
fn restart_polishes(
    s: &Setup,
    exec: &mut dyn Backend,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
    evaluations: &mut u64,
) -> Result<(), DiagnoseError> {
    repolish(s, exec, kept, polished, evaluations, true, |job| {
        Ok(Some(Again {
            model: job.model.clone(),
            max_iters: job.max_iters,
            freed: Vec::new(),
        }))
    })
}

/// A candidate's search form ([`candidates::search_form`]) as `set` entries.
fn search_set(e: Effect) -> Vec<(String, f64)> {
    candidates::search_form(e)
        .iter()
        .map(|&(n, v)| (n.to_string(), v))
        .collect()
}

/// Stage 3f: candidates searched in a cheaper form (a head linearised
/// about rest) polished once more in their full form (the large-angle
/// head, RK4) from their best, within the same bounds, the axes the search
/// held ([`candidates::held_in_search`]) freed from the model's defaults
/// within their axes' bounds; the full form's job and result replace the
/// search form's (their scores are of different models, so they are not
/// compared).
fn finish_polishes(
    s: &Setup,
    exec: &mut dyn Backend,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
    evaluations: &mut u64,
) -> Result<(), DiagnoseError> {
    repolish(s, exec, kept, polished, evaluations, false, |job| {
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
        let m = full.build(&s.view, job.target)?;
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
            max_iters: s.opts.nonlinear_polish_iters,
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
#[allow(clippy::too_many_arguments)]
fn repolish(
    s: &Setup,
    exec: &mut dyn Backend,
    kept: &mut [PolishJob],
    polished: &mut [Polished],
    evaluations: &mut u64,
    only_better: bool,
    next: impl Fn(&PolishJob) -> Result<Option<Again>, DiagnoseError>,
) -> Result<(), DiagnoseError> {
    let mut again = Vec::new();
    let mut which = Vec::new();
    for (i, (job, res)) in kept.iter().zip(polished.iter()).enumerate() {
        if let Some(a) = next(job)? {
            let (mut free, mut start) = (job.free.clone(), res.best.clone());
            let (mut lower, mut upper) = (job.lower.clone(), job.upper.clone());
            for (axis, v) in a.freed {
                free.push(axis.name.to_string());
                start.push(v);
                lower.push(axis.lower);
                upper.push(axis.upper);
            }
            again.push(polish_job(
                a.model,
                job.target,
                free,
                start,
                (lower, upper),
                a.max_iters,
                &s.objective,
            ));
            which.push(i);
        }
    }
    let results = work::run(exec, &again)?;
    for ((i, r), job) in which.into_iter().zip(results).zip(again) {
        *evaluations += r.evaluations;
        if !only_better || r.score.objective >= polished[i].score.objective {
            polished[i] = r;
            kept[i] = job;
        }
    }
    Ok(())
}

/// Stage 4: one fitted effect (its polishes, one per subject, taken from
/// `results`) scored on the test halves against the base gap; with its
/// held-out predictions.
#[allow(clippy::type_complexity)]
fn score_fitted(
    s: &Setup,
    d: &Design,
    base_gap: &Gap,
    amplitude: &analysis::AmplitudeDrift,
    coherence: &BTreeMap<String, Vec<analysis::BandCoherence>>,
    (e, spec, names): (Effect, &ModelSpec, &[String]),
    results: &mut impl Iterator<Item = Polished>,
) -> Result<(Candidate, Vec<Vec<Vec<f64>>>), DiagnoseError> {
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
    let sc = score(d, s, spec, names, &best)?;
    let parameters = across_subjects(names, &best);
    let c = verdict::candidate(
        e,
        names.len() - s.free.len(),
        parameters,
        base_gap,
        sc.gap,
        d,
        amplitude,
        coherence,
    );
    Ok((c, sc.model))
}

/// The single candidates' polishes, for the pair stage: the planned
/// effects and, per effect then subject, the kept job and its result.
struct Singles<'p> {
    planned: &'p [Planned],
    jobs: &'p [PolishJob],
    polished: Vec<Polished>,
}

/// Stage 5a: the effects `(a, b)` fitted together per subject, from `a`'s
/// optimum (base and `a`'s extras) with `b`'s extras from `b`'s optimum;
/// the base bounded by the union of both candidates' bounds, each extra by
/// its own; restarted once ([`restart_polishes`]).
/// Returns the model, the parameter names and the polishes per subject.
fn pair_polishes(
    s: &Setup,
    d: &Design,
    exec: &mut dyn Backend,
    (a, b): (Effect, Effect),
    singles: &Singles,
    evaluations: &mut u64,
) -> Result<(ModelSpec, Vec<String>, Vec<Polished>), DiagnoseError> {
    let ns = d.subjects.len();
    let nf = s.free.len();
    let group = |e: Effect| {
        singles
            .planned
            .iter()
            .position(|p| p.effect == e)
            .ok_or_else(|| DiagnoseError::Design(format!("pair: {} was not fitted", e.name())))
    };
    let (ga, gb) = (group(a)?, group(b)?);
    let spec = ModelSpec {
        name: s.opts.model.clone(),
        effects: vec![a, b],
        set: Vec::new(),
    };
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
        let iters = if spec.build(&s.view, sub.fit)?.simulated_by_recurrence() {
            s.opts.linear_polish_iters
        } else {
            s.opts.nonlinear_polish_iters
        };
        jobs.push(polish_job(
            spec.clone(),
            sub.fit,
            names.clone(),
            start,
            (
                join(&ja.lower, &jb.lower, f64::min),
                join(&ja.upper, &jb.upper, f64::max),
            ),
            iters,
            &s.objective,
        ));
    }
    let mut polished = work::run(exec, &jobs)?;
    *evaluations += polished.iter().map(|p| p.evaluations).sum::<u64>();
    restart_polishes(s, exec, &mut jobs, &mut polished, evaluations)?;
    Ok((spec, names, polished))
}

/// Stage 5b: the fitted pair scored on the test halves against the base
/// gap ([`verdict::pair_candidate`]).
fn score_pair(
    s: &Setup,
    d: &Design,
    base_gap: &Gap,
    amplitude: &analysis::AmplitudeDrift,
    coherence: &BTreeMap<String, Vec<analysis::BandCoherence>>,
    pair: (Effect, Effect),
    (spec, names, polished): (ModelSpec, Vec<String>, Vec<Polished>),
) -> Result<Candidate, DiagnoseError> {
    let best: Vec<Vec<f64>> = polished.into_iter().map(|p| p.best).collect();
    let sc = score(d, s, &spec, &names, &best)?;
    let parameters = across_subjects(&names, &best);
    Ok(verdict::pair_candidate(
        pair,
        names.len() - s.free.len(),
        parameters,
        base_gap,
        sc.gap,
        d,
        amplitude,
        coherence,
    ))
}
