//! Writing a generated set: the dataset directory (`wbv-dataset/1`) and the
//! key file, which must stay outside it so the diagnosis can run blind.

use crate::generate::{decimals, Generated};
use crate::sensor::Sensor;
use biodyn::dataset::WriteOptions;
use std::path::{Path, PathBuf};

/// An output error, naming the path.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The output exists and `--force` was not given.
    #[error("{0} already exists (pass --force to overwrite)")]
    Exists(PathBuf),
    /// The key would land inside the dataset directory.
    #[error("the key file {key} is inside the dataset directory {dir}: keep the truth apart from the data")]
    KeyInsideDataset {
        /// Key path.
        key: PathBuf,
        /// Dataset directory.
        dir: PathBuf,
    },
    /// `--force` on a non-empty directory that is not a dataset.
    #[error("{0} is a non-empty directory without manifest.json: not replacing it")]
    NotADataset(PathBuf),
    /// The dataset writer refused or failed.
    #[error(transparent)]
    Dataset(#[from] biodyn::dataset::DatasetError),
    /// A file system error.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Lexical absolute form (the paths may not exist yet, so no canonicalize).
fn absolute(p: &Path) -> Result<PathBuf, OutputError> {
    let abs = std::path::absolute(p).map_err(io(p))?;
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            std::path::Component::ParentDir => {
                out.pop();
            }
            std::path::Component::CurDir => {}
            c => out.push(c),
        }
    }
    Ok(out)
}

/// Writes `gen` to directory `out` and its key to `key`. Refuses existing
/// outputs unless `force`, and a key inside `out` always.
pub fn write(gen: &Generated, out: &Path, key: &Path, force: bool) -> Result<(), OutputError> {
    let (out_abs, key_abs) = (absolute(out)?, absolute(key)?);
    if key_abs.starts_with(&out_abs) {
        return Err(OutputError::KeyInsideDataset {
            key: key.into(),
            dir: out.into(),
        });
    }
    for p in [out, key] {
        if p.exists() && !force {
            return Err(OutputError::Exists(p.into()));
        }
    }
    // --force replaces a dataset, never some other directory.
    if out.exists()
        && !out.join("manifest.json").is_file()
        && out.read_dir().map_err(io(out))?.next().is_some()
    {
        return Err(OutputError::NotADataset(out.into()));
    }
    // A replaced dataset goes entirely, so no stale trial file of a larger
    // earlier set stays behind.
    if out.join("manifest.json").is_file() {
        std::fs::remove_dir_all(out).map_err(io(out))?;
    }
    let opts = WriteOptions { decimals: Some(decimals(&Sensor::adxl325())), overwrite: false };
    biodyn::dataset::write(out, &gen.dataset, &opts)?;
    let mut text = serde_json::to_string_pretty(&gen.key)
        .expect("the key holds only finite numbers and strings");
    text.push('\n');
    std::fs::write(key, text).map_err(io(key))
}
