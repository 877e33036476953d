//! The diagnosis's error type, shared by both pipelines.

use crate::fit::FitError;
use thiserror::Error;

/// Errors of the diagnosis.
#[derive(Debug, Error)]
pub enum DiagnoseError {
    /// A fit, a model or a job failed.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A target is missing or inconsistent.
    #[error(transparent)]
    Targets(#[from] crate::targets::TargetError),
    /// A model could not be built.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// Averaging failed.
    #[error(transparent)]
    Preprocess(#[from] crate::preprocess::PreprocessError),
    /// A spectrum could not be estimated.
    #[error(transparent)]
    Dsp(#[from] crate::dsp::DspError),
    /// The data do not allow the diagnosis.
    #[error("diagnosis: {0}")]
    Design(String),
}
