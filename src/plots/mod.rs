//! SVG plots of the reports: the diagnosis's ([`diagnosis`],
//! `coordinator diagnose --plots DIR`) and the fit's ([`fit`],
//! `coordinator --plots DIR`).
//!
//! The SVGs carry their text as `<text>` elements (no font backend is
//! linked, so nothing needs fontconfig); label widths are estimated. The
//! drawing helpers every plot shares are in [`svg`]; one file per plot.

pub mod diagnosis;
pub mod fit;
pub mod svg;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the plots.
#[derive(Debug, Error)]
pub enum PlotError {
    /// A file to be written exists and overwriting was not allowed.
    #[error("{0} exists")]
    Exists(PathBuf),
    /// The directory or a file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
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

/// Fails with [`PlotError::Exists`] if one of `files` exists in `dir` and
/// `force` is not set.
pub fn check(dir: &Path, files: &[&str], force: bool) -> Result<(), PlotError> {
    if !force {
        if let Some(p) = files.iter().map(|f| dir.join(f)).find(|p| p.exists()) {
            return Err(PlotError::Exists(p));
        }
    }
    Ok(())
}

/// Writes each `(file name, SVG text)` of `svgs` into `dir` (created if
/// missing); without `force` no existing file is touched. Returns the
/// paths written.
pub fn write(dir: &Path, svgs: &[(&str, String)], force: bool) -> Result<Vec<PathBuf>, PlotError> {
    let names: Vec<&str> = svgs.iter().map(|(n, _)| *n).collect();
    check(dir, &names, force)?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    for (name, svg) in svgs {
        let path = dir.join(name);
        let file = if force {
            std::fs::File::create(&path)
        } else {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
        };
        let res = file.and_then(|mut f| f.write_all(svg.as_bytes()));
        match res {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(PlotError::Exists(path))
            }
            Err(source) => return Err(PlotError::Io { path, source }),
            Ok(()) => written.push(path),
        }
    }
    Ok(written)
}
