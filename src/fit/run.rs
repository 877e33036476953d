//! The one entry of a fit: a checked plan ([`super::request`]) run on a
//! source of targets with a batch backend, its fits appraised
//! ([`super::appraisal`]), ready for a report. [`Averages`] fits averages
//! (grid and polish); [`Trials`] fits continuous records trial by trial
//! (multi-start Levenberg–Marquardt).

use super::appraisal::{appraise_averages, appraise_trials, AveragesAppraisal, TrialsAppraisal};
use super::search::{fit_population, FitPlan, Progress, TargetFit};
use super::trials::{fit_groups, fit_per_trial, GroupFit, TrialPlan};
use super::FitError;
use crate::targets::TargetView;
use crate::work::Backend;

/// A plan that [`run`] can run: a fit on a backend, then an appraisal
/// that needs the targets only (so a caller can release its workers
/// between the two).
pub trait Plan {
    /// The fits, before the appraisal.
    type Fits;
    /// What the run gives: the fits, appraised.
    type Fitted;

    /// Fits on `source` with `backend`, reporting each stage to `progress`.
    fn fit(
        &self,
        source: &TargetView,
        backend: &mut dyn Backend,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Self::Fits, FitError>;

    /// Appraises `fits` on the targets of `source`.
    fn appraise(&self, source: &TargetView, fits: Self::Fits) -> Result<Self::Fitted, FitError>;
}

/// Runs `plan` on the targets of `source` with `backend` and appraises the
/// fits.
pub fn run<P: Plan>(
    plan: &P,
    source: &TargetView,
    backend: &mut dyn Backend,
    progress: &mut dyn FnMut(&Progress),
) -> Result<P::Fitted, FitError> {
    let fits = plan.fit(source, backend, progress)?;
    plan.appraise(source, fits)
}

/// A fit of averages: the population's and the subjects' targets of
/// `plan`, the subjects polished once more from `population` when given
/// (a shard fitted after the one holding the population), else from the
/// population's own optimum.
#[derive(Clone, Copy, Debug)]
pub struct Averages<'a> {
    /// The plan.
    pub plan: &'a FitPlan,
    /// The population's optimum from an earlier shard.
    pub population: Option<&'a [f64]>,
}

impl Plan for Averages<'_> {
    type Fits = Vec<TargetFit>;
    type Fitted = AveragesAppraisal;

    fn fit(
        &self,
        source: &TargetView,
        backend: &mut dyn Backend,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Vec<TargetFit>, FitError> {
        fit_population(self.plan, source, self.population, backend, progress)
    }

    fn appraise(
        &self,
        source: &TargetView,
        fits: Vec<TargetFit>,
    ) -> Result<AveragesAppraisal, FitError> {
        appraise_averages(self.plan, source, fits)
    }
}

/// A trial-by-trial fit: each subject's trials together, then with
/// `per_trial` every trial alone from its subject's optimum.
#[derive(Clone, Copy, Debug)]
pub struct Trials<'a> {
    /// The plan.
    pub plan: &'a TrialPlan,
    /// Whether every trial is fitted alone too.
    pub per_trial: bool,
}

impl Plan for Trials<'_> {
    type Fits = Vec<GroupFit>;
    type Fitted = TrialsAppraisal;

    fn fit(
        &self,
        source: &TargetView,
        backend: &mut dyn Backend,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Vec<GroupFit>, FitError> {
        let mut fits = fit_groups(self.plan, backend, progress)?;
        if self.per_trial {
            let more = fit_per_trial(self.plan, source, &fits, backend, progress)?;
            fits.extend(more);
        }
        Ok(fits)
    }

    fn appraise(
        &self,
        source: &TargetView,
        fits: Vec<GroupFit>,
    ) -> Result<TrialsAppraisal, FitError> {
        appraise_trials(self.plan, source, fits)
    }
}
