//! SVG plots of the reports: the diagnosis's ([`diagnosis`],
//! `coordinator diagnose --plots DIR`) and the fit's ([`fit`],
//! `coordinator --plots DIR`).
//!
//! The SVGs carry their text as `<text>` elements (no font backend is
//! linked, so nothing needs fontconfig); label widths are estimated. The
//! drawing helpers every plot shares are in [`svg`]; one file per plot.
//! The plots return their documents ([`Svg`]); the binary writes them.

pub mod diagnosis;
pub mod fit;
pub mod svg;

use thiserror::Error;

/// One SVG document of a plot: the file name it is meant for and its text.
/// The plots only render; writing them (and the no-overwrite rule) is the
/// binary's.
#[derive(Clone, Debug, PartialEq)]
pub struct Svg {
    /// File name, e.g. `spectra.svg`.
    pub name: &'static str,
    /// The SVG document.
    pub text: String,
}

/// Errors of the plots.
#[derive(Debug, Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("cannot draw {file}: {msg}")]
    Draw {
        /// The plot.
        file: &'static str,
        /// Why.
        msg: String,
    },
    /// The plot data are inconsistent.
    #[error("plot data: {0}")]
    Data(String),
    /// The fitted model of a target could not be simulated or evaluated.
    #[error("plot of target `{target}`: {source}")]
    Fit {
        /// The target id.
        target: String,
        /// Why.
        source: crate::fit::FitError,
    },
}
