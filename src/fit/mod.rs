//! Identification of occupant models: the bump study's fit (seed 000) done
//! right — a grid over the free stiffness/damping parameters refined
//! progressively around the best points, then a Nelder–Mead polish, per
//! subject average and for the population average.
//!
//! The science is transport-agnostic: the [`search`] driver (grid and
//! polish) plans work items ([`GridJob`], [`PolishJob`], [`ScoreJob`]) and runs them with
//! [`crate::work::run`] on any batch backend — in-process
//! ([`crate::work::LocalBackend`]) or the worker processes of the service.
//!
//! Continuous records (road rides) are fitted trial by trial instead: a
//! subject's trials together, each with its own seat input, by a
//! multi-start Levenberg–Marquardt ([`trials`], [`lm`]).
//!
//! One entry: a typed [`FitRequest`] checked against the data into a plan
//! ([`request`]), [`run()`] on a source of targets with a backend, whose
//! fits are appraised ([`appraisal`]: trust, identifiability, comfort)
//! before a report assembles them ([`report`], [`trial_report`]).
//!
//! Files in dependency order (no file imports a later one): `objective` →
//! `polish` → `job` → `bounds` → `lm` → `search` → `identifiability` →
//! `trust` → `comfort` → `trials` → `request` → `assessment` →
//! `appraisal` → `run` → `trial_report` → `assess_report`, `report`, over
//! [`crate::targets`].

pub mod appraisal;
pub mod assess_report;
pub mod assessment;
pub mod bounds;
pub mod comfort;
pub mod identifiability;
mod job;
pub mod lm;
pub mod objective;
mod polish;
pub mod report;
pub mod request;
pub mod run;
pub mod search;
pub mod trial_report;
pub mod trials;
pub mod trust;

pub use bounds::Bound;
pub use job::{GridJob, ModelSpec, PolishJob, ScoreJob};
pub use lm::{LmFit, LmJob};
pub use objective::{Criterion, Objective, PointScore};
pub use polish::{Polished, Termination};
pub use request::{ChannelWeight, FitRequest, Name, RequestError};
pub use run::{run, Averages, Trials};
pub use search::{fit_population, fit_targets, FitOptions, FitPlan, Progress, TargetFit};
pub use trials::{fit_groups, Group, GroupFit, MultiStartOptions, TrialPlan};
// The targets live in their own module (ARMAX uses them too); re-exported
// here, where every fit caller already looks for them.
pub use crate::targets::{
    TargetError, TargetIndex, TargetKind, TargetMeta, TargetSeries, TargetStore, TargetView,
};

use thiserror::Error;

/// Errors of the fitting layer.
#[derive(Debug, Error)]
pub enum FitError {
    /// A model could not be built or changed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A target is missing or inconsistent.
    #[error(transparent)]
    Targets(#[from] crate::targets::TargetError),
    /// A score could not be computed.
    #[error(transparent)]
    Metrics(#[from] crate::metrics::MetricsError),
    /// A spectrum of the report could not be computed.
    #[error(transparent)]
    Dsp(#[from] crate::dsp::DspError),
    /// A plan, its options or a work item is inconsistent (what is wrong).
    #[error("{0}")]
    Plan(String),
    /// The optimiser of a polish failed (argmin's message).
    #[error("polish: {0}")]
    Polish(String),
    /// The request does not fit the model or the dataset.
    #[error(transparent)]
    Request(#[from] request::RequestError),
    /// No population target was fitted (the report needs one).
    #[error("no population target was fitted")]
    NoPopulation,
    /// The batch backend failed (a worker, the transport, a cancellation)
    /// or answered wrongly.
    #[error(transparent)]
    Work(#[from] crate::work::WorkError),
}
