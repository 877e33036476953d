//! Simulation of occupant models driven by a measured seat acceleration.
//!
//! - Linear models ([`Model::is_linear`]): exact discretisation of the
//!   state-space form for the sample rate ([`Discrete`]), then a recurrence.
//! - Linear springs with delayed feedback: the same recurrence on sub-steps
//!   with the delayed force as a second held input (`delayed`).
//! - Nonlinear springs and large-angle heads: fixed-step fourth-order Runge–Kutta at an oversampled
//!   rate ([`nonlinear`]), on the same piecewise-linear input.
//!
//! Both treat the sampled input as piecewise linear between samples
//! (first-order hold), so they agree on linear models to the integrator's
//! error.

pub mod batch;
mod delayed;
mod discrete;
pub mod lanes;
pub mod nonlinear;
pub mod ode;

pub use discrete::Discrete;

use crate::model::{Matrices, Model, ModelError};
use thiserror::Error;

/// Errors from simulating a model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// The model or its parameter values are invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The mass matrix is singular.
    #[error("model `{0}`: the mass matrix is singular")]
    SingularMass(String),
    /// A nonlinear model handed to the exact discretisation, which holds
    /// linear models only (it would silently linearise the element).
    #[error(
        "model `{model}` is nonlinear ({element}); the exact discretisation holds linear models \
         only and would replace it by its small-deflection linear part (simulate it with \
         sim::simulate, which integrates nonlinear models, or use a linear model)"
    )]
    Nonlinear {
        /// The model's name.
        model: String,
        /// The first nonlinear element ([`Model::nonlinear_element`]).
        element: String,
    },
    /// Sample rate not positive and finite.
    #[error("sample rate must be > 0 Hz, got {0}")]
    BadRate(f64),
    /// The input has a NaN or infinite sample.
    #[error("seat acceleration sample {0} is not finite")]
    BadInput(usize),
    /// The simulation diverged (a state became non-finite).
    #[error(
        "model `{model}` diverged at sample {sample} (unstable parameters or too coarse a step)"
    )]
    Diverged {
        /// The model's name.
        model: String,
        /// The first sample with a non-finite output.
        sample: usize,
    },
}

/// Absolute accelerations of every body site of a model.
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    /// Site names, in the model's order.
    pub sites: Vec<String>,
    /// `accel[s][n]`: acceleration of site `s` at sample `n`, m/s².
    pub accel: Vec<Vec<f64>>,
}

impl Response {
    /// The acceleration of the site called `name`.
    pub fn site(&self, name: &str) -> Option<&[f64]> {
        self.sites
            .iter()
            .position(|s| s == name)
            .map(|i| self.accel[i].as_slice())
    }
}

/// Oversampling factor of the nonlinear integrator used by [`simulate`]
/// for models with delayed feedbacks integrated by RK4 (the history's
/// Hermite interpolation between steps).
pub const DEFAULT_OVERSAMPLE: usize = 8;

/// Oversampling factor used by [`simulate`] for models whose nonlinear
/// elements are all smooth: hardening foams and large-angle heads
/// ([`crate::model::RigidHead`]). RK4's step needs only resolve the modes:
/// against 256 steps per sample, the hardening foam (α = 30) is off by
/// 6.5e-9 of the response's RMS at 1 kHz and 4.2e-6 at 200 Hz
/// (`tests/sim_reference.rs`, the rigid head in `tests/rigid_head.rs`).
pub const SMOOTH_OVERSAMPLE: usize = 2;

/// Oversampling factor used by [`simulate`] for models with contact
/// springs (seat separation): the force's kink at lift-off makes RK4
/// second order there; against 256 steps per sample the error is 1.1e-6
/// to 1.7e-6 of the response's RMS at 1 kHz and below 8.6e-5 at 200 Hz,
/// far below a measurement's noise (`tests/sim_reference.rs`).
pub const CONTACT_OVERSAMPLE: usize = 4;

/// The RK4 steps per sample [`simulate`] takes for a model it does not
/// simulate by a recurrence.
pub fn oversample_for(model: &Model) -> usize {
    if !model.feedbacks.is_empty() {
        DEFAULT_OVERSAMPLE
    } else if model.has_contact_links() {
        CONTACT_OVERSAMPLE
    } else {
        SMOOTH_OVERSAMPLE
    }
}

/// Simulates `model` (with its current parameter values) from rest, driven
/// by the seat acceleration `seat_accel` sampled at `fs_hz`.
pub fn simulate(model: &Model, fs_hz: f64, seat_accel: &[f64]) -> Result<Response, SimError> {
    simulate_with(model, &model.values(), fs_hz, seat_accel)
}

/// [`simulate`] with an explicit parameter vector.
pub fn simulate_with(
    model: &Model,
    values: &[f64],
    fs_hz: f64,
    seat_accel: &[f64],
) -> Result<Response, SimError> {
    check_input(fs_hz, seat_accel)?;
    let accel = if model.is_linear() {
        let d = Discrete::new(model, values, 1.0 / fs_hz)?;
        let mut out = vec![vec![0.0; seat_accel.len()]; model.sites.len()];
        d.run_into(seat_accel, &mut out);
        out
    } else if let Some(out) = model
        .simulated_by_recurrence()
        .then(|| delayed::simulate(model, values, fs_hz, seat_accel))
        .transpose()?
        .flatten()
    {
        out
    } else {
        nonlinear::simulate(model, values, fs_hz, seat_accel, oversample_for(model))?
    };
    if let Some(sample) = first_non_finite(&accel) {
        return Err(SimError::Diverged {
            model: model.name.clone(),
            sample,
        });
    }
    Ok(Response {
        sites: model.sites.iter().map(|s| s.name.clone()).collect(),
        accel,
    })
}

pub(crate) fn check_input(fs_hz: f64, input: &[f64]) -> Result<(), SimError> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(SimError::BadRate(fs_hz));
    }
    match input.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(SimError::BadInput(i)),
        None => Ok(()),
    }
}

fn first_non_finite(accel: &[Vec<f64>]) -> Option<usize> {
    accel
        .iter()
        .filter_map(|ch| ch.iter().position(|v| !v.is_finite()))
        .min()
}

/// The matrices of `model`, or the error that it has a singular mass matrix.
pub(crate) fn matrices(model: &Model, values: &[f64]) -> Result<Matrices, SimError> {
    Ok(Matrices::new(model, values)?)
}
