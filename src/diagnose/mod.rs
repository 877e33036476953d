//! Sim-to-real gap diagnosis: where a fitted base model misses the
//! measured records beyond their noise floor, which unmodelled effect of
//! the catalogue (`shared/EFFECTS.md`) closes the gap, and by how much.
//!
//! The bump study (seed 000) fitted a 2-DOF model and found the trunk
//! "correlated less", suggesting a more complex trunk and Hill-type
//! muscles; the multibody study (seed 001) names the seat foam's
//! nonlinearity. This module turns such suspicions into a test on the data,
//! by one of two pipelines of stages over one stage context
//! ([`context`]):
//!
//! - [`transient`]: onset-aligned events, each subject's trials split into
//!   a fit and a test half whose averages are compared against the
//!   average's standard error;
//! - [`continuous`]: road rides, whole runs held out, against the output
//!   not coherent with the seat input.
//!
//! Both share the candidates' search ranges ([`candidates`]), the tests'
//! critical values ([`stats`]), the settings, the errors and the report's
//! common pieces. Every decision rests on the data's own floor and
//! held-out scores; the tests and their thresholds are stated in the
//! reports.

pub mod candidates;
mod context;
pub mod continuous;
mod error;
mod options;
mod report;
pub mod shrink;
pub mod stats;
pub mod transient;

pub use error::DiagnoseError;
pub use options::{DiagnoseOptions, Reference};
pub use report::{CandidateEffect, ChannelGap, Uncertain, UnknownVerdict, Verdict};
pub use transient::{
    design, diagnose, Candidate, ChannelShrink, Design, Diagnosis, Holdout, PlotData, Remaining,
    RunnerUp, Sensitivity, SubjectSplit, Tests,
};
