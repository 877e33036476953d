//! The stage between a fit and its report: what a report states beyond
//! the optimum, computed once from the fits and the data. For fits of
//! averages: the fitted model's response to the measured seat input (the
//! FFT peaks of its head response, its ISO 2631-1 comfort) and what it
//! takes to trust the optimum ([`super::trust`]: bounds, standard errors,
//! correlations, modes). For trial-by-trial fits: every trial's comfort and
//! the residuals' effective number of samples. The reports
//! ([`super::report`], [`super::trial_report`]) only assemble and format
//! these: they neither simulate nor refit.

use super::comfort::{self, FitComfort};
use super::identifiability::{effective_samples, residual};
use super::search::{FitPlan, TargetFit};
use super::trials::{GroupFit, TrialPlan};
use super::trust::{self, FitAssessment};
use super::FitError;
use crate::dsp::spectrum::{amplitude_spectrum, AmplitudeOptions, PeakOptions, Window};
use crate::model::Model;
use crate::preprocess::ModeChoice;
use crate::sim::{simulate_with, Response};
use crate::targets::{TargetKind, TargetView};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Number of FFT head peaks reported (the bump study reports three).
pub const HEAD_PEAKS: usize = 3;

/// What one fit of an average is reported with besides its optimum.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetAppraisal {
    /// Trials averaged.
    pub trials: usize,
    /// [`head_peaks`] of the fitted model's response.
    pub head_peaks_hz: Vec<f64>,
    /// Comfort of the measured series and of the fitted model's response.
    pub comfort: FitComfort,
    /// Bounds, standard errors, correlations, modes, transmissibility peaks.
    pub assessment: FitAssessment,
}

/// A fit with its appraisal.
#[derive(Clone, Debug, PartialEq)]
pub struct Appraised {
    /// The fit.
    pub fit: TargetFit,
    /// Its appraisal.
    pub appraisal: TargetAppraisal,
}

/// Every fit of a population and its subjects, appraised: all a
/// [`super::report::FitReport`] is assembled from.
#[derive(Clone, Debug, PartialEq)]
pub struct AveragesAppraisal {
    /// The model (its units and citation).
    pub model: Model,
    /// Dataset name.
    pub dataset: String,
    /// The population average's fit (`None` in a shard without it).
    pub population: Option<Appraised>,
    /// Each subject's, by id.
    pub subjects: BTreeMap<String, Appraised>,
}

impl AveragesAppraisal {
    /// Adds the fits of another shard of the same plan.
    pub fn merge(&mut self, shard: AveragesAppraisal) {
        if shard.population.is_some() {
            self.population = shard.population;
        }
        self.subjects.extend(shard.subjects);
    }
}

/// The fitted model's response to the target's measured seat input.
fn fitted_response(
    plan: &FitPlan,
    view: &TargetView,
    fit: &TargetFit,
) -> Result<Response, FitError> {
    let model = plan.model.build(view, fit.target)?;
    let mut values = model.values();
    for (name, v) in plan.free.iter().zip(&fit.best) {
        values[model.param_index(name)?] = *v;
    }
    let input = view.input(fit.target)?;
    Ok(simulate_with(&model, &values, view.index.fs_hz, input)?)
}

/// Resonance peaks (Hz, ascending) of the head response of the fitted
/// model to the target's measured seat input (`response`): the bump study's
/// "FFT of the model under the optimised conditions". Hann window,
/// zero-padded to at least 16384 points, peaks between 0.5 and 20 Hz with a
/// prominence of at least 5 % of the largest, the [`HEAD_PEAKS`] largest.
fn head_peaks(response: &Response, fs_hz: f64) -> Result<Vec<f64>, FitError> {
    let Some(head) = response.site("head") else {
        return Ok(Vec::new());
    };
    let nfft = head.len().next_power_of_two().max(16384);
    let spec = amplitude_spectrum(
        head,
        fs_hz,
        &AmplitudeOptions {
            window: Window::Hann,
            nfft: Some(nfft),
        },
    )?;
    let mut peaks = spec.peaks(&PeakOptions {
        min_freq_hz: 0.5,
        max_freq_hz: 20.0,
        min_prominence: 0.05,
        min_distance_hz: 0.5,
        max_peaks: Some(HEAD_PEAKS),
    });
    peaks.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    Ok(peaks.iter().map(|p| p.freq_hz).collect())
}

/// Appraises one fit (`fit.target` in `view`).
fn appraise_target(
    plan: &FitPlan,
    view: &TargetView,
    fit: &TargetFit,
) -> Result<TargetAppraisal, FitError> {
    let response = fitted_response(plan, view, fit)?;
    Ok(TargetAppraisal {
        trials: view.meta(fit.target)?.trials,
        head_peaks_hz: head_peaks(&response, view.index.fs_hz)?,
        comfort: comfort::of_target(view, fit.target, &response)?,
        assessment: trust::assess(plan, view, fit)?,
    })
}

/// Appraises the fits of a plan whose targets are the population average
/// and (some of) the subject averages.
pub fn appraise_averages(
    plan: &FitPlan,
    view: &TargetView,
    fits: Vec<TargetFit>,
) -> Result<AveragesAppraisal, FitError> {
    let first = fits.first().map_or(0, |f| f.target);
    let mut out = AveragesAppraisal {
        model: plan.model.build(view, first)?,
        dataset: view.index.dataset.clone(),
        population: None,
        subjects: BTreeMap::new(),
    };
    for fit in fits {
        let meta = view.meta(fit.target)?;
        let appraisal = appraise_target(plan, view, &fit)?;
        let one = Appraised { fit, appraisal };
        match meta.kind {
            TargetKind::Population => out.population = Some(one),
            _ => {
                out.subjects.insert(meta.id.clone(), one);
            }
        }
    }
    Ok(out)
}

/// What a subject's trial-by-trial fit is reported with besides its optimum.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupAppraisal {
    /// The ids of its trials, in order.
    pub trials: Vec<String>,
    /// Per trial id: comfort of its measured records and of the fitted
    /// model's response to its seat input.
    pub comfort: BTreeMap<String, FitComfort>,
    /// Residual samples over their effective number (≥ 1): residuals
    /// correlated in time carry fewer independent samples than their count.
    pub inflation: f64,
}

/// Every group fit of a trial plan, the subjects' appraised: all a
/// [`super::trial_report::TrialFitReport`] is assembled from.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialsAppraisal {
    /// The model (its units and citation).
    pub model: Model,
    /// Dataset name.
    pub dataset: String,
    /// How the trials were preprocessed.
    pub preprocessing: ModeChoice,
    /// The fits: subjects first, then trials ([`super::trials::groups`]'s order).
    pub fits: Vec<GroupFit>,
    /// Per subject fit (the fits that are no single trial's), in order.
    pub subjects: Vec<GroupAppraisal>,
}

/// One trial of a subject's fit, simulated with its optimum.
struct TrialAppraisal {
    /// The trial's id.
    id: String,
    /// Comfort of its measured records and of the fitted model's response.
    comfort: FitComfort,
    /// Per scored channel the model has (objective order): the residual's
    /// samples and their effective number.
    samples: Vec<(f64, f64)>,
}

/// Appraises trial `t` of `view` with the free parameters of `plan` at
/// `best`.
fn appraise_trial(
    plan: &TrialPlan,
    view: &TargetView,
    best: &[f64],
    t: usize,
) -> Result<TrialAppraisal, FitError> {
    let mut m = plan.model.build(view, t)?;
    for (name, v) in plan.free.iter().zip(best) {
        m.set_param(name, *v)?;
    }
    let response = simulate_with(&m, &m.values(), view.index.fs_hz, view.input(t)?)?;
    let mut samples = Vec::new();
    for ch in &plan.objective.channels() {
        let measured = view.output(t, view.require_channel(ch)?)?;
        let Some(sim) = response.site(ch) else {
            continue;
        };
        let e = residual(plan.objective.criterion, measured, sim);
        samples.push((e.len() as f64, effective_samples(&e)));
    }
    Ok(TrialAppraisal {
        id: view.meta(t)?.id.clone(),
        comfort: comfort::of_target(view, t, &response)?,
        samples,
    })
}

/// Appraises a subject's fit `f`: each trial simulated with the optimum,
/// the trials in parallel (their sums then taken in trial order, so the
/// same bits as one after the other).
fn appraise_group(
    plan: &TrialPlan,
    view: &TargetView,
    f: &GroupFit,
) -> Result<GroupAppraisal, FitError> {
    let each: Vec<Result<TrialAppraisal, FitError>> = f
        .group
        .targets
        .par_iter()
        .map(|&t| appraise_trial(plan, view, &f.fit.best, t))
        .collect();
    let (mut samples, mut effective) = (0.0, 0.0);
    let mut trials = Vec::new();
    let mut trial_comfort = BTreeMap::new();
    for a in each {
        let a = a?;
        for (n, e) in a.samples {
            samples += n;
            effective += e;
        }
        trial_comfort.insert(a.id.clone(), a.comfort);
        trials.push(a.id);
    }
    let inflation = if effective > 0.0 {
        (samples / effective).max(1.0)
    } else {
        1.0
    };
    Ok(GroupAppraisal {
        trials,
        comfort: trial_comfort,
        inflation,
    })
}

/// Appraises the fits of a trial plan (subjects first, then with
/// `--per-trial` the trials).
pub fn appraise_trials(
    plan: &TrialPlan,
    view: &TargetView,
    fits: Vec<GroupFit>,
) -> Result<TrialsAppraisal, FitError> {
    let subjects = fits
        .iter()
        .filter(|f| !f.is_trial())
        .map(|f| appraise_group(plan, view, f))
        .collect::<Result<_, _>>()?;
    Ok(TrialsAppraisal {
        model: plan.model.build(view, plan.groups[0].targets[0])?,
        dataset: view.index.dataset.clone(),
        preprocessing: view.index.preprocessing.clone(),
        fits,
        subjects,
    })
}
