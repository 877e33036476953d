//! The one error type of the dataset module: every message names the file,
//! the line where there is one, and what was expected.

use std::path::{Path, PathBuf};

/// Why a dataset could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file or directory could not be opened, read or written.
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done (`read`, `create`, ...).
        action: &'static str,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// `manifest.json` is not JSON or lacks the expected shape (serde_json's
    /// position; for a missing field it is the end of the enclosing object).
    #[error("{}:{line}:{column}: {message}", path.display())]
    Json {
        /// The manifest file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was found and what was expected.
        message: String,
    },
    /// `manifest.json` parsed but breaks a rule of the format.
    #[error("{}: `{field}`: {message}", path.display())]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// Where in the manifest, e.g. `trials[3].subject`.
        field: String,
        /// What was found and what was expected.
        message: String,
    },
    /// A trial file breaks a rule of the format.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The trial file.
        path: PathBuf,
        /// 1-based line of the file (the header is line 1).
        line: u64,
        /// What was found and what was expected.
        message: String,
    },
    /// Trial data handed to [`write`](fn@super::write) does not fit its manifest.
    #[error("{}: subject {subject} trial {trial}: {message}", path.display())]
    Trial {
        /// The trial file that would have been written.
        path: PathBuf,
        /// Subject id of the trial.
        subject: String,
        /// Trial number.
        trial: u32,
        /// What was found and what was expected.
        message: String,
    },
    /// [`write`](fn@super::write) would replace an existing file.
    #[error(
        "{}: already exists; refusing to overwrite it (set WriteOptions::overwrite to replace it)",
        path.display()
    )]
    Exists {
        /// The existing file.
        path: PathBuf,
    },
}

impl DatasetError {
    pub(crate) fn io(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        DatasetError::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }

    pub(crate) fn manifest(
        path: &Path,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        DatasetError::Manifest {
            path: path.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub(crate) fn csv(path: &Path, line: u64, message: impl Into<String>) -> Self {
        DatasetError::Csv {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    /// serde_json's message without its " at line L column C" tail, which
    /// the `file:line:column:` prefix already carries.
    pub(crate) fn json(path: &Path, err: &serde_json::Error) -> Self {
        let full = err.to_string();
        let tail = format!(" at line {} column {}", err.line(), err.column());
        let message = full.strip_suffix(&tail).unwrap_or(&full).to_string();
        DatasetError::Json {
            path: path.to_path_buf(),
            line: err.line(),
            column: err.column(),
            message,
        }
    }
}
