//! The settings of a diagnosis, shared by both pipelines.

use crate::fit::FitOptions;
use crate::model::effects::Effect;
use std::collections::BTreeMap;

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
