//! ARMAX estimation of seat-to-head transfer functions by the prediction-error method, as
//! MATLAB's `armax` used in seed 003 (Carnevale et al., "Comparison of different seat-to-head
//! transfer functions…", §4: `A(z) y(t) = B(z) u(t − δ) + C(z) e(t)`, orders 8/8/3, δ = 2,
//! tolerance 1e-6, 200 iterations, 62.5 Hz).
//!
//! - [`fit`]: one candidate `(data, orders, options) -> ArmaxFit`, a pure function for workers.
//! - [`search`]: ranking of candidate fits by AIC, BIC or held-out loss.
//! - [`ArmaxJob`]: one candidate as a work item for the workers ([`crate::work`]).
//! - [`study`]: candidate orders, the held-out split and the data checks of an order search.
//! - [`report`]: the order search's report (JSON and table).
//! - [`bode`]: [`BodeData`], the frequency-response type shared with the physical models.
//! - [`checks`]: whether the identified model's noise model holds (`C` invertible, white
//!   residuals independent of the input), as warnings naming the likely cause and the fix.
//!
//! Conventions (MATLAB's): `A = 1 + a1 q^-1 + …`, `B = b1 + b2 q^-1 + …` acting on `u(t − nk)`,
//! `C = 1 + c1 q^-1 + …`. Trials are separate experiments: each loses its first
//! `start` samples (default [`Orders::initial_samples`]) to the regressors, and nothing is
//! stitched across trial boundaries.
//!
//! Criteria, with `N` the number of prediction errors over all trials, `d = na + nb + nc` and
//! `V = (1/N) Σ e²` (MATLAB's `aic`, `aic(…,'BIC')` and `fpe` for one output):
//! `AIC = N ln V + 2d + N (ln 2π + 1)`, `BIC = N ln V + d ln N + N (ln 2π + 1)`,
//! `FPE = V (1 + d/N) / (1 − d/N)`.
//!
//! Robust criterion: MATLAB's `armax` minimises a "robustified quadratic" criterion when its
//! `LimitError` option is nonzero (older releases defaulted to 1.6). Here
//! [`ArmaxOptions::limit_error`] = k > 0 makes the criterion Huber's: residuals beyond
//! `k·σ̂` count linearly, σ̂ = 1.4826 · median |e| of the initial (Hannan–Rissanen) residuals,
//! held fixed during the iterations so the criterion does not move. The default 0 is the plain
//! quadratic criterion (MATLAB's current default). Standard errors always use the quadratic
//! Gauss–Newton Hessian, so they are approximate under the robust criterion.

pub mod bode;
pub mod checks;
mod data;
mod error;
mod estimate;
mod job;
mod model;
pub mod report;
mod resid;
pub mod search;
pub mod study;

pub use bode::{BodeData, BodePeak};
pub use data::ArmaxData;
pub use error::ArmaxError;
pub use estimate::fit;
pub use job::{armax_trials, ArmaxJob, ArmaxJobError};
pub use model::{ArmaxModel, Orders};
pub use resid::{ResidualAnalysis, RESID_MAX_LAG};

use serde::{Deserialize, Serialize};

/// Settings of one ARMAX fit; defaults are seed 003's MATLAB settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmaxOptions {
    /// Stop when a full Gauss–Newton step is expected to lower the criterion by less than this
    /// many percent (MATLAB `SearchOptions.Tolerance`). Default 1e-6 (seed 003).
    pub tolerance_percent: f64,
    /// Maximum Gauss–Newton / Levenberg–Marquardt iterations (MATLAB `MaxIterations`). Default 200.
    pub max_iterations: usize,
    /// Huber threshold in robust standard deviations (MATLAB `LimitError`); 0 = quadratic.
    pub limit_error: f64,
    /// First predicted sample of every trial; `None` = [`Orders::initial_samples`]. An order
    /// search sets it to [`search::common_start`] so every candidate is scored on the same samples.
    pub start: Option<usize>,
}

impl Default for ArmaxOptions {
    fn default() -> Self {
        Self {
            tolerance_percent: 1e-6,
            max_iterations: 200,
            limit_error: 0.0,
            start: None,
        }
    }
}

impl ArmaxOptions {
    /// Checks the ranges of the settings.
    pub fn check(&self) -> Result<(), ArmaxError> {
        if !(self.tolerance_percent.is_finite() && self.tolerance_percent >= 0.0) {
            return Err(ArmaxError::InvalidOption {
                name: "tolerance_percent",
                value: self.tolerance_percent.to_string(),
                expected: "a finite number >= 0",
            });
        }
        if !(self.limit_error.is_finite() && self.limit_error >= 0.0) {
            return Err(ArmaxError::InvalidOption {
                name: "limit_error",
                value: self.limit_error.to_string(),
                expected: "a finite number >= 0 (0 = quadratic criterion)",
            });
        }
        Ok(())
    }

    /// The first predicted sample for `orders`; errors if `start` is set below what they need.
    pub fn start_for(&self, orders: Orders) -> Result<usize, ArmaxError> {
        let needed = orders.initial_samples();
        match self.start {
            Some(s) if s < needed => Err(ArmaxError::InvalidOption {
                name: "start",
                value: s.to_string(),
                expected: "at least max(na, nb + nk - 1, nc) of the orders",
            }),
            Some(s) => Ok(s),
            None => Ok(needed),
        }
    }
}

/// Why the iterations stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Termination {
    /// The expected improvement fell below `tolerance_percent`.
    Converged,
    /// `max_iterations` steps were taken.
    MaxIterations,
    /// No damped step lowered the criterion (a minimum to floating-point precision).
    NoImprovement,
}

/// An estimated ARMAX model with its statistics (MATLAB's `idpoly` plus `Report`, `resid`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmaxFit {
    /// Orders of the model.
    pub orders: Orders,
    /// Estimated polynomials.
    pub model: ArmaxModel,
    /// `[a1…a_na, b1…b_nb, c1…c_nc]`.
    pub parameters: Vec<f64>,
    /// Standard errors of `parameters`: square roots of the diagonal of `covariance`.
    pub std_errors: Vec<f64>,
    /// Parameter covariance `λ̂ (ψᵀψ)⁻¹` (Gauss–Newton Hessian approximation), row by row.
    pub covariance: Vec<Vec<f64>>,
    /// Innovation variance `λ̂ = Σ e² / (N − d)`.
    pub noise_variance: f64,
    /// Quadratic loss `V = Σ e² / N` (MATLAB `LossFcn` for the quadratic criterion).
    pub loss: f64,
    /// Number of prediction errors `N` over all trials.
    pub n_samples: usize,
    /// First predicted sample in every trial.
    pub start: usize,
    /// One-step-ahead prediction fit per trial, percent (MATLAB `compare(…, 1)`), on `t >= start`.
    pub fit_percent_prediction: Vec<f64>,
    /// Simulation fit per trial, percent (MATLAB `compare`), `B/A u` from zero initial state,
    /// scored on `t >= start`. A fit that is not finite (the simulation of an unstable `B/A`
    /// diverged) is a legitimate answer: it is written as `null` and read back as NaN.
    #[serde(with = "nan_as_null")]
    pub fit_percent_simulation: Vec<f64>,
    /// Akaike information criterion (module docs).
    pub aic: f64,
    /// Bayesian information criterion (module docs).
    pub bic: f64,
    /// Akaike's final prediction error (module docs).
    pub fpe: f64,
    /// Residual whiteness and input independence over lags −25…25.
    pub residuals: ResidualAnalysis,
    /// Iterations taken.
    pub iterations: usize,
    /// Why the iterations stopped.
    pub termination: Termination,
    /// `Σ e² / N` of one-step prediction errors on held-out trials, once [`ArmaxFit::with_held_out`] ran.
    pub held_out_loss: Option<f64>,
}

impl ArmaxFit {
    /// Scores the model on validation trials (same `start` as the fit) and records the loss
    /// for [`search::Criterion::HeldOut`].
    ///
    /// Errors on no trials or a trial not longer than `start`.
    pub fn with_held_out(mut self, data: &[ArmaxData]) -> Result<Self, ArmaxError> {
        if data.is_empty() {
            return Err(ArmaxError::NoData);
        }
        let mut sse = 0.0;
        let mut n = 0;
        for (trial, x) in data.iter().enumerate() {
            if x.len() <= self.start {
                return Err(ArmaxError::TrialTooShort {
                    trial,
                    len: x.len(),
                    needed: self.start + 1,
                    orders: self.orders.to_string(),
                });
            }
            sse += self.model.residuals(x, self.start)[self.start..]
                .iter()
                .map(|e| e * e)
                .sum::<f64>();
            n += x.len() - self.start;
        }
        self.held_out_loss = Some(sse / n as f64);
        Ok(self)
    }
}

/// JSON has no infinities or NaN (serde_json writes `null` and cannot read
/// it back into an `f64`): non-finite values travel as `null`, arrive as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter()
            .map(|x| x.is_finite().then_some(*x))
            .collect::<Vec<Option<f64>>>()
            .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v: Vec<Option<f64>> = Deserialize::deserialize(d)?;
        Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}
