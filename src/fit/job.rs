//! Work items of the identification service: self-describing jobs that a
//! worker evaluates against the published targets, and their results.
//!
//! A job names the model (library name, effects, fixed overrides), the
//! target, the free parameters and either a block of parameter points
//! (grid search) or a local optimisation (polish). It travels as JSON
//! (serde_json with exact float round trip), so a worker needs nothing
//! but the job and the targets.

use super::objective::{Objective, Scorer};
use super::{FitError, TargetView};
use crate::dataset::Subject;
use crate::model::effects::{augment, Effect};
use crate::model::{library, Model};
use serde::{Deserialize, Serialize};

/// Which model to build, for any target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// A name of [`library::NAMES`].
    pub name: String,
    /// Effects added on top, by canonical name, in order.
    #[serde(default)]
    pub effects: Vec<String>,
    /// Parameters set to these values before fitting.
    #[serde(default)]
    pub set: Vec<(String, f64)>,
}

impl ModelSpec {
    /// A library model without effects.
    pub fn named(name: &str) -> Self {
        ModelSpec {
            name: name.to_string(),
            effects: Vec::new(),
            set: Vec::new(),
        }
    }

    /// Builds the model for target `target` (its body and segment masses).
    pub fn build(&self, view: &TargetView, target: usize) -> Result<Model, FitError> {
        let meta = view.meta(target)?;
        let subject = Subject {
            id: meta.id.clone(),
            mass_kg: meta.mass_kg,
            height_cm: None,
            age_years: None,
            segments_kg: Some(meta.segments_kg.clone()),
        };
        let mut model = library::by_name(&self.name, Some(&subject))?;
        for e in &self.effects {
            let effect: Effect = e
                .parse()
                .map_err(|e: crate::model::effects::UnknownEffect| FitError::Job(e.to_string()))?;
            model = augment(&model, effect)?;
        }
        for (name, v) in &self.set {
            model.set_param(name, *v)?;
        }
        Ok(model)
    }
}

/// A work item.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Job {
    /// Score every point of a block.
    Grid {
        /// The model.
        model: ModelSpec,
        /// Target index in the published store.
        target: usize,
        /// Names of the parameters the points give, in order.
        free: Vec<String>,
        /// The points (values of `free`).
        points: Vec<Vec<f64>>,
        /// What is scored.
        objective: Objective,
    },
    /// Maximise the objective from a start point with Nelder–Mead in
    /// log-parameter space, inside bounds.
    Polish {
        /// The model.
        model: ModelSpec,
        /// Target index.
        target: usize,
        /// Names of the free parameters.
        free: Vec<String>,
        /// Start point.
        start: Vec<f64>,
        /// Lower bounds (> 0).
        lower: Vec<f64>,
        /// Upper bounds.
        upper: Vec<f64>,
        /// Iteration limit.
        max_iters: u64,
        /// What is scored.
        objective: Objective,
    },
}

/// The scores of one parameter point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointScore {
    /// The objective (larger is better).
    pub objective: f64,
    /// PCC per scored channel.
    pub pcc: Vec<f64>,
    /// Normalised RMSD per scored channel.
    pub rmsd: Vec<f64>,
}

/// The result of a [`Job`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JobResult {
    /// Scores in the order of the points.
    Grid(Vec<PointScore>),
    /// The polished optimum.
    Polish {
        /// Best point (values of `free`).
        best: Vec<f64>,
        /// Its scores.
        score: PointScore,
        /// Objective evaluations spent.
        evaluations: u64,
        /// Why the optimiser stopped.
        termination: String,
    },
}

impl JobResult {
    /// Number of model evaluations this result cost.
    pub fn evaluations(&self) -> u64 {
        match self {
            JobResult::Grid(s) => s.len() as u64,
            JobResult::Polish { evaluations, .. } => *evaluations,
        }
    }

    /// Checks that every number is finite and that a grid result has one
    /// score per point of `job`: what a coordinator must verify before
    /// folding a worker's answer into a report.
    pub fn validate(&self, job: &Job) -> Result<(), FitError> {
        let finite = |s: &PointScore| {
            s.objective.is_finite() && s.pcc.iter().chain(&s.rmsd).all(|v| v.is_finite())
        };
        match (self, job) {
            (JobResult::Grid(scores), Job::Grid { points, .. }) => {
                if scores.len() != points.len() {
                    return Err(FitError::Job(format!(
                        "grid result has {} scores for {} points",
                        scores.len(),
                        points.len()
                    )));
                }
                match scores.iter().position(|s| !finite(s)) {
                    Some(i) => Err(FitError::Job(format!("grid score {i} is not finite"))),
                    None => Ok(()),
                }
            }
            (JobResult::Polish { best, score, .. }, Job::Polish { free, .. }) => {
                if best.len() != free.len() || !best.iter().all(|v| v.is_finite()) || !finite(score)
                {
                    Err(FitError::Job(
                        "polish result is malformed or not finite".into(),
                    ))
                } else {
                    Ok(())
                }
            }
            _ => Err(FitError::Job("result kind does not match the job".into())),
        }
    }
}

/// Evaluates a job against the targets.
pub fn evaluate(job: &Job, view: &TargetView) -> Result<JobResult, FitError> {
    match job {
        Job::Grid {
            model,
            target,
            free,
            points,
            objective,
        } => {
            let m = model.build(view, *target)?;
            let scorer = Scorer::new(&m, view, *target, free, objective)?;
            Ok(JobResult::Grid(scorer.score_points(points)?))
        }
        Job::Polish {
            model,
            target,
            free,
            start,
            lower,
            upper,
            max_iters,
            objective,
        } => {
            let m = model.build(view, *target)?;
            let scorer = Scorer::new(&m, view, *target, free, objective)?;
            super::polish::polish(&scorer, start, lower, upper, *max_iters)
        }
    }
}

/// Decodes a JSON job, evaluates it and encodes the result: the whole of a
/// worker's science.
pub fn handle(job: &[u8], view: &TargetView) -> Result<Vec<u8>, FitError> {
    let job: Job =
        serde_json::from_slice(job).map_err(|e| FitError::Job(format!("undecodable job: {e}")))?;
    let result = evaluate(&job, view)?;
    serde_json::to_vec(&result).map_err(|e| FitError::Job(e.to_string()))
}
