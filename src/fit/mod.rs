//! Identification of occupant models: the bump study's fit (seed 000) done
//! right — a grid over the free stiffness/damping parameters refined
//! progressively around the best points, then a Nelder–Mead polish, per
//! subject average and for the population average.
//!
//! The science is transport-agnostic: the [`campaign`] driver plans
//! [`Job`]s and hands them to an [`Executor`] — in-process
//! ([`LocalExecutor`]) or the worker processes of the service.

pub mod bounds;
pub mod campaign;
pub mod identifiability;
mod job;
pub mod objective;
mod polish;
pub mod report;
mod targets;

pub use bounds::Bound;
pub use campaign::{
    fit_targets, Executor, FitOptions, FitPlan, LocalExecutor, Progress, TargetFit,
};
pub use job::{armax_trials, evaluate, handle, Job, JobResult, ModelSpec, PointScore};
pub use objective::{Criterion, Objective};
pub use targets::{TargetIndex, TargetKind, TargetMeta, TargetSeries, TargetStore, TargetView};

use thiserror::Error;

/// Errors of the fitting layer.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FitError {
    /// A model could not be built or changed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// The targets are inconsistent.
    #[error("targets: {0}")]
    Targets(String),
    /// A job or its result is malformed.
    #[error("job: {0}")]
    Job(String),
    /// The executor failed (a worker, the transport).
    #[error("executor: {0}")]
    Executor(String),
}
