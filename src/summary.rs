//! A description of a loaded dataset for people (`coordinator inspect`):
//! who and what was measured, how long, how strong, and what is clipped.

use crate::dataset::{Dataset, Excitation};
use crate::preprocess::align::detect_onset;
use crate::preprocess::clip::{count_clipped, ClipOptions, ClipWarning};
use serde::Serialize;
use serde_json::Value;

/// Smallest and largest of a quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Span {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// One subject and how many trials it has.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubjectSummary {
    /// Subject id.
    pub id: String,
    /// Body mass, kg.
    pub mass_kg: f64,
    /// Number of trials of this subject.
    pub trials: usize,
}

/// One trial.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialSummary {
    /// Subject id.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// The trial's file, relative to the dataset directory.
    pub file: String,
    /// Samples per channel.
    pub samples: usize,
    /// Record length `samples / sample_rate_hz`, s.
    pub duration_s: f64,
    /// Clipped samples over all channels of the trial.
    pub clipped_samples: usize,
    /// Event onset on the input channel, s from the trial's first sample
    /// ([`detect_onset`]); `None` when no event stands out.
    pub onset_s: Option<f64>,
}

/// One channel over all trials.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelSummary {
    /// Channel name.
    pub name: String,
    /// Root mean square over every sample of every trial as stored (a
    /// sensor bias is included), m/s².
    pub rms: f64,
    /// Largest absolute sample, m/s².
    pub peak: f64,
    /// Clipped samples over all trials.
    pub clipped_samples: usize,
}

/// What [`summary`] reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The manifest's `name`.
    pub name: String,
    /// The manifest's `description`.
    pub description: Option<String>,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// The input channel.
    pub input: String,
    /// What excited the vehicle.
    pub excitation: Excitation,
    /// The filter already applied, `None` for raw recordings.
    pub filtered: Option<Value>,
    /// Subjects in manifest order.
    pub subjects: Vec<SubjectSummary>,
    /// Trials in manifest order.
    pub trials: Vec<TrialSummary>,
    /// Shortest and longest trial, s.
    pub duration_s: Span,
    /// Channels in manifest order.
    pub channels: Vec<ChannelSummary>,
    /// Every (trial, channel) with clipped samples, trial-major.
    pub clip_warnings: Vec<ClipWarning>,
}

/// Describes `ds`; clipping is detected with [`ClipOptions::default`] (the
/// sensor's range is not in the format, so it is inferred).
pub fn summary(ds: &Dataset) -> Summary {
    let m = &ds.manifest;
    let fs = m.sample_rate_hz;
    let clips = count_clipped(ds, &ClipOptions::default());
    let nch = m.channels.len();
    let mut clipped = vec![vec![0usize; nch]; ds.trials.len()];
    for c in &clips {
        clipped[c.trial_index][c.channel_index] = c.samples;
    }

    let input = m.channels.iter().position(|c| *c == m.input);
    let trials: Vec<TrialSummary> = m
        .trials
        .iter()
        .zip(&ds.trials)
        .enumerate()
        .map(|(t, (entry, trial))| TrialSummary {
            subject: entry.subject.clone(),
            trial: entry.trial,
            file: entry.file.clone(),
            samples: trial.len(),
            duration_s: trial.len() as f64 / fs,
            clipped_samples: clipped[t].iter().sum(),
            onset_s: input
                .and_then(|c| detect_onset(&trial.channels[c], fs))
                .map(|i| i as f64 / fs),
        })
        .collect();
    let duration_s = trials.iter().fold(
        Span {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        },
        |s, t| Span {
            min: s.min.min(t.duration_s),
            max: s.max.max(t.duration_s),
        },
    );
    let channels = m
        .channels
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let samples = ds.trials.iter().filter_map(|t| t.channels.get(c)).flatten();
            let (n, sum_sq, peak) = samples.fold((0usize, 0.0f64, 0.0f64), |(n, s, p), &x| {
                (n + 1, s + x * x, p.max(x.abs()))
            });
            ChannelSummary {
                name: name.clone(),
                rms: if n == 0 {
                    0.0
                } else {
                    (sum_sq / n as f64).sqrt()
                },
                peak,
                clipped_samples: clipped.iter().map(|row| row[c]).sum(),
            }
        })
        .collect();
    let subjects = m
        .subjects
        .iter()
        .map(|s| SubjectSummary {
            id: s.id.clone(),
            mass_kg: s.mass_kg,
            trials: m.trials.iter().filter(|t| t.subject == s.id).count(),
        })
        .collect();
    Summary {
        name: m.name.clone(),
        description: m.description.clone(),
        sample_rate_hz: fs,
        input: m.input.clone(),
        excitation: m.excitation.clone(),
        filtered: m.filtered.clone(),
        subjects,
        trials,
        duration_s,
        channels,
        clip_warnings: clips.iter().filter_map(|c| c.warning()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Manifest, Trial};

    fn dataset() -> Dataset {
        let manifest: Manifest = serde_json::from_str(
            r#"{"format": "wbv-dataset/1", "name": "t", "sample_rate_hz": 4.0,
                "units": "m/s^2", "input": "seat", "channels": ["seat", "head"],
                "excitation": {"kind": "sine"}, "filtered": null,
                "subjects": [{"id": "A", "mass_kg": 70.0}, {"id": "B", "mass_kg": 80.0}],
                "trials": [{"subject": "A", "trial": 1, "file": "a.csv"},
                           {"subject": "A", "trial": 2, "file": "b.csv"}]}"#,
        )
        .unwrap();
        let trial = |n: u32, seat: Vec<f64>, head: Vec<f64>| Trial {
            subject: "A".into(),
            trial: n,
            t0_s: 0.0,
            channels: vec![seat, head],
        };
        Dataset {
            manifest,
            trials: vec![
                trial(1, vec![3.0, -4.0], vec![0.0, 1.0]),
                // The head sits at -2 for 4 samples: a rail.
                trial(2, vec![0.0; 6], vec![1.0, -2.0, -2.0, -2.0, -2.0, 0.5]),
            ],
        }
    }

    #[test]
    fn summary_counts_and_levels() {
        let s = summary(&dataset());
        assert_eq!(s.subjects[0].trials, 2);
        assert_eq!(s.subjects[1].trials, 0);
        assert_eq!(s.duration_s, Span { min: 0.5, max: 1.5 });
        assert_eq!(s.trials[1].samples, 6);
        // seat: sqrt((9 + 16) / 8); head: sqrt((0 + 1 + 1 + 4 * 4 + 0.25) / 8).
        assert_eq!(s.channels[0].rms, (25.0f64 / 8.0).sqrt());
        assert_eq!(s.channels[0].peak, 4.0);
        assert_eq!(s.channels[1].rms, (18.25f64 / 8.0).sqrt());
        assert_eq!(s.channels[1].peak, 2.0);
        assert_eq!(s.channels[0].clipped_samples, 0);
        assert_eq!(s.channels[1].clipped_samples, 4);
        assert_eq!(
            (s.trials[0].clipped_samples, s.trials[1].clipped_samples),
            (0, 4)
        );
        assert_eq!(s.clip_warnings.len(), 1);
        assert_eq!(
            (
                s.clip_warnings[0].trial,
                s.clip_warnings[0].channel.as_str()
            ),
            (2, "head")
        );
    }
}
