//! Fit reports (filled in next).
