//! The report of `coordinator assess` (`biodyn-assessment/1`): seed 002's
//! assessment of several models on one dataset, with the published
//! parameters and then the fitted ones, side by side.

use super::assessment::{self, Assessment};
use super::trial_report::TrialFitReport;
use crate::preprocess::ModeChoice;
use serde::Serialize;
use std::collections::BTreeMap;

/// The schema name of [`AssessReport`].
pub const SCHEMA: &str = "biodyn-assessment/1";

/// The assessment report.
#[derive(Clone, Debug, Serialize)]
pub struct AssessReport {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// Dataset name.
    pub dataset: String,
    /// How the trials were preprocessed.
    pub preprocessing: ModeChoice,
    /// Bias removal of the continuous records: `mean` or `highpass:F` (Hz).
    pub bias: String,
    /// Published, then (unless `--no-fit`) fitted, per model in order.
    pub assessments: Vec<Assessment>,
    /// Fitted parameters per model and subject.
    pub fitted: BTreeMap<String, BTreeMap<String, BTreeMap<String, f64>>>,
    /// Per model: how the data were joined to it (sites, masses,
    /// placement) and what looks wrong.
    pub contracts: BTreeMap<String, crate::contract::Contract>,
}

impl AssessReport {
    /// Adds the fitted model of `report`: its subjects' parameters and its
    /// assessment with them (the published one is already here).
    pub fn add_fit(&mut self, report: TrialFitReport) {
        self.fitted.insert(
            report.model.clone(),
            report
                .subjects
                .iter()
                .map(|(id, s)| {
                    let values = s.parameters.iter().map(|(k, v)| (k.clone(), v.value));
                    (id.clone(), values.collect())
                })
                .collect(),
        );
        self.assessments
            .extend(report.assessment.into_iter().skip(1));
    }

    /// The table `coordinator assess` prints.
    pub fn to_table(&self) -> String {
        let contracts: String = self
            .contracts
            .iter()
            .map(|(model, c)| format!("{model}: {}", c.to_table()))
            .collect();
        format!(
            "seed 002 assessment on {} ({}: {})\n{contracts}{}",
            self.dataset,
            self.preprocessing.mode,
            self.preprocessing.reason,
            assessment::table(&self.assessments)
        )
    }
}
