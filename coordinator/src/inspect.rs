//! `coordinator inspect`: read a `wbv-dataset/1` directory
//! (`shared/DATASET_FORMAT.md`), report the first violation, or describe it
//! as a table or JSON.

use anyhow::Context;
use biodyn::dataset;
use biodyn::summary::{summary, Summary};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `coordinator inspect`.
#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// The dataset directory (holding manifest.json).
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// Print the summary as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Exit 0 with the summary on stdout, or 1 with the violation (file, line,
/// what was expected) on stderr.
pub fn run(args: &InspectArgs) -> anyhow::Result<ExitCode> {
    let ds = match dataset::read(&args.dataset) {
        Ok(ds) => ds,
        Err(e) => {
            eprintln!("error: invalid dataset: {e}");
            return Ok(ExitCode::FAILURE);
        }
    };
    let summary = summary(&ds);
    let text = if args.json {
        serde_json::to_string_pretty(&summary).context("serialising the summary")? + "\n"
    } else {
        table(&summary)
    };
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .context("writing to stdout")?;
    Ok(ExitCode::SUCCESS)
}

fn table(s: &Summary) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    // Writing to a String cannot fail.
    let mut line = |text: String| {
        let _ = writeln!(out, "{text}");
    };
    line(format!("dataset      {}", s.name));
    if let Some(d) = &s.description {
        line(format!("description  {d}"));
    }
    let extra: Vec<String> = s
        .excitation
        .fields
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    line(
        format!("excitation   {} {}", s.excitation.kind, extra.join(" "))
            .trim_end()
            .to_string(),
    );
    line(format!("sample rate  {} Hz", s.sample_rate_hz));
    line(format!("input        {}", s.input));
    line(format!(
        "filtered     {}",
        s.filtered
            .as_ref()
            .map_or("no (raw)".to_string(), |f| f.to_string())
    ));
    let subjects: Vec<String> = s
        .subjects
        .iter()
        .map(|x| format!("{} ({} kg, {} trials)", x.id, x.mass_kg, x.trials))
        .collect();
    line(format!(
        "subjects     {}: {}",
        s.subjects.len(),
        subjects.join(", ")
    ));
    line(format!(
        "trials       {}, {:.3}-{:.3} s long",
        s.trials.len(),
        s.duration_s.min,
        s.duration_s.max
    ));
    let onsets: Vec<f64> = s.trials.iter().filter_map(|t| t.onset_s).collect();
    if onsets.is_empty() {
        line("onsets       none found on the input channel".to_string());
    } else {
        let (lo, hi) = onsets
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        line(format!(
            "onsets       {} of {} trials, at {lo:.3}-{hi:.3} s",
            onsets.len(),
            s.trials.len()
        ));
    }
    for t in s.trials.iter().filter(|t| t.onset_s.is_none()) {
        line(format!(
            "warning: no event onset found in {} trial {} ({})",
            t.subject, t.trial, t.file
        ));
    }
    line(String::new());
    let width = s
        .channels
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(0)
        .max(7);
    line(format!(
        "{:<width$}  {:>12}  {:>12}  {:>8}",
        "channel", "rms [m/s^2]", "peak [m/s^2]", "clipped"
    ));
    for c in &s.channels {
        line(format!(
            "{:<width$}  {:>12.4}  {:>12.4}  {:>8}",
            c.name, c.rms, c.peak, c.clipped_samples
        ));
    }
    if !s.clip_warnings.is_empty() {
        line(String::new());
        for w in &s.clip_warnings {
            line(format!("warning: {w}"));
        }
    }
    out
}
