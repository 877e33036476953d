//! Stages 1–2: the base model fitted on every fit half, its per-trial
//! residuals (the noise floor and the null, set on the design), its
//! held-out gap, and the per-trial refits whose drift with excitation
//! strength and the residual's coherence with the input sign the gap.

use super::analysis::{self, AmplitudeDrift, BandCoherence, Gap};
use super::design::Design;
use super::null::Sensitivity;
use super::score::score;
use crate::diagnose::context::{across_subjects, Context};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::Uncertain;
use crate::fit::{fit_targets, FitPlan};
use std::collections::BTreeMap;

/// The base model's results: what every candidate is judged against.
pub(super) struct Base {
    /// The fit-half optimum per subject.
    pub opt: Vec<Vec<f64>>,
    /// The fitted parameters across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// The held-out gap.
    pub gap: Gap,
    /// Held-out predictions `[subject][k][sample]`.
    pub model: Vec<Vec<Vec<f64>>>,
    /// Drift of the per-trial refits with the trial's peak input.
    pub amplitude: AmplitudeDrift,
    /// Input–residual coherence per channel and band.
    pub coherence: BTreeMap<String, Vec<BandCoherence>>,
}

/// Stages 1–2 on design `d`: sets its floor and null, then scores the base
/// model and signs its gap.
pub(super) fn base(cx: &mut Context, d: &mut Design) -> Result<Base, DiagnoseError> {
    // The base model on every fit half; its per-trial residuals give the
    // noise floor and the coherence.
    let opt = fit_base(cx, d)?;
    let residuals = trial_residuals(cx, d, &opt)?;
    let inputs = d
        .subjects
        .iter()
        .map(|sub| sub.trials.iter().map(|&t| cx.view.input(t)).collect())
        .collect::<Result<Vec<Vec<&[f64]>>, _>>()?;
    d.set_floor(&cx.sites, &residuals)?;
    let sens = null_sensitivities(cx, d, &opt)?;
    d.set_null(&residuals, &sens)?;
    let scored = score(cx, d, &cx.spec, &cx.free, &opt)?;

    // Per-trial refits of the base model: drift with excitation strength.
    cx.note("base model: per-trial refits");
    let trial_values = trial_refits(cx, d, &opt)?;
    let peaks: Vec<Vec<f64>> = d.subjects.iter().map(|s| s.peaks.clone()).collect();
    let amplitude = analysis::drift(&cx.free, &peaks, &trial_values);
    let coherence = analysis::coherence(d, &cx.scored, &inputs, &residuals)?;
    Ok(Base {
        parameters: across_subjects(&cx.free, &opt),
        opt,
        gap: scored.gap,
        model: scored.model,
        amplitude,
        coherence,
    })
}

/// Stage 1: the base model fitted on every subject's fit half (the fit's
/// grid search and polish); the optimum per subject.
fn fit_base(cx: &mut Context, d: &Design) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    let plan = FitPlan {
        model: cx.spec.clone(),
        free: cx.free.clone(),
        defaults: cx.defaults.clone(),
        targets: d.subjects.iter().map(|s| s.fit).collect(),
        objective: cx.objective.clone(),
        options: cx.opts.base_fit.clone(),
    };
    cx.note("base model: fit halves");
    let progress = &mut *cx.progress;
    let fits = fit_targets(&plan, &mut *cx.exec, &mut |p| {
        progress(&format!("base {}", p.stage))
    })?;
    cx.evaluations += fits.iter().map(|f| f.evaluations).sum::<u64>();
    Ok(fits.into_iter().map(|f| f.best).collect())
}

/// Per-trial residuals `[subject][trial][channel][sample]` of the base
/// model at the subject's fit-half optimum `base_opt[subject]` (each
/// trial's own input).
fn trial_residuals(
    cx: &Context,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<Vec<Vec<Vec<Vec<f64>>>>, DiagnoseError> {
    d.subjects
        .iter()
        .zip(base_opt)
        .map(|(sub, v)| {
            sub.trials
                .iter()
                .map(|&t| {
                    let pred = cx.predict(&cx.spec, t, &cx.free, v)?;
                    Ok(cx
                        .measured(t)?
                        .into_iter()
                        .zip(pred)
                        .map(|(m, p)| m.iter().zip(p).map(|(m, p)| m - p).collect())
                        .collect())
                })
                .collect()
        })
        .collect()
}

/// Stage 1b: per subject, the sensitivities of the base model's fit- and
/// test-half predictions to its free parameters at the fit-half optimum
/// (central differences in ln θ), for the bootstrap null's linearised
/// refit ([`Design::set_null`]).
fn null_sensitivities(
    cx: &Context,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<Vec<Sensitivity>, DiagnoseError> {
    let mut out = Vec::with_capacity(d.subjects.len());
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let (fit, test) = (
            cx.log_sensitivities(sub.fit, opt)?,
            cx.log_sensitivities(sub.test, opt)?,
        );
        let fit_energy = cx
            .measured(sub.fit)?
            .iter()
            .map(|m| m.iter().map(|v| v * v).sum())
            .collect();
        out.push(Sensitivity {
            fit,
            test,
            fit_energy,
        });
    }
    Ok(out)
}

/// Stage 2: the base model refitted on every trial from its subject's
/// optimum; the values `[subject][trial][parameter]`.
fn trial_refits(
    cx: &mut Context,
    d: &Design,
    base_opt: &[Vec<f64>],
) -> Result<Vec<Vec<Vec<f64>>>, DiagnoseError> {
    let mut jobs = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let bounds = cx.span_bounds(opt);
        for &t in &sub.trials {
            jobs.push(cx.polish_job(
                cx.spec.clone(),
                t,
                (cx.free.clone(), opt.clone()),
                bounds.clone(),
                cx.opts.trial_polish_iters,
            ));
        }
    }
    let results = cx.run(&jobs)?;
    cx.evaluations += results.iter().map(|p| p.evaluations).sum::<u64>();
    let mut it = results.into_iter().map(|p| p.best);
    Ok(d.subjects
        .iter()
        .map(|s| it.by_ref().take(s.trials.len()).collect())
        .collect())
}
