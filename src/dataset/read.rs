//! Reading a dataset directory: the manifest, then every trial file in
//! parallel, each checked against `shared/DATASET_FORMAT.md`.

use super::{Dataset, DatasetError, Manifest, Trial, TrialEntry, MANIFEST_FILE, TIME_COLUMN};
use rayon::prelude::*;
use std::fs;
use std::path::Path;

/// Reads and checks `dir/manifest.json` alone (no trial file is opened).
pub fn read_manifest(dir: &Path) -> Result<Manifest, DatasetError> {
    let path = dir.join(MANIFEST_FILE);
    let bytes = fs::read(&path).map_err(|e| DatasetError::io(&path, "read", e))?;
    let manifest: Manifest =
        serde_json::from_slice(&bytes).map_err(|e| DatasetError::json(&path, &e))?;
    manifest.validate(&path)?;
    Ok(manifest)
}

/// Reads and checks a whole dataset directory.
///
/// Trial files are parsed in parallel; the trials come back in manifest
/// order, and when several files are invalid the error is that of the first
/// one in manifest order, so the result does not depend on scheduling.
pub fn read(dir: &Path) -> Result<Dataset, DatasetError> {
    let manifest = read_manifest(dir)?;
    let results: Vec<Result<Trial, DatasetError>> = manifest
        .trials
        .par_iter()
        .map(|entry| read_trial(&dir.join(&entry.file), &manifest, entry))
        .collect();
    let trials = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(Dataset { manifest, trials })
}

/// Reads and checks trial `index` of `manifest` alone (`dir` holds it).
pub fn read_trial_at(dir: &Path, manifest: &Manifest, index: usize) -> Result<Trial, DatasetError> {
    let entry = &manifest.trials[index];
    read_trial(&dir.join(&entry.file), manifest, entry)
}

fn csv_error(path: &Path, err: csv::Error) -> DatasetError {
    let line = err.position().map_or(0, |p| p.line());
    let message = err.to_string();
    match err.into_kind() {
        csv::ErrorKind::Io(e) => DatasetError::io(path, "read", e),
        _ => DatasetError::csv(path, line, message),
    }
}

fn next_record(
    reader: &mut csv::Reader<&[u8]>,
    record: &mut csv::ByteRecord,
    path: &Path,
) -> Result<bool, DatasetError> {
    reader
        .read_byte_record(record)
        .map_err(|e| csv_error(path, e))
}

fn check_header(
    path: &Path,
    record: &csv::ByteRecord,
    channels: &[String],
) -> Result<(), DatasetError> {
    let expected: Vec<&str> = std::iter::once(TIME_COLUMN)
        .chain(channels.iter().map(String::as_str))
        .collect();
    let found: Vec<String> = record
        .iter()
        .map(|c| String::from_utf8_lossy(c).into_owned())
        .collect();
    if found
        .iter()
        .map(String::as_str)
        .eq(expected.iter().copied())
    {
        return Ok(());
    }
    let missing: Vec<&str> = expected
        .iter()
        .copied()
        .filter(|e| !found.iter().any(|f| f == e))
        .collect();
    let extra: Vec<&str> = found
        .iter()
        .map(String::as_str)
        .filter(|f| !expected.contains(f))
        .collect();
    let mut why = Vec::new();
    if !missing.is_empty() {
        why.push(format!("missing column {}", missing.join(", ")));
    }
    if !extra.is_empty() {
        why.push(format!("extra column {}", extra.join(", ")));
    }
    if why.is_empty() {
        why.push("columns out of order or repeated".to_string());
    }
    Err(DatasetError::csv(
        path,
        1,
        format!(
            "header is {:?}, expected {:?} (time_s, then the manifest's channels): {}",
            found.join(","),
            expected.join(","),
            why.join("; ")
        ),
    ))
}

fn parse_cell(path: &Path, line: u64, column: &str, cell: &[u8]) -> Result<f64, DatasetError> {
    let bad = |what: String| Err(DatasetError::csv(path, line, what));
    if cell.is_empty() {
        return bad(format!(
            "empty cell in column `{column}`, expected a number"
        ));
    }
    // The grammar of `str::parse::<f64>`, read from the bytes: a cell it
    // takes is ASCII, so the text is needed only for the messages.
    let parsed = fast_float2::parse::<f64, _>(cell);
    if let Ok(v) = parsed {
        if v.is_finite() {
            return Ok(v);
        }
    }
    let Ok(text) = std::str::from_utf8(cell) else {
        return bad(format!(
            "column `{column}` is not UTF-8 text, expected a number"
        ));
    };
    match parsed {
        Ok(_) => bad(format!(
            "{text:?} in column `{column}`, expected a finite number (no NaN or inf)"
        )),
        Err(_) => bad(format!("{text:?} in column `{column}` is not a number")),
    }
}

/// Checks the time `t` of `line` against the previous row's `(tp, lp)`:
/// increasing, `step` apart within 1 %.
fn check_step(
    path: &Path,
    (tp, lp): (f64, u64),
    (t, line): (f64, u64),
    step: f64,
) -> Result<(), DatasetError> {
    let dt = t - tp;
    if dt <= 0.0 {
        return Err(DatasetError::csv(
            path,
            line,
            format!(
                "time {t} s goes backwards (line {lp} has {tp} s), \
                 expected increasing times {step} s apart"
            ),
        ));
    }
    if (dt - step).abs() > 0.01 * step {
        return Err(DatasetError::csv(
            path,
            line,
            format!(
                "time step {dt} s from line {lp}, expected {step} s \
                 (1 / sample_rate_hz, tolerance 1 %)"
            ),
        ));
    }
    Ok(())
}

/// Parses one trial file; `path` is `dir/entry.file`.
fn read_trial(path: &Path, manifest: &Manifest, entry: &TrialEntry) -> Result<Trial, DatasetError> {
    let bytes = fs::read(path).map_err(|e| DatasetError::io(path, "read", e))?;
    // The csv crate would drop a byte-order mark silently; the format's
    // header is exactly `time_s,...` (the checker rejects a mark too).
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        return Err(DatasetError::csv(
            path,
            1,
            format!(
                "starts with a UTF-8 byte-order mark, expected the header {TIME_COLUMN},{} \
                 (save as UTF-8 without BOM)",
                manifest.channels.join(",")
            ),
        ));
    }
    // Plain comma-separated cells: quoting off, so a quoted number is
    // reported as not a number, as the format has no quoting.
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .quoting(false)
        .from_reader(bytes.as_slice());
    let mut record = csv::ByteRecord::new();
    if !next_record(&mut reader, &mut record, path)? {
        return Err(DatasetError::csv(
            path,
            1,
            format!(
                "empty file, expected the header {TIME_COLUMN},{}",
                manifest.channels.join(",")
            ),
        ));
    }
    check_header(path, &record, &manifest.channels)?;

    let width = 1 + manifest.channels.len();
    let step = 1.0 / manifest.sample_rate_hz;
    let mut channels = vec![Vec::new(); manifest.channels.len()];
    let mut t0_s = None;
    let mut prev: Option<(f64, u64)> = None;
    while next_record(&mut reader, &mut record, path)? {
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != width {
            return Err(DatasetError::csv(
                path,
                line,
                format!(
                    "{} cells, expected {width} ({TIME_COLUMN},{})",
                    record.len(),
                    manifest.channels.join(",")
                ),
            ));
        }
        let t = parse_cell(path, line, TIME_COLUMN, &record[0])?;
        if let Some(prev) = prev {
            check_step(path, prev, (t, line), step)?;
        }
        prev = Some((t, line));
        t0_s.get_or_insert(t);
        for (c, samples) in channels.iter_mut().enumerate() {
            samples.push(parse_cell(
                path,
                line,
                &manifest.channels[c],
                &record[c + 1],
            )?);
        }
    }
    let Some(t0_s) = t0_s else {
        return Err(DatasetError::csv(
            path,
            2,
            "no samples after the header, expected at least one row",
        ));
    };
    Ok(Trial {
        subject: entry.subject.clone(),
        trial: entry.trial,
        t0_s,
        channels,
    })
}

#[cfg(test)]
mod tests {
    use super::parse_cell;
    use std::path::Path;

    /// `parse_cell` takes exactly the cells `str::parse::<f64>` takes (and
    /// that are finite), with the same bits: the fast parser changed no
    /// trial's numbers and accepts no cell the format's readers reject.
    #[test]
    fn parse_cell_matches_std_parse() {
        let cells = [
            "0",
            "-0",
            "+1.5",
            "1.",
            ".5",
            "1e3",
            "1E-3",
            "-2.5e+07",
            "0.1",
            "0.30000000000000004",
            "9007199254740993",
            "1.7976931348623157e308",
            "2.2250738585072014e-308",
            "4.9e-324",
            "1e-400",
            "1e400",
            "inf",
            "-infinity",
            "NaN",
            "",
            ".",
            "e5",
            "1e",
            "1e+",
            "--1",
            "+-1",
            " 1",
            "1 ",
            "1,5",
            "0x10",
            "1_000",
            "１",
            "1.2.3",
            "3 ms",
            "n/a",
        ];
        let mut lcg = 0x2545_f491_4f6c_dd1d_u64;
        let random: Vec<String> = (0..2000)
            .map(|_| {
                lcg = lcg.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                let v = f64::from_bits(lcg >> 1) * if lcg & 1 == 0 { 1.0 } else { -1.0 };
                if lcg & 2 == 0 {
                    format!("{v:e}")
                } else {
                    format!("{:.*}", (lcg % 19) as usize, v.clamp(-1e30, 1e30))
                }
            })
            .collect();
        for cell in cells
            .iter()
            .copied()
            .chain(random.iter().map(String::as_str))
        {
            let std = cell.parse::<f64>().ok().filter(|v| v.is_finite());
            let ours = parse_cell(Path::new("t.csv"), 2, "head", cell.as_bytes()).ok();
            assert_eq!(
                ours.map(f64::to_bits),
                std.map(f64::to_bits),
                "cell {cell:?}"
            );
        }
    }
}
