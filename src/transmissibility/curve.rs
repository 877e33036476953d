//! A transmissibility curve from a CSV file `freq_hz,magnitude[,phase_deg]`
//! (header required; `#` starts a comment line), checked row by row: every
//! value a finite number, frequencies and magnitudes not negative,
//! frequencies strictly increasing. Errors name the file and the line.

use super::TransmissibilityError;
use serde::Serialize;
use std::path::Path;

/// A seat-to-segment transmissibility sampled at increasing frequencies.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Curve {
    /// Frequencies, Hz, strictly increasing, >= 0.
    pub freq_hz: Vec<f64>,
    /// |segment / seat| acceleration ratio, >= 0.
    pub magnitude: Vec<f64>,
    /// Phase of segment over seat, degrees (any unwrapping), when given.
    pub phase_deg: Option<Vec<f64>>,
}

/// The numbers of one CSV row at `line` of `file` (its columns named by
/// `header`): each finite, the frequency and the magnitude ≥ 0.
fn row_values(
    record: &csv::StringRecord,
    header: &[String],
    file: &str,
    line: u64,
) -> Result<[f64; 3], TransmissibilityError> {
    let row_error = |line: u64, message: String| TransmissibilityError::Row {
        file: file.to_string(),
        line,
        message,
    };
    let mut values = [0.0; 3];
    for (k, field) in record.iter().enumerate() {
        let v: f64 = field
            .parse()
            .map_err(|_| row_error(line, format!("{} `{field}` is not a number", header[k])))?;
        if !v.is_finite() {
            return Err(row_error(
                line,
                format!("{} `{field}`: expected a finite number", header[k]),
            ));
        }
        if k < 2 && v < 0.0 {
            return Err(row_error(
                line,
                format!("{} {v} is negative: expected a value >= 0", header[k]),
            ));
        }
        values[k] = v;
    }
    Ok(values)
}

impl Curve {
    /// Reads and checks the curve in `path`.
    pub fn read(path: &Path) -> Result<Curve, TransmissibilityError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TransmissibilityError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Curve::parse(&text, &file)
    }

    /// Parses and checks CSV `text`; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Curve, TransmissibilityError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let row_error = |line: u64, message: String| TransmissibilityError::Row {
            file: file.to_string(),
            line,
            message,
        };
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| row_error(1, format!("not CSV: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        let with_phase = match header.iter().map(String::as_str).collect::<Vec<_>>()[..] {
            ["freq_hz", "magnitude"] => false,
            ["freq_hz", "magnitude", "phase_deg"] => true,
            _ => {
                return Err(TransmissibilityError::Header {
                    file: file.to_string(),
                    found: header.join(","),
                })
            }
        };
        let columns = header.len();
        let mut curve = Curve {
            freq_hz: Vec::new(),
            magnitude: Vec::new(),
            phase_deg: with_phase.then(Vec::new),
        };
        let mut lines: Vec<u64> = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                row_error(line, format!("not CSV: {e}"))
            })?;
            let line = record.position().map_or(0, |p| p.line());
            if record.len() != columns {
                return Err(row_error(
                    line,
                    format!(
                        "{} fields: expected {columns} ({})",
                        record.len(),
                        header.join(",")
                    ),
                ));
            }
            let values = row_values(&record, &header, file, line)?;
            let f = values[0];
            if let Some(&previous_hz) = curve.freq_hz.last() {
                if f <= previous_hz {
                    return Err(match curve.freq_hz.iter().position(|&g| g == f) {
                        Some(i) => TransmissibilityError::Duplicate {
                            file: file.to_string(),
                            line,
                            freq_hz: f,
                            first_line: lines[i],
                        },
                        None => TransmissibilityError::Unsorted {
                            file: file.to_string(),
                            line,
                            freq_hz: f,
                            previous_hz,
                        },
                    });
                }
            }
            curve.freq_hz.push(f);
            curve.magnitude.push(values[1]);
            if let Some(p) = &mut curve.phase_deg {
                p.push(values[2]);
            }
            lines.push(line);
        }
        if curve.freq_hz.len() < 2 {
            return Err(TransmissibilityError::TooFewPoints {
                file: file.to_string(),
                points: curve.freq_hz.len(),
                needed: 2,
            });
        }
        Ok(curve)
    }

    /// Lowest and highest frequency, Hz.
    pub fn band_hz(&self) -> (f64, f64) {
        (self.freq_hz[0], self.freq_hz[self.freq_hz.len() - 1])
    }

    /// The largest sampled magnitude and its frequency `(freq_hz, magnitude)`.
    pub fn peak(&self) -> (f64, f64) {
        let i = (0..self.magnitude.len())
            .max_by(|&a, &b| {
                self.magnitude[a]
                    .total_cmp(&self.magnitude[b])
                    .then(b.cmp(&a))
            })
            .unwrap_or(0);
        (self.freq_hz[i], self.magnitude[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_layouts_with_comments() {
        let c = Curve::parse("freq_hz,magnitude\n# a note\n1,1.0\n2, 1.5\n", "t.csv").unwrap();
        assert_eq!(c.freq_hz, vec![1.0, 2.0]);
        assert_eq!(c.magnitude, vec![1.0, 1.5]);
        assert_eq!(c.phase_deg, None);
        let c = Curve::parse("freq_hz,magnitude,phase_deg\n1,1,-3\n2,2,-20\n", "t.csv").unwrap();
        assert_eq!(c.phase_deg, Some(vec![-3.0, -20.0]));
        assert_eq!(c.peak(), (2.0, 2.0));
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let cases = [
            ("f,m\n1,1\n2,1\n", "t.csv line 1: header `f,m`"),
            (
                "freq_hz,magnitude\n1,1\n3,1\n2,1\n",
                "t.csv line 4: freq_hz 2 after 3",
            ),
            (
                "freq_hz,magnitude\n1,1\n2,1\n2,1.2\n",
                "t.csv line 4: freq_hz 2 repeats line 3",
            ),
            (
                "freq_hz,magnitude\n1,1\n3,1\n1,1\n",
                "t.csv line 4: freq_hz 1 repeats line 2",
            ),
            (
                "freq_hz,magnitude\n-1,1\n2,1\n",
                "t.csv line 2: freq_hz -1 is negative",
            ),
            (
                "freq_hz,magnitude\n1,-0.5\n2,1\n",
                "t.csv line 2: magnitude -0.5 is negative",
            ),
            (
                "freq_hz,magnitude\n1,1\n2,abc\n",
                "t.csv line 3: magnitude `abc` is not a number",
            ),
            (
                "freq_hz,magnitude\n1,1\n2,NaN\n",
                "t.csv line 3: magnitude `NaN`: expected a finite",
            ),
            (
                "freq_hz,magnitude\n1,1\n2\n",
                "t.csv line 3: 1 fields: expected 2",
            ),
            (
                "freq_hz,magnitude\n1,1\n",
                "t.csv: 1 data rows: expected at least 2",
            ),
        ];
        for (text, want) in cases {
            let e = Curve::parse(text, "t.csv").unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}: {e}");
        }
    }
}
