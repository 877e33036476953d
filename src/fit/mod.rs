//! Identification of occupant models: the bump study's fit (seed 000) done
//! right — a grid over the free stiffness/damping parameters refined
//! progressively around the best points, then a Nelder–Mead polish, per
//! subject average and for the population average.
//!
//! The science is transport-agnostic: the [`search`] driver (grid and
//! polish) plans [`Job`]s and hands them to a batch [`Backend`] — in-process
//! ([`LocalBackend`]) or the worker processes of the service.
//!
//! Files in dependency order (no file imports a later one): `targets` →
//! `objective` → `polish` → `job` → `bounds` → `search` →
//! `identifiability` → `assessment` → `report`.

pub mod assessment;
pub mod bounds;
pub mod identifiability;
mod job;
pub mod objective;
mod polish;
pub mod report;
pub mod search;
mod targets;

pub use bounds::Bound;
pub use job::{armax_trials, evaluate, handle, Job, JobResult, ModelSpec};
pub use objective::{Criterion, Objective, PointScore};
pub use polish::Polished;
pub use search::{fit_targets, Backend, FitOptions, FitPlan, LocalBackend, Progress, TargetFit};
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
