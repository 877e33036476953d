//! Local polish of a grid optimum with argmin's Nelder–Mead, in
//! log-parameter space (stiffness and damping span decades and must stay
//! positive), clamped to the search bounds.

use super::objective::{PointScore, Scorer};
use super::FitError;
use argmin::core::{CostFunction, Error, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use serde::{Deserialize, Serialize};

/// Why a polish stopped.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Termination {
    /// The simplex's spread fell below the tolerance.
    Converged,
    /// The iteration limit was reached.
    MaxIterations,
    /// Another reason of the optimiser (argmin's text).
    Other(String),
}

impl From<Option<&TerminationReason>> for Termination {
    fn from(r: Option<&TerminationReason>) -> Self {
        match r {
            Some(TerminationReason::SolverConverged) => Termination::Converged,
            Some(TerminationReason::MaxItersReached) => Termination::MaxIterations,
            Some(other) => Termination::Other(other.text().to_string()),
            None => Termination::Other("not terminated".into()),
        }
    }
}

/// The optimum a polish found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Polished {
    /// Best point (values of the free parameters).
    pub best: Vec<f64>,
    /// Its scores.
    pub score: PointScore,
    /// Objective evaluations spent.
    pub evaluations: u64,
    /// Why the optimiser stopped.
    pub termination: Termination,
}

struct Problem<'a> {
    scorer: &'a Scorer<'a>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Problem<'_> {
    fn point(&self, logp: &[f64]) -> Vec<f64> {
        logp.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .map(|(l, (lo, hi))| l.exp().clamp(*lo, *hi))
            .collect()
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, logp: &Self::Param) -> Result<f64, Error> {
        let s = self.scorer.score(&self.point(logp))?;
        Ok(-s.objective)
    }
}

/// Maximises the scorer's objective from `start` within [`lower`, `upper`].
pub fn polish(
    scorer: &Scorer,
    start: &[f64],
    lower: &[f64],
    upper: &[f64],
    max_iters: u64,
) -> Result<Polished, FitError> {
    let d = scorer.dims();
    if start.len() != d
        || lower.len() != d
        || upper.len() != d
        || lower.iter().any(|v| v.is_nan() || *v <= 0.0)
    {
        return Err(FitError::Plan(
            "polish: start and bounds must match the free parameters and be > 0".into(),
        ));
    }
    let x0: Vec<f64> = start.iter().map(|v| v.ln()).collect();
    // Initial simplex: the start and one vertex 5 % up along each axis.
    let mut simplex = vec![x0.clone()];
    for i in 0..d {
        let mut v = x0.clone();
        v[i] += 0.05;
        simplex.push(v);
    }
    let problem = Problem {
        scorer,
        lower: lower.to_vec(),
        upper: upper.to_vec(),
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-10)
        .map_err(|e| FitError::Polish(e.to_string()))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.max_iters(max_iters).counting(true))
        .run()
        .map_err(|e| FitError::Polish(e.to_string()))?;
    let state = res.state();
    let best_log = state
        .get_best_param()
        .cloned()
        .ok_or_else(|| FitError::Polish("no point found".into()))?;
    let termination = Termination::from(state.get_termination_reason());
    let evaluations = state
        .get_func_counts()
        .get("cost_count")
        .copied()
        .unwrap_or(0);
    let best = res
        .problem
        .problem
        .as_ref()
        .map(|p| p.point(&best_log))
        .unwrap_or_default();
    let score = scorer.score(&best)?;
    Ok(Polished {
        best,
        score,
        evaluations,
        termination,
    })
}
