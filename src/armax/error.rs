//! Errors of ARMAX estimation: each names the offending trial, sample or option.

/// Why an ARMAX request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmaxError {
    /// `u` and `y` of one trial differ in length.
    #[error("input u has {u_len} samples but output y has {y_len}: a trial needs one y per u")]
    LengthMismatch {
        /// Samples in `u`.
        u_len: usize,
        /// Samples in `y`.
        y_len: usize,
    },
    /// A trial without samples.
    #[error("trial has no samples: expected at least one (u, y) pair")]
    EmptyTrial,
    /// A sample is NaN or infinite.
    #[error("{channel}[{index}] = {value} is not finite: expected finite samples")]
    NonFinite {
        /// `"u"`, `"y"` or `"e"`.
        channel: &'static str,
        /// Sample index inside the trial.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `fit` was given no trials.
    #[error("no trials given: expected at least one ArmaxData")]
    NoData,
    /// `na = nb = nc = 0`.
    #[error("orders {orders} have no parameters: expected na + nb + nc >= 1")]
    NoParameters {
        /// The requested orders, as `[na nb nc nk]`.
        orders: String,
    },
    /// A trial is too short for the orders (the first `needed - 1` samples only feed regressors).
    #[error("trial {trial} has {len} samples but orders {orders} need at least {needed}")]
    TrialTooShort {
        /// Trial index in the slice given to `fit`.
        trial: usize,
        /// Its length.
        len: usize,
        /// Minimum length.
        needed: usize,
        /// The requested orders, as `[na nb nc nk]`.
        orders: String,
    },
    /// Fewer prediction errors than parameters.
    #[error("orders {orders} have {parameters} parameters but the data leave only {samples} prediction errors: expected more errors than parameters")]
    TooManyParameters {
        /// The requested orders, as `[na nb nc nk]`.
        orders: String,
        /// Number of parameters `na + nb + nc`.
        parameters: usize,
        /// Prediction errors over all trials.
        samples: usize,
    },
    /// `nb > 0` but the input is zero in every trial, so B cannot be identified.
    #[error("input u is zero in every trial: B (nb = {nb}) cannot be estimated")]
    InputNotExciting {
        /// Requested `nb`.
        nb: usize,
    },
    /// An option or argument outside its range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Offending value, formatted.
        value: String,
        /// What is accepted.
        expected: &'static str,
    },
    /// `rank` by AIC/BIC over candidates scored on different samples (their criteria do not compare).
    #[error("candidate {index} (orders {orders}) has {n_samples} prediction errors, candidate 0 has {expected}: fit all candidates with ArmaxOptions::start = search::common_start(..)")]
    IncomparableCandidates {
        /// Candidate index.
        index: usize,
        /// Its orders, as `[na nb nc nk]`.
        orders: String,
        /// Its number of prediction errors.
        n_samples: usize,
        /// Candidate 0's number of prediction errors.
        expected: usize,
    },
    /// `rank` by held-out loss but a candidate was never scored on held-out data.
    #[error("candidate {index} (orders {orders}) has no held-out loss: call ArmaxFit::with_held_out first")]
    HeldOutMissing {
        /// Candidate index.
        index: usize,
        /// Its orders, as `[na nb nc nk]`.
        orders: String,
    },
}
