//! The fit's work items: a block of grid points to score, or a local
//! optimisation (polish) from a start point. Each names the model (library
//! name, effects, fixed overrides), the target, the free parameters and the
//! objective, so a worker needs nothing but the item and the targets; they
//! travel in the envelope of [`crate::work`].

use super::objective::{Objective, PointScore, Scorer};
use super::polish::{polish, Polished};
use super::FitError;
use crate::dataset::Subject;
use crate::model::effects::{augment, Effect};
use crate::model::{library, Model};
use crate::targets::TargetView;
use crate::work::Item;
use serde::{Deserialize, Serialize};

/// Which model to build, for any target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// A name of [`library::NAMES`].
    pub name: String,
    /// Effects added on top, in order.
    #[serde(default)]
    pub effects: Vec<Effect>,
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

    /// Builds the model for target `target`: its masses scaled to the
    /// target's body mass and the manifest's segment masses
    /// ([`library::by_name`]).
    pub fn build(&self, view: &TargetView, target: usize) -> Result<Model, FitError> {
        let meta = view.meta(target)?;
        let subject = Subject {
            id: meta.id.clone(),
            mass_kg: meta.mass_kg,
            height_cm: None,
            age_years: None,
            segments_kg: Some(meta.given_segments_kg.clone()),
        };
        let mut model = library::by_name(&self.name, Some(&subject))?;
        for &effect in &self.effects {
            model = augment(&model, effect)?;
        }
        for (name, v) in &self.set {
            model.set_param(name, *v)?;
        }
        Ok(model)
    }
}

/// The objective at every point of a block (a grid ranks its points by
/// the objective alone, so the per-channel scores stay in the worker).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridJob {
    /// The model.
    pub model: ModelSpec,
    /// Target index in the published store.
    pub target: usize,
    /// Names of the parameters the points give, in order (at least one).
    pub free: Vec<String>,
    /// The points, one after another: `free.len()` values each, in the
    /// order of `free` (flat, so that a block is one allocation and one
    /// sequence on the wire).
    pub points: Vec<f64>,
    /// What is scored.
    pub objective: Objective,
}

impl GridJob {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len() / self.free.len().max(1)
    }

    /// Whether the block has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` (values of `free`).
    pub fn point(&self, i: usize) -> &[f64] {
        let d = self.free.len();
        &self.points[i * d..(i + 1) * d]
    }
}

/// Every score (objective, PCC and RMSD per channel) at one point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoreJob {
    /// The model.
    pub model: ModelSpec,
    /// Target index in the published store.
    pub target: usize,
    /// Names of the parameters the point gives, in order.
    pub free: Vec<String>,
    /// The point (values of `free`).
    pub point: Vec<f64>,
    /// What is scored.
    pub objective: Objective,
}

/// Maximise the objective from a start point with Nelder–Mead in
/// log-parameter space, inside bounds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolishJob {
    /// The model.
    pub model: ModelSpec,
    /// Target index.
    pub target: usize,
    /// Names of the free parameters.
    pub free: Vec<String>,
    /// Start point.
    pub start: Vec<f64>,
    /// Lower bounds (> 0).
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
    /// Iteration limit.
    pub max_iters: u64,
    /// What is scored.
    pub objective: Objective,
}

fn finite(s: &PointScore) -> bool {
    s.objective.is_finite() && s.pcc.iter().chain(&s.rmsd).all(|v| v.is_finite())
}

impl Item for GridJob {
    const KIND: &'static str = "Grid";
    /// Objectives in the order of the points.
    type Output = Vec<f64>;
    type Error = FitError;

    fn evaluate(&self, view: &TargetView) -> Result<Vec<f64>, FitError> {
        let m = self.model.build(view, self.target)?;
        let scorer = Scorer::new(&m, view, self.target, &self.free, &self.objective)?;
        scorer.objectives(&self.points)
    }

    fn check(&self, objectives: &Vec<f64>) -> Result<(), String> {
        if objectives.len() != self.len() {
            return Err(format!(
                "grid result has {} scores for {} points",
                objectives.len(),
                self.len()
            ));
        }
        match objectives.iter().position(|s| !s.is_finite()) {
            Some(i) => Err(format!("grid score {i} is not finite")),
            None => Ok(()),
        }
    }
}

impl Item for ScoreJob {
    const KIND: &'static str = "Score";
    type Output = PointScore;
    type Error = FitError;

    fn evaluate(&self, view: &TargetView) -> Result<PointScore, FitError> {
        let m = self.model.build(view, self.target)?;
        let scorer = Scorer::new(&m, view, self.target, &self.free, &self.objective)?;
        scorer.score(&self.point)
    }

    fn check(&self, score: &PointScore) -> Result<(), String> {
        if finite(score) {
            Ok(())
        } else {
            Err("score is not finite".into())
        }
    }
}

impl Item for PolishJob {
    const KIND: &'static str = "Polish";
    type Output = Polished;
    type Error = FitError;

    fn evaluate(&self, view: &TargetView) -> Result<Polished, FitError> {
        let m = self.model.build(view, self.target)?;
        let scorer = Scorer::new(&m, view, self.target, &self.free, &self.objective)?;
        polish(
            &scorer,
            &self.start,
            &self.lower,
            &self.upper,
            self.max_iters,
        )
    }

    fn check(&self, p: &Polished) -> Result<(), String> {
        if p.best.len() != self.free.len()
            || !p.best.iter().all(|v| v.is_finite())
            || !finite(&p.score)
        {
            Err("polish result is malformed or not finite".into())
        } else {
            Ok(())
        }
    }
}
