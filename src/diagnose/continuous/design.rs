//! The held-out split of continuous records, by runs: per subject and road
//! (the manifest's `excitation.iso8608_class_by_trial` or `road_by_trial`,
//! [`crate::fit::assessment::roads`]; one road `all` without them), the
//! road's runs in trial order go 1st, 3rd, … to the *fit* runs and 2nd,
//! 4th, … to the *test* runs: every road is fitted and scored. A subject
//! needs two runs on each of its roads.

use crate::dataset::Dataset;
use crate::diagnose::error::DiagnoseError;
use crate::fit::assessment::roads;
use crate::fit::{TargetKind, TargetStore};
use crate::preprocess::{Mode, ModeChoice, Preprocessed};
use serde::Serialize;

/// One road of a subject: its fit and test runs (target ids).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoadRuns {
    /// Road name (from the manifest), `all` without one.
    pub road: String,
    /// Runs fitted.
    pub fit: Vec<String>,
    /// Runs scored.
    pub test: Vec<String>,
}

/// One subject's held-out split by runs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSplit {
    /// Subject id.
    pub id: String,
    /// Every run's target, trial order.
    pub runs: Vec<usize>,
    /// Road of each run (same order).
    pub road: Vec<String>,
    /// Whether each run is a test run (same order).
    pub test: Vec<bool>,
    /// The split by road, for the report.
    pub roads: Vec<RoadRuns>,
}

impl RunSplit {
    /// The fit runs' targets (`test`: the test runs'), trial order.
    pub fn targets(&self, test: bool) -> Vec<usize> {
        self.runs
            .iter()
            .zip(&self.test)
            .filter(|(_, &t)| t == test)
            .map(|(&r, _)| r)
            .collect()
    }
}

/// Everything the continuous diagnosis needs from the data before any fit.
#[derive(Clone, Debug, PartialEq)]
pub struct ContinuousDesign {
    /// One trial target per run.
    pub store: TargetStore,
    /// Subjects split.
    pub subjects: Vec<RunSplit>,
    /// Subjects left out, with why.
    pub skipped: Vec<String>,
    /// Output channels, store order.
    pub channels: Vec<String>,
    /// How the trials were preprocessed.
    pub preprocessing: ModeChoice,
    /// Bootstrap replicates of the null.
    pub null_splits: usize,
}

/// Builds the run split of a continuous `pre` (the preprocessed `ds`).
/// Errors: a transient `pre`, or no subject with two runs on each road.
pub fn continuous_design(
    ds: &Dataset,
    pre: &Preprocessed,
    null_splits: usize,
) -> Result<ContinuousDesign, DiagnoseError> {
    if pre.header.mode.mode != Mode::Continuous {
        return Err(DiagnoseError::Design(format!(
            "the run split is for continuous records; these are transient ({})",
            pre.header.mode.reason
        )));
    }
    let store = TargetStore::from_preprocessed(ds, pre, true)?;
    let road_of = roads(&ds.manifest);
    let mut subjects = Vec::new();
    let mut skipped = Vec::new();
    for s in &ds.manifest.subjects {
        let runs: Vec<(usize, String)> = store
            .index()
            .targets
            .iter()
            .enumerate()
            .filter(|(_, m)| m.kind == TargetKind::Trial && m.subject.as_ref() == Some(&s.id))
            .map(|(i, m)| (i, m.id.clone()))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let road: Vec<String> = runs
            .iter()
            .map(|(_, id)| road_of.get(id).cloned().unwrap_or_else(|| "all".into()))
            .collect();
        let mut names: Vec<String> = Vec::new();
        for r in &road {
            if !names.contains(r) {
                names.push(r.clone());
            }
        }
        let mut test = vec![false; runs.len()];
        let mut by_road = Vec::new();
        let mut short = Vec::new();
        for name in &names {
            let mine: Vec<usize> = (0..runs.len()).filter(|&i| &road[i] == name).collect();
            if mine.len() < 2 {
                short.push(format!("road `{name}` has {} run", mine.len()));
            }
            for (k, &i) in mine.iter().enumerate() {
                test[i] = k % 2 == 1;
            }
            let ids = |t: bool| -> Vec<String> {
                mine.iter()
                    .filter(|&&i| test[i] == t)
                    .map(|&i| runs[i].1.clone())
                    .collect()
            };
            by_road.push(RoadRuns {
                road: name.clone(),
                fit: ids(false),
                test: ids(true),
            });
        }
        if !short.is_empty() {
            skipped.push(format!("{}: {}", s.id, short.join(", ")));
            continue;
        }
        subjects.push(RunSplit {
            id: s.id.clone(),
            runs: runs.iter().map(|(i, _)| *i).collect(),
            road,
            test,
            roads: by_road,
        });
    }
    if subjects.is_empty() {
        return Err(DiagnoseError::Design(format!(
            "continuous records are held out by runs: every subject needs two runs on each \
             road (one to fit, one to score), and none has ({}); record at least two runs per \
             road, or group the runs into fewer roads (excitation.iso8608_class_by_trial or \
             road_by_trial in the manifest; without either all runs are one road)",
            skipped.join("; ")
        )));
    }
    Ok(ContinuousDesign {
        channels: store.index().channels.clone(),
        store,
        subjects,
        skipped,
        preprocessing: pre.header.mode.clone(),
        null_splits,
    })
}
