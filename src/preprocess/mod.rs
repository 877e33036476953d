//! Placeholder: filled in by the preprocess work.

pub mod clip;
