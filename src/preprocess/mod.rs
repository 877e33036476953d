//! Preprocessing of a session's trials into fit targets, as the bump study
//! did before fitting (seed 000, section III: 120 trials, 2nd-order 15 Hz
//! Butterworth low-pass, "statistical averages of the acceleration
//! characteristics for all 120 measurements"): per-channel bias removal from
//! the pre-event part, zero-phase filtering, event-onset alignment, and
//! averages with their scatter ([`stream`]: the same trial by trial, in
//! bounded memory). Continuous excitation (road rides, random
//! vibration) keeps each trial's whole record instead ([`mode`]).

pub mod align;
pub mod average;
pub mod bias;
pub mod clip;
mod error;
mod header;
pub mod mode;
mod options;
mod pipeline;
pub mod stream;

pub use bias::Bias;
pub use error::PreprocessError;
pub use header::{edge_samples, Header, Step};
pub use mode::{Align, Mode, ModeChoice};
pub use options::PreprocessOptions;
pub use pipeline::{preprocess, AlignedTrial, Preprocessed, SubjectAverage};
