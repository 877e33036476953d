//! The report of a trial-by-trial fit (continuous records): each
//! subject's parameters from all its trials, their local uncertainty and
//! correlations, with `--per-trial` the spread of one fit per trial, which
//! decides what the data determine, and seed 002's assessment table.

use super::appraisal::{GroupAppraisal, TrialsAppraisal};
use super::assessment::{self, Assessment};
use super::comfort::FitComfort;
use super::identifiability::STRONG_CORRELATION;
use super::objective::Objective;
use super::trials::{GroupFit, MultiStartOptions, TrialPlan};
use super::FitError;
use crate::model::Model;
use crate::preprocess::ModeChoice;
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Identifies the JSON layout.
pub const SCHEMA: &str = "biodyn-trial-fit-report/1";

/// A parameter whose relative uncertainty is below this is determined by
/// the data ("honest uncertainty below 5 %").
pub const DETERMINED: f64 = 0.05;

/// Starts whose cost is within this share of the best one's reached an
/// equally good fit (their NRMSD within about half of it): where they
/// disagree, the data do not decide between them.
pub const EQUALLY_GOOD: f64 = 0.01;

/// The largest relative deviation `|ln(v / best)|` of free parameter `i`
/// over the starts of `fit` that reached an equally good cost
/// ([`EQUALLY_GOOD`]): a long valley or a second optimum shows here even
/// where each optimum's local SE is small.
pub fn start_spread(fit: &GroupFit, i: usize) -> f64 {
    fit.start_costs
        .iter()
        .zip(&fit.start_points)
        .filter(|(c, _)| **c <= fit.fit.cost * (1.0 + EQUALLY_GOOD))
        .map(|(_, p)| (p[i] / fit.fit.best[i]).ln().abs())
        .fold(0.0, f64::max)
}

/// The search that was run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Search {
    /// `levenberg-marquardt multi-start`.
    pub method: String,
    /// Its settings.
    pub options: MultiStartOptions,
}

/// One parameter of one subject.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamFit {
    /// Fitted to all the subject's trials.
    pub value: f64,
    /// Unit.
    pub unit: String,
    /// Search bounds (of the last search: widened where the optimum ended
    /// at a bound of an earlier one).
    pub bounds: [f64; 2],
    /// The bound the optimum ends at (`lower`, `upper` or `null`): the data
    /// would move it further, so it is never determined.
    pub at_bound: Option<super::Bound>,
    /// Refits within widened bounds of the subject's fit.
    pub widenings: usize,
    /// Relative standard error from the Gauss–Newton covariance at the
    /// optimum, scaled by the residuals' samples over their effective
    /// number (their autocorrelation,
    /// [`super::identifiability::effective_samples`]).
    pub local_rel_se: f64,
    /// Mean of the per-trial fits (with `--per-trial`).
    pub per_trial_mean: Option<f64>,
    /// Their sample SD over runs and roads.
    pub per_trial_sd: Option<f64>,
    /// [`start_spread`]: how far the equally good starts ended apart.
    pub start_spread: f64,
    /// The honest relative uncertainty: the larger of the start spread and
    /// the per-trial SD / mean when per-trial fits were made, else the
    /// local relative SE.
    pub rel_uncertainty: f64,
    /// `rel_uncertainty` below [`DETERMINED`], not at a bound, and not
    /// strongly correlated with another parameter ([`STRONG_CORRELATION`]).
    pub determined: bool,
    /// The parameter it is most correlated with and that correlation.
    pub most_correlated: Option<(String, f64)>,
}

/// One subject's fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubjectFit {
    /// Trials fitted together.
    pub trials: Vec<String>,
    /// Per free parameter.
    pub parameters: BTreeMap<String, ParamFit>,
    /// Correlations of the log-parameters (per-trial fits when made, else
    /// the local covariance), row by row in `free` order.
    pub correlations: BTreeMap<String, BTreeMap<String, f64>>,
    /// The cost at the optimum (see `biodyn::fit::lm`).
    pub cost: f64,
    /// Which start won (0: the published values).
    pub best_start: usize,
    /// Cost reached from each start.
    pub start_costs: Vec<f64>,
    /// Per trial id: ISO 2631-1 comfort of its measured records and of the
    /// fitted model's response to its seat input.
    pub comfort: BTreeMap<String, FitComfort>,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialFitReport {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// Model name.
    pub model: String,
    /// Where the model comes from.
    pub citation: String,
    /// Dataset name.
    pub dataset: String,
    /// How the trials were preprocessed.
    pub preprocessing: ModeChoice,
    /// The objective (criterion, channel weights).
    pub objective: Objective,
    /// The search.
    pub search: Search,
    /// Per subject.
    pub subjects: BTreeMap<String, SubjectFit>,
    /// Per trial (with `--per-trial`): the fitted parameters.
    pub per_trial: BTreeMap<String, BTreeMap<String, f64>>,
    /// Seed 002's assessment with the published parameters and the fitted
    /// ones (each trial scored with its subject's fit).
    pub assessment: Vec<Assessment>,
    /// Trial simulations over the whole fit.
    pub evaluations: u64,
    /// How the data were joined to the model (sites, masses, placement) and
    /// what looks wrong: `data_model` and `warnings`.
    #[serde(flatten)]
    pub contract: crate::contract::Contract,
}

fn correlation(cov: &DMatrix<f64>) -> DMatrix<f64> {
    let n = cov.nrows();
    DMatrix::from_fn(n, n, |i, j| {
        cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt().max(f64::MIN_POSITIVE)
    })
}

/// The fitted parameters of every single-trial fit, by trial id.
fn per_trial(
    plan: &TrialPlan,
    trial_fits: &[&GroupFit],
) -> BTreeMap<String, BTreeMap<String, f64>> {
    trial_fits
        .iter()
        .map(|f| {
            let values = plan.free.iter().cloned().zip(f.fit.best.iter().copied());
            (f.group.id.clone(), values.collect())
        })
        .collect()
}

/// Local covariance of a subject's log-parameters: s² (JᵀJ)⁻¹ · n / n_eff
/// (`inflation`), NaN where JᵀJ is singular.
fn local_covariance(f: &GroupFit, n: usize, inflation: f64) -> DMatrix<f64> {
    let jtj = DMatrix::from_row_slice(n, n, &f.fit.jtj);
    let dof = (f.fit.residuals as f64 - n as f64).max(1.0);
    jtj.try_inverse()
        .map(|inv| inv * (f.fit.cost / dof * inflation))
        .unwrap_or_else(|| DMatrix::from_element(n, n, f64::NAN))
}

/// Sample covariance of the log-parameters of a subject's per-trial fits
/// `mine` (at least two).
fn spread_covariance(mine: &[&GroupFit], n: usize) -> Option<DMatrix<f64>> {
    (mine.len() > 1).then(|| {
        let logs: Vec<Vec<f64>> = mine
            .iter()
            .map(|t| t.fit.best.iter().map(|v| v.ln()).collect())
            .collect();
        let m = mine.len() as f64;
        let means: Vec<f64> = (0..n)
            .map(|i| logs.iter().map(|l| l[i]).sum::<f64>() / m)
            .collect();
        DMatrix::from_fn(n, n, |i, j| {
            logs.iter()
                .map(|l| (l[i] - means[i]) * (l[j] - means[j]))
                .sum::<f64>()
                / (m - 1.0)
        })
    })
}

/// What one parameter's verdict is made of: its subject fit, the
/// subject's per-trial fits, the local covariance and the correlations.
struct ParamEvidence<'a> {
    f: &'a GroupFit,
    mine: &'a [&'a GroupFit],
    local: &'a DMatrix<f64>,
    corr: &'a DMatrix<f64>,
}

/// Parameter `i` (`unit`) of a subject's fit.
fn param_fit(plan: &TrialPlan, e: &ParamEvidence, i: usize, unit: String) -> ParamFit {
    let (f, n) = (e.f, plan.free.len());
    let vals: Vec<f64> = e.mine.iter().map(|t| t.fit.best[i]).collect();
    let (pm, psd) = if vals.len() > 1 {
        let (a, b) = crate::metrics::mean_sd(&vals);
        (Some(a), Some(b))
    } else {
        (None, None)
    };
    let local_rel_se = e.local[(i, i)].sqrt();
    let spread = start_spread(f, i);
    let rel_uncertainty = match (pm, psd) {
        (Some(m), Some(s)) => s / m,
        _ => local_rel_se,
    }
    .max(spread);
    let corr = e.corr;
    let most_correlated = (0..n)
        .filter(|&j| j != i)
        .max_by(|&a, &b| corr[(i, a)].abs().total_cmp(&corr[(i, b)].abs()))
        .map(|j| (plan.free[j].clone(), corr[(i, j)]));
    ParamFit {
        value: f.fit.best[i],
        unit,
        bounds: f.bounds[i],
        at_bound: f.at_bound[i],
        widenings: f.widenings,
        local_rel_se,
        per_trial_mean: pm,
        per_trial_sd: psd,
        start_spread: spread,
        rel_uncertainty,
        determined: rel_uncertainty < DETERMINED
            && f.at_bound[i].is_none()
            && most_correlated
                .as_ref()
                .is_none_or(|(_, r)| r.abs() <= STRONG_CORRELATION),
        most_correlated,
    }
}

/// A subject's fit `f` with its appraisal `a`, among the single-trial fits
/// `trial_fits`; `model` gives the units.
fn subject_fit(
    plan: &TrialPlan,
    model: &Model,
    f: &GroupFit,
    a: &GroupAppraisal,
    trial_fits: &[&GroupFit],
) -> Result<SubjectFit, FitError> {
    let n = plan.free.len();
    let local = local_covariance(f, n, a.inflation);
    let mine: Vec<&GroupFit> = trial_fits
        .iter()
        .copied()
        .filter(|t| f.group.targets.contains(&t.group.targets[0]))
        .collect();
    let spread = spread_covariance(&mine, n);
    let corr = correlation(spread.as_ref().unwrap_or(&local));
    let evidence = ParamEvidence {
        f,
        mine: &mine,
        local: &local,
        corr: &corr,
    };
    let mut parameters = BTreeMap::new();
    for (i, name) in plan.free.iter().enumerate() {
        let unit = model.params[model.param_index(name)?].unit.clone();
        parameters.insert(name.clone(), param_fit(plan, &evidence, i, unit));
    }
    let row = |i: usize| -> BTreeMap<String, f64> {
        let cells = plan.free.iter().enumerate();
        cells.map(|(j, b)| (b.clone(), corr[(i, j)])).collect()
    };
    let correlations = plan
        .free
        .iter()
        .enumerate()
        .map(|(i, a)| (a.clone(), row(i)))
        .collect();
    Ok(SubjectFit {
        trials: a.trials.clone(),
        parameters,
        correlations,
        cost: f.fit.cost,
        best_start: f.start,
        start_costs: f.start_costs.clone(),
        comfort: a.comfort.clone(),
    })
}

/// Assembles the report of `plan`'s appraised fits ([`super::appraisal`])
/// with the published-parameter assessment `published` and the trials'
/// roads.
pub fn assemble(
    plan: &TrialPlan,
    fitted: &TrialsAppraisal,
    published: Assessment,
    roads: &BTreeMap<String, String>,
) -> Result<TrialFitReport, FitError> {
    let trial_fits: Vec<&GroupFit> = fitted.fits.iter().filter(|f| f.is_trial()).collect();
    let subject_fits = fitted.fits.iter().filter(|f| !f.is_trial());
    let channels = plan.objective.channels();
    let mut subjects = BTreeMap::new();
    let mut fitted_ids = Vec::new();
    let mut fitted_scores = Vec::new();
    for (f, a) in subject_fits.zip(&fitted.subjects) {
        let subject = subject_fit(plan, &fitted.model, f, a, &trial_fits)?;
        fitted_ids.extend(a.trials.iter().cloned());
        fitted_scores.extend(f.fit.scores.iter().cloned());
        subjects.insert(f.group.id.clone(), subject);
    }
    let name = &plan.model.name;
    let fitted_scores = Assessment::new(
        name,
        "fitted",
        &fitted_ids,
        &channels,
        &fitted_scores,
        roads,
    );
    Ok(TrialFitReport {
        schema: SCHEMA,
        model: plan.model.name.clone(),
        citation: fitted.model.citation.clone(),
        dataset: fitted.dataset.clone(),
        preprocessing: fitted.preprocessing.clone(),
        objective: plan.objective.clone(),
        search: Search {
            method: "levenberg-marquardt multi-start".into(),
            options: plan.options.clone(),
        },
        subjects,
        per_trial: per_trial(plan, &trial_fits),
        assessment: vec![published, fitted_scores],
        evaluations: fitted.fits.iter().map(|f| f.evaluations).sum(),
        contract: crate::contract::Contract::default(),
    })
}

impl TrialFitReport {
    /// The report as a readable table.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "model {} on dataset {} ({} subjects), trial by trial",
            self.model,
            self.dataset,
            self.subjects.len()
        );
        let _ = writeln!(s, "  {}", self.citation);
        let _ = writeln!(
            s,
            "  preprocessing: {} ({})",
            self.preprocessing.mode, self.preprocessing.reason
        );
        s.push_str(&self.contract.to_table());
        for (id, sub) in &self.subjects {
            let _ = writeln!(
                s,
                "\nsubject {id} ({} trials), cost {:.6e}, best start {}",
                sub.trials.len(),
                sub.cost,
                sub.best_start
            );
            let _ = writeln!(
                s,
                "{:<8} {:>14} {:>10} {:>14} {:>10}  {:<22} unit",
                "param", "fitted", "unc. %", "per-trial SD", "local SE %", "most correlated"
            );
            for (name, p) in &sub.parameters {
                let corr = p
                    .most_correlated
                    .as_ref()
                    .map_or_else(String::new, |(o, r)| format!("{o} {r:+.2}"));
                let _ = writeln!(
                    s,
                    "{:<8} {:>14.2} {:>10.2} {:>14} {:>10.2}  {:<22} {}{}",
                    name,
                    p.value,
                    100.0 * p.rel_uncertainty,
                    p.per_trial_sd
                        .map_or_else(|| "-".into(), |v| format!("{v:.2}")),
                    100.0 * p.local_rel_se,
                    corr,
                    p.unit,
                    match (p.at_bound, p.determined) {
                        (Some(b), _) => format!(
                            "  (at its {} bound {:.2}: not determined)",
                            b.name(),
                            p.bounds[usize::from(b == super::Bound::Upper)]
                        ),
                        (None, true) => String::new(),
                        (None, false) => match &p.most_correlated {
                            Some((o, r)) if r.abs() > STRONG_CORRELATION => {
                                format!("  (strongly correlated with {o}: their combination, not each, is determined)")
                            }
                            _ => "  (weakly identified)".into(),
                        },
                    }
                );
            }
            write_comfort(&mut s, &sub.comfort);
        }
        s.push_str(&assessment::table(&self.assessment));
        let _ = writeln!(s, "\ntrial simulations: {}", self.evaluations);
        s
    }
}

/// One line per channel: the trials' mean ISO 2631-1 `a_w`, measured and
/// predicted by the fitted model.
fn write_comfort(s: &mut String, trials: &BTreeMap<String, FitComfort>) {
    let skipped: Vec<&String> = trials
        .values()
        .filter_map(|c| c.not_assessed.as_ref())
        .collect();
    if let Some(why) = skipped.first() {
        let _ = writeln!(
            s,
            "comfort (ISO 2631-1): {} trial(s) not assessed: {why}",
            skipped.len()
        );
    }
    let mut per_channel: BTreeMap<&str, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for c in trials.values() {
        for (name, ch) in &c.channels {
            let e = per_channel.entry(name).or_default();
            e.0.push(ch.measured.metrics.a_w);
            e.1.extend(ch.predicted.as_ref().map(|p| p.metrics.a_w));
        }
    }
    for (name, (measured, predicted)) in per_channel {
        let mean = |v: &[f64]| crate::metrics::mean_sd(v).0;
        let pred = if predicted.is_empty() {
            String::new()
        } else {
            format!(", predicted {:.4}", mean(&predicted))
        };
        let _ = writeln!(
            s,
            "comfort {name}: a_w (ISO 2631-1, mean of {} trials) measured {:.4} m/s²{pred}",
            measured.len(),
            mean(&measured)
        );
    }
}
