//! Placeholder: filled in by the preprocess work.
