//! Placeholder: filled in by the metrics work.
