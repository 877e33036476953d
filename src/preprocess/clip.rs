//! Clipped samples: stretches where a sensor sat at the end of its range.
//!
//! `shared/DATASET_FORMAT.md` allows a raw recording to be clipped at the
//! sensor's range; `shared/EFFECTS.md` lists clipping among the signatures
//! of seat separation. Clipped samples are not the body's response, so they
//! are counted and reported before anything is fitted to them.

use crate::dataset::{Dataset, Trial};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt;

/// How to recognise the sensor's range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipOptions {
    /// The sensor's range in m/s² (> 0), when known: every sample with
    /// `|x| >= range - tolerance` is clipped. When `None` the range is
    /// inferred per channel and sign (see [`clipped_runs`]).
    pub range: Option<f64>,
    /// How close to the range (or to the inferred extreme) a sample must be,
    /// m/s² (small compared with the range).
    pub tolerance: f64,
    /// With an inferred range: the shortest run of samples at the extreme
    /// that proves a rail rather than a peak.
    pub min_run: usize,
}

impl Default for ClipOptions {
    /// Range unknown, exact equality, runs of at least 4 samples: a smooth
    /// peak of a 1 m/s², 1 Hz motion at 1 kHz written with 4 decimals
    /// already repeats its top value 3 times.
    fn default() -> Self {
        ClipOptions {
            range: None,
            tolerance: 0.0,
            min_run: 4,
        }
    }
}

/// A run of consecutive clipped samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct ClipRun {
    /// Index of the first clipped sample.
    pub start: usize,
    /// Number of samples in the run (>= 1).
    pub len: usize,
}

/// Runs of consecutive samples where `clipped` holds, in order.
fn runs_where(x: &[f64], clipped: impl Fn(f64) -> bool) -> Vec<ClipRun> {
    let mut runs = Vec::new();
    let mut start = None;
    for (i, &v) in x.iter().enumerate() {
        match (clipped(v), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push(ClipRun {
                    start: s,
                    len: i - s,
                });
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push(ClipRun {
            start: s,
            len: x.len() - s,
        });
    }
    runs
}

/// The clipped runs of one channel, in order.
///
/// With a known range: samples with `|x| >= range - tolerance`. Without one,
/// each sign is tested on its own (a sensor bias makes the rails look
/// asymmetric): the largest positive value is a rail when at least
/// `min_run` consecutive samples lie within `tolerance` of it, and then
/// every sample that close to it is clipped; likewise the most negative
/// value. A rail must lie on its side of zero, so a dead channel reading
/// exactly 0 is not clipped. Non-finite samples are never clipped.
pub fn clipped_runs(x: &[f64], opts: &ClipOptions) -> Vec<ClipRun> {
    if let Some(range) = opts.range {
        let level = range - opts.tolerance;
        return runs_where(x, |v| v.abs() >= level);
    }
    let finite = x.iter().copied().filter(|v| v.is_finite());
    let hi = finite.clone().fold(f64::NEG_INFINITY, f64::max);
    let lo = finite.fold(f64::INFINITY, f64::min);
    let rail = |at: &dyn Fn(f64) -> bool| runs_where(x, at).iter().any(|r| r.len >= opts.min_run);
    let at_hi = |v: f64| v >= hi - opts.tolerance;
    let at_lo = |v: f64| v <= lo + opts.tolerance;
    let hi_rail = hi > 0.0 && rail(&at_hi);
    let lo_rail = lo < 0.0 && rail(&at_lo);
    runs_where(x, |v| (hi_rail && at_hi(v)) || (lo_rail && at_lo(v)))
}

/// Clipped samples of one (trial, channel).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ClipCount {
    /// Index of the trial in the dataset.
    pub trial_index: usize,
    /// Subject id of the trial.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// Index of the channel in the manifest.
    pub channel_index: usize,
    /// Channel name.
    pub channel: String,
    /// Number of clipped samples.
    pub samples: usize,
    /// Number of runs they form.
    pub runs: usize,
}

impl ClipCount {
    /// The warning to show for this (trial, channel), if any sample is clipped.
    pub fn warning(&self) -> Option<ClipWarning> {
        (self.samples > 0).then(|| ClipWarning {
            subject: self.subject.clone(),
            trial: self.trial,
            channel: self.channel.clone(),
            samples: self.samples,
            runs: self.runs,
        })
    }
}

/// A (trial, channel) with clipped samples; `Display` is the message.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ClipWarning {
    /// Subject id of the trial.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// Channel name.
    pub channel: String,
    /// Number of clipped samples (> 0).
    pub samples: usize,
    /// Number of runs they form.
    pub runs: usize,
}

impl fmt::Display for ClipWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "subject {} trial {} channel `{}`: {} samples in {} runs at the sensor's range (clipped)",
            self.subject, self.trial, self.channel, self.samples, self.runs
        )
    }
}

/// Clipped-sample counts of every (trial, channel) of `ds`, trial-major in
/// dataset order, channels in manifest order (the trials counted in
/// parallel).
pub fn count_clipped(ds: &Dataset, opts: &ClipOptions) -> Vec<ClipCount> {
    ds.trials
        .par_iter()
        .enumerate()
        .flat_map_iter(|(trial_index, t)| {
            count_clipped_trial(&ds.manifest.channels, trial_index, t, opts)
        })
        .collect()
}

/// Clipped-sample counts of each channel (named `channels`) of trial
/// `trial_index`, `t` (a dataset read trial by trial).
pub fn count_clipped_trial(
    channels: &[String],
    trial_index: usize,
    t: &Trial,
    opts: &ClipOptions,
) -> Vec<ClipCount> {
    channels
        .iter()
        .zip(&t.channels)
        .enumerate()
        .map(|(channel_index, (name, x))| {
            let runs = clipped_runs(x, opts);
            ClipCount {
                trial_index,
                subject: t.subject.clone(),
                trial: t.trial,
                channel_index,
                channel: name.clone(),
                samples: runs.iter().map(|r| r.len).sum(),
                runs: runs.len(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 Hz sine of amplitude 3 at 1 kHz, 1 s.
    fn sine() -> Vec<f64> {
        (0..1000)
            .map(|n| 3.0 * (2.0 * std::f64::consts::PI * 2.0 * n as f64 / 1000.0).sin())
            .collect()
    }

    /// Counts by direct comparison, independent of the run logic.
    fn count_at_or_above(x: &[f64], level: f64) -> usize {
        x.iter().filter(|v| v.abs() >= level).count()
    }

    #[test]
    fn clean_sine_has_no_clipping_when_range_is_inferred() {
        assert!(clipped_runs(&sine(), &ClipOptions::default()).is_empty());
    }

    #[test]
    fn known_range_counts_every_sample_at_the_rail() {
        let x: Vec<f64> = sine().into_iter().map(|v| v.clamp(-2.5, 2.5)).collect();
        let opts = ClipOptions {
            range: Some(2.5),
            ..ClipOptions::default()
        };
        let runs = clipped_runs(&x, &opts);
        // Two positive and two negative half-waves in 1 s.
        assert_eq!(runs.len(), 4);
        let total: usize = runs.iter().map(|r| r.len).sum();
        assert_eq!(total, count_at_or_above(&x, 2.5));
        // 3 sin(θ) >= 2.5 for θ in [asin(5/6), π - asin(5/6)]: a fraction
        // (π - 2 asin(5/6)) / (2π) of each period, on both signs.
        let expected = 2.0 * 1000.0 * (std::f64::consts::PI - 2.0 * (5.0f64 / 6.0).asin())
            / (2.0 * std::f64::consts::PI);
        assert!(
            (total as f64 - expected).abs() <= 4.0,
            "{total} vs {expected}"
        );
    }

    #[test]
    fn inferred_range_finds_asymmetric_rails() {
        // Bias +0.3 before clipping at ±3: only the positive rail is hit.
        let x: Vec<f64> = sine()
            .into_iter()
            .map(|v| (v + 0.3).clamp(-3.0, 3.0))
            .collect();
        let runs = clipped_runs(&x, &ClipOptions::default());
        assert_eq!(runs.len(), 2);
        let total: usize = runs.iter().map(|r| r.len).sum();
        assert_eq!(total, x.iter().filter(|&&v| v == 3.0).count());
        assert!(runs
            .iter()
            .all(|r| x[r.start..r.start + r.len].iter().all(|&v| v == 3.0)));
    }

    #[test]
    fn inferred_range_needs_min_run() {
        let mut x = vec![0.0, 1.0, 2.0, 2.0, 2.0, 1.0, 0.0, -1.0];
        assert!(clipped_runs(&x, &ClipOptions::default()).is_empty());
        x[5] = 2.0;
        let runs = clipped_runs(&x, &ClipOptions::default());
        assert_eq!(runs, vec![ClipRun { start: 2, len: 4 }]);
    }

    #[test]
    fn tolerance_widens_the_rail() {
        let x = [0.0, 1.995, 2.0, 1.995, 2.0, 0.0];
        let opts = ClipOptions {
            tolerance: 0.01,
            ..ClipOptions::default()
        };
        assert_eq!(clipped_runs(&x, &opts), vec![ClipRun { start: 1, len: 4 }]);
    }

    #[test]
    fn dead_channel_is_not_clipped() {
        assert!(clipped_runs(&[0.0; 50], &ClipOptions::default()).is_empty());
    }

    #[test]
    fn run_at_end_is_closed() {
        let x = [0.0, -1.0, -4.0, -4.0, -4.0, -4.0];
        assert_eq!(
            clipped_runs(&x, &ClipOptions::default()),
            vec![ClipRun { start: 2, len: 4 }]
        );
    }

    #[test]
    fn warning_names_trial_and_channel() {
        let c = ClipCount {
            trial_index: 0,
            subject: "S02".into(),
            trial: 3,
            channel_index: 2,
            channel: "head".into(),
            samples: 12,
            runs: 2,
        };
        let w = c.warning().unwrap().to_string();
        assert!(w.contains("subject S02 trial 3 channel `head`"), "{w}");
        assert!(w.contains("12 samples in 2 runs"), "{w}");
        assert_eq!(
            ClipCount {
                samples: 0,
                runs: 0,
                ..c
            }
            .warning(),
            None
        );
    }
}
