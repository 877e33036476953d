//! Writing a dataset directory in the `wbv-dataset/1` format, byte for byte
//! the same for the same data.

use super::{Dataset, DatasetError, Manifest, Trial, TrialEntry, MANIFEST_FILE, TIME_COLUMN};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::fs::{self, OpenOptions};
use std::io::{self, Write as _};
use std::path::Path;

/// How [`write()`] formats numbers and treats existing files.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// `None`: the shortest text that reads back as the identical `f64`.
    /// `Some(n)`: `n` decimals for the channels (smaller files); the time
    /// column then gets as many decimals as its spacing check needs.
    pub decimals: Option<usize>,
    /// Replace an existing `manifest.json` or trial file; other files in the
    /// directory are left alone either way.
    pub overwrite: bool,
}

/// Writes `ds` to `dir` (created if missing): `manifest.json` (pretty JSON,
/// fields in declaration order) and one CSV per trial at its manifest `file`.
///
/// Checks the dataset first (manifest rules, one trial per manifest entry,
/// every channel present, equally long, non-empty and finite) and, unless
/// `opts.overwrite`, that none of the files exists, so an error leaves
/// nothing half-written.
pub fn write(dir: &Path, ds: &Dataset, opts: &WriteOptions) -> Result<(), DatasetError> {
    let manifest_path = dir.join(MANIFEST_FILE);
    check_data(&manifest_path, dir, ds)?;
    if !opts.overwrite {
        let targets = std::iter::once(manifest_path.clone())
            .chain(ds.manifest.trials.iter().map(|e| dir.join(&e.file)));
        for path in targets {
            if fs::symlink_metadata(&path).is_ok() {
                return Err(DatasetError::Exists { path });
            }
        }
    }
    fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, "create directory", e))?;
    let written: Vec<Result<(), DatasetError>> = ds
        .manifest
        .trials
        .par_iter()
        .zip(&ds.trials)
        .map(|(entry, trial)| {
            let path = dir.join(&entry.file);
            if let Some(parent) = path.parent() {
                fs::create_dir_all(parent)
                    .map_err(|e| DatasetError::io(parent, "create directory", e))?;
            }
            write_file(
                &path,
                format_trial(&ds.manifest, trial, opts.decimals).as_bytes(),
                opts,
            )
        })
        .collect();
    written.into_iter().collect::<Result<(), _>>()?;
    // Serialising these types cannot fail (string keys only); the mapping
    // keeps that a reported error rather than a panic all the same.
    let mut json = serde_json::to_vec_pretty(&ds.manifest)
        .map_err(|e| DatasetError::io(&manifest_path, "serialise", io::Error::other(e)))?;
    json.push(b'\n');
    write_file(&manifest_path, &json, opts)
}

fn write_file(path: &Path, bytes: &[u8], opts: &WriteOptions) -> Result<(), DatasetError> {
    let mut open = OpenOptions::new();
    open.write(true);
    if opts.overwrite {
        open.create(true).truncate(true);
    } else {
        // Refuses a file that appeared since the check in `write`.
        open.create_new(true);
    }
    let mut file = open.open(path).map_err(|e| {
        if e.kind() == io::ErrorKind::AlreadyExists {
            DatasetError::Exists {
                path: path.to_path_buf(),
            }
        } else {
            DatasetError::io(path, "create", e)
        }
    })?;
    file.write_all(bytes)
        .map_err(|e| DatasetError::io(path, "write", e))
}

fn check_data(manifest_path: &Path, dir: &Path, ds: &Dataset) -> Result<(), DatasetError> {
    let m = &ds.manifest;
    m.validate(manifest_path)?;
    for (i, s) in m.subjects.iter().enumerate() {
        // serde_json would write a non-finite number as `null`, silently
        // turning it into "absent" on the next read.
        let optional = [("height_cm", s.height_cm), ("age_years", s.age_years)];
        let segments = s
            .segments_kg
            .iter()
            .flatten()
            .map(|(k, v)| (k.as_str(), Some(*v)));
        for (field, value) in optional.into_iter().chain(segments) {
            if value.is_some_and(|v| !v.is_finite()) {
                return Err(DatasetError::manifest(
                    manifest_path,
                    format!("subjects[{i}].{field}"),
                    "is not finite, expected a finite number",
                ));
            }
        }
    }
    if ds.trials.len() != m.trials.len() {
        return Err(DatasetError::manifest(
            manifest_path,
            "trials",
            format!(
                "lists {} trials but the dataset holds {}, expected one trial per entry",
                m.trials.len(),
                ds.trials.len()
            ),
        ));
    }
    for (i, (entry, trial)) in m.trials.iter().zip(&ds.trials).enumerate() {
        if let Some(j) = m.trials[..i].iter().position(|e| e.file == entry.file) {
            return Err(DatasetError::manifest(
                manifest_path,
                format!("trials[{i}].file"),
                format!(
                    "{:?} is also the file of trials[{j}], expected one file per trial",
                    entry.file
                ),
            ));
        }
        check_trial(&dir.join(&entry.file), m, entry, trial)?;
    }
    Ok(())
}

fn check_trial(
    path: &Path,
    m: &Manifest,
    entry: &TrialEntry,
    trial: &Trial,
) -> Result<(), DatasetError> {
    let bad = |message: String| {
        Err(DatasetError::Trial {
            path: path.to_path_buf(),
            subject: entry.subject.clone(),
            trial: entry.trial,
            message,
        })
    };
    if trial.subject != entry.subject || trial.trial != entry.trial {
        return bad(format!(
            "the data is subject {} trial {}, expected the manifest entry's",
            trial.subject, trial.trial
        ));
    }
    if trial.channels.len() != m.channels.len() {
        return bad(format!(
            "{} channels, expected {} ({})",
            trial.channels.len(),
            m.channels.len(),
            m.channels.join(",")
        ));
    }
    let n = trial.len();
    if n == 0 {
        return bad("no samples, expected at least one".into());
    }
    if !trial.t0_s.is_finite() {
        return bad(format!("t0_s is {}, expected a finite time", trial.t0_s));
    }
    for (name, samples) in m.channels.iter().zip(&trial.channels) {
        if samples.len() != n {
            return bad(format!(
                "channel `{name}` has {} samples, expected {n} like the first channel",
                samples.len()
            ));
        }
        if let Some(k) = samples.iter().position(|v| !v.is_finite()) {
            return bad(format!(
                "channel `{name}` sample {k} is {}, expected a finite number",
                samples[k]
            ));
        }
    }
    Ok(())
}

/// Shortest text that parses back to the identical `f64`: Rust's `Display`
/// and `LowerExp` both print the shortest round-trip digits; exponent form
/// keeps very small and very large magnitudes short.
fn push_shortest(out: &mut String, x: f64) {
    let a = x.abs();
    // Writing to a String cannot fail.
    let _ = if a != 0.0 && !(1e-5..1e16).contains(&a) {
        write!(out, "{x:e}")
    } else {
        write!(out, "{x}")
    };
}

/// Decimals for the time column with `Some(decimals)`: at least `decimals`;
/// more until the step is a whole number of the last digit (then rounding
/// shifts every time equally and the spacing is exact) or the last digit
/// is below 0.1 % of a step (the format's tolerance is 1 %).
fn time_decimals(step: f64, decimals: usize) -> usize {
    let mut k = 0usize;
    loop {
        let scale = 10f64.powi(k as i32);
        let scaled = step * scale;
        if (scaled - scaled.round()).abs() < 1e-6 || 1.0 / scale <= 1e-3 * step {
            return k.max(decimals);
        }
        k += 1;
    }
}

fn format_trial(m: &Manifest, trial: &Trial, decimals: Option<usize>) -> String {
    let fs = m.sample_rate_hz;
    let n = trial.len();
    let mut out = String::with_capacity(16 * (1 + m.channels.len()) * (n + 1));
    out.push_str(TIME_COLUMN);
    for name in &m.channels {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    match decimals {
        None => {
            for i in 0..n {
                push_shortest(&mut out, trial.t0_s + i as f64 / fs);
                for samples in &trial.channels {
                    out.push(',');
                    push_shortest(&mut out, samples[i]);
                }
                out.push('\n');
            }
        }
        Some(d) => {
            let td = time_decimals(1.0 / fs, d);
            // Rounding the start first makes every later time sit on the
            // same decimal grid, so no row rounds the other way.
            let scale = 10f64.powi(td as i32);
            let t0 = (trial.t0_s * scale).round() / scale;
            for i in 0..n {
                let _ = write!(out, "{:.td$}", t0 + i as f64 / fs);
                for samples in &trial.channels {
                    let _ = write!(out, ",{:.d$}", samples[i]);
                }
                out.push('\n');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_decimals_stop_at_a_whole_step() {
        assert_eq!(time_decimals(1e-3, 0), 3);
        assert_eq!(time_decimals(1e-3, 4), 4);
        assert_eq!(time_decimals(0.5, 0), 1);
        // 1/1024 s needs 10 decimals exactly; 7 already resolve 0.1 % of it.
        assert_eq!(time_decimals(1.0 / 1024.0, 2), 7);
        assert_eq!(time_decimals(1.0 / 3.0, 0), 4);
    }

    #[test]
    fn shortest_text_round_trips() {
        for x in [
            0.1,
            -0.0,
            1e-300,
            5e-324,
            1.7976931348623157e308,
            123456.789,
            1e16,
            9.99e-6,
        ] {
            let mut s = String::new();
            push_shortest(&mut s, x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }
}
