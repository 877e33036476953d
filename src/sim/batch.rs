//! Batch simulation and scoring of many parameter sets (filled in with the fit).
