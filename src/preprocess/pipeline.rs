//! The preprocessing entry point: a [`Dataset`] in, aligned filtered trials
//! and their averages (the fit targets) out.
//!
//! Per trial, in manifest order:
//! 1. every channel is low-pass filtered zero-phase (skipped when the
//!    manifest's `filtered` says it already was, or when no filter is set);
//! 2. the onset is detected on the filtered input channel
//!    ([`align::detect_onset_filtered`]);
//! 3. each channel's bias is the mean of its *raw* samples before
//!    `onset - guard` and is subtracted from the filtered channel, which
//!    equals filtering the bias-removed record because the filter is linear
//!    with unit DC gain and maps a constant to itself;
//! 4. the onset is refined by cross-correlation with the average of the
//!    input channel ([`align::refine_by_xcorr`]; on by default, can be off);
//! 5. all trials are cropped to `[onset - pre, onset + post]`.
//!
//! Then per-subject (its trials) and population (all trials) averages.

use super::align::{self, OnsetOptions};
use super::average::{average, Average};
use super::bias::pre_event_mean;
use super::PreprocessError;
use crate::dataset::Dataset;
use crate::dsp::ButterworthSpec;
use serde_json::Value;

/// What [`preprocess`] does.
#[derive(Clone, Debug, PartialEq)]
pub struct PreprocessOptions {
    /// Subtract each channel's pre-event mean.
    pub remove_bias: bool,
    /// Zero-phase low-pass; `None` = no filtering. Ignored (not applied)
    /// when the manifest's `filtered` is not null.
    pub filter: Option<ButterworthSpec>,
    /// Threshold onset detector.
    pub onset: OnsetOptions,
    /// Samples excluded from the bias window just before the onset, seconds
    /// (the zero-phase filter moves the detected onset earlier than the raw
    /// event starts).
    pub bias_guard_s: f64,
    /// Window before the onset, seconds; `None` = the longest every trial
    /// allows.
    pub pre_s: Option<f64>,
    /// Window after the onset, seconds; `None` = the longest every trial
    /// allows.
    pub post_s: Option<f64>,
    /// Refine each onset by cross-correlation with the input channel's
    /// average within this many seconds either way; `None` = the threshold
    /// onset only. Default 20 ms: on real floor noise (tests/
    /// preprocess_real_noise.rs) threshold onsets scatter over ~10 samples
    /// at 500 Hz, refined ones over ~3.
    pub xcorr_max_lag_s: Option<f64>,
}

impl Default for PreprocessOptions {
    /// Bias removal, the bump study's 2nd-order 15 Hz filter, threshold
    /// onsets refined by cross-correlation within 20 ms, 20 ms bias guard,
    /// the longest common window.
    fn default() -> Self {
        PreprocessOptions {
            remove_bias: true,
            filter: Some(ButterworthSpec::default()),
            onset: OnsetOptions::default(),
            bias_guard_s: 0.02,
            pre_s: None,
            post_s: None,
            xcorr_max_lag_s: Some(0.02),
        }
    }
}

/// A step [`preprocess`] applied, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Zero-phase Butterworth low-pass.
    Filtered(ButterworthSpec),
    /// Not filtered: the manifest says the data already were (its `filtered` value).
    FilterSkipped(Value),
    /// Onsets by the robust threshold.
    OnsetThreshold(OnsetOptions),
    /// Per-channel pre-event means subtracted.
    BiasRemoved,
    /// Onsets refined by cross-correlation within this many samples.
    OnsetXcorr {
        /// Largest shift tried, samples.
        max_lag: usize,
    },
    /// Cropped to the common window.
    Cropped {
        /// Samples before the onset.
        pre: usize,
        /// Samples after the onset.
        post: usize,
    },
}

/// One trial after preprocessing.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignedTrial {
    /// Subject id.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// Onset, as a sample index of the original record.
    pub onset: usize,
    /// Bias removed per channel (all 0 when bias removal is off).
    pub bias: Vec<f64>,
    /// Cropped channels, channel-major, manifest order; onset at index `pre`.
    pub channels: Vec<Vec<f64>>,
}

/// The average of one subject's trials.
#[derive(Clone, Debug, PartialEq)]
pub struct SubjectAverage {
    /// Subject id.
    pub subject: String,
    /// Statistics over the subject's trials.
    pub average: Average,
}

/// Everything the fit needs from a dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Preprocessed {
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Channel names, manifest order.
    pub channels: Vec<String>,
    /// Index of the input channel in `channels`.
    pub input: usize,
    /// Time of each window sample relative to the onset, seconds.
    pub time_s: Vec<f64>,
    /// Index of the onset in the window.
    pub pre: usize,
    /// Aligned trials, manifest order.
    pub trials: Vec<AlignedTrial>,
    /// Per-subject averages, manifest subject order (subjects without trials omitted).
    pub subjects: Vec<SubjectAverage>,
    /// Average over all trials.
    pub population: Average,
    /// What was applied, in order.
    pub steps: Vec<Step>,
}

/// A filtered, bias-removed full-length trial before cropping.
struct Conditioned {
    onset: usize,
    bias: Vec<f64>,
    channels: Vec<Vec<f64>>,
}

/// Preprocesses `data` (see the module doc for the order of the steps).
pub fn preprocess(
    data: &Dataset,
    opts: &PreprocessOptions,
) -> Result<Preprocessed, PreprocessError> {
    let m = &data.manifest;
    let fs = m.sample_rate_hz;
    let input = m
        .channels
        .iter()
        .position(|c| *c == m.input)
        .ok_or_else(|| PreprocessError::UnknownInput {
            input: m.input.clone(),
            channels: m.channels.clone(),
        })?;
    if data.trials.is_empty() {
        return Err(PreprocessError::NoTrials);
    }
    let seconds = |what: &str, s: f64| -> Result<usize, PreprocessError> {
        if s.is_finite() && s >= 0.0 {
            Ok((s * fs).round() as usize)
        } else {
            Err(PreprocessError::BadOption(format!(
                "{what} must be finite and >= 0 s, got {s}"
            )))
        }
    };
    let guard = seconds("bias_guard_s", opts.bias_guard_s)?;

    let mut steps = Vec::new();
    let filter = match (&m.filtered, opts.filter) {
        (Some(done), _) if !done.is_null() => {
            steps.push(Step::FilterSkipped(done.clone()));
            None
        }
        (_, Some(spec)) => {
            steps.push(Step::Filtered(spec));
            Some(spec.design(fs).map_err(PreprocessError::FilterDesign)?)
        }
        (_, None) => None,
    };
    steps.push(Step::OnsetThreshold(opts.onset));
    if opts.remove_bias {
        steps.push(Step::BiasRemoved);
    }

    let mut work = Vec::new();
    let mut conditioned = Vec::with_capacity(data.trials.len());
    for t in &data.trials {
        let name = || (t.subject.clone(), t.trial);
        if t.channels.len() != m.channels.len() {
            return Err(PreprocessError::ChannelCount {
                subject: t.subject.clone(),
                trial: t.trial,
                expected: m.channels.len(),
                found: t.channels.len(),
            });
        }
        let len = t.channels[input].len();
        if let Some((c, ch)) = t
            .channels
            .iter()
            .enumerate()
            .find(|(_, ch)| ch.len() != len)
        {
            return Err(PreprocessError::RaggedChannels {
                subject: t.subject.clone(),
                trial: t.trial,
                channel: m.channels[c].clone(),
                expected: len,
                found: ch.len(),
            });
        }
        let mut channels = t.channels.clone();
        if let Some(f) = &filter {
            for ch in &mut channels {
                f.filtfilt_inplace(ch, &mut work).map_err(|source| {
                    let (subject, trial) = name();
                    PreprocessError::Filter {
                        subject,
                        trial,
                        source,
                    }
                })?;
            }
        }
        let onset =
            align::detect_onset_filtered(&channels[input], fs, &opts.onset).ok_or_else(|| {
                let (subject, trial) = name();
                PreprocessError::NoOnset {
                    subject,
                    trial,
                    input: m.input.clone(),
                }
            })?;
        let mut bias = vec![0.0; channels.len()];
        if opts.remove_bias {
            let end = onset.saturating_sub(guard);
            for ((b, raw), ch) in bias.iter_mut().zip(&t.channels).zip(&mut channels) {
                *b = pre_event_mean(raw, end).ok_or_else(|| {
                    let (subject, trial) = name();
                    PreprocessError::NoPreEventWindow {
                        subject,
                        trial,
                        onset,
                        guard,
                    }
                })?;
                ch.iter_mut().for_each(|v| *v -= *b);
            }
        }
        conditioned.push(Conditioned {
            onset,
            bias,
            channels,
        });
    }

    let window = |cond: &[Conditioned]| -> Result<(usize, usize), PreprocessError> {
        let pre = match opts.pre_s {
            Some(s) => seconds("pre_s", s)?,
            None => cond.iter().map(|c| c.onset).min().unwrap_or(0),
        };
        let post = match opts.post_s {
            Some(s) => seconds("post_s", s)?,
            None => cond
                .iter()
                .map(|c| c.channels[input].len() - 1 - c.onset)
                .min()
                .unwrap_or(0),
        };
        Ok((pre, post))
    };
    let mut bounds = window(&conditioned)?;
    if let Some(lag_s) = opts.xcorr_max_lag_s {
        let max_lag = seconds("xcorr_max_lag_s", lag_s)?;
        let template = crop_all(data, &conditioned, bounds)?;
        let avg = average(template.iter().map(|t| t.channels.as_slice()))?;
        for c in &mut conditioned {
            if let Some(o) = align::refine_by_xcorr(
                &c.channels[input],
                c.onset,
                &avg.channels[input].mean,
                bounds.0,
                max_lag,
            ) {
                c.onset = o;
            }
        }
        steps.push(Step::OnsetXcorr { max_lag });
        bounds = window(&conditioned)?;
    }
    let trials = crop_all(data, &conditioned, bounds)?;
    steps.push(Step::Cropped {
        pre: bounds.0,
        post: bounds.1,
    });

    let subjects = m
        .subjects
        .iter()
        .filter_map(|s| {
            let mine: Vec<&[Vec<f64>]> = trials
                .iter()
                .filter(|t| t.subject == s.id)
                .map(|t| t.channels.as_slice())
                .collect();
            (!mine.is_empty()).then(|| {
                average(mine).map(|average| SubjectAverage {
                    subject: s.id.clone(),
                    average,
                })
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let population = average(trials.iter().map(|t| t.channels.as_slice()))?;
    let pre = bounds.0;
    let time_s = (0..=bounds.0 + bounds.1)
        .map(|i| (i as f64 - pre as f64) / fs)
        .collect();
    Ok(Preprocessed {
        fs_hz: fs,
        channels: m.channels.clone(),
        input,
        time_s,
        pre,
        trials,
        subjects,
        population,
        steps,
    })
}

/// Crops every conditioned trial to `[onset - pre, onset + post]`.
fn crop_all(
    data: &Dataset,
    cond: &[Conditioned],
    (pre, post): (usize, usize),
) -> Result<Vec<AlignedTrial>, PreprocessError> {
    data.trials
        .iter()
        .zip(cond)
        .map(|(t, c)| {
            let channels = c
                .channels
                .iter()
                .map(|ch| align::crop(ch, c.onset, pre, post).map(<[f64]>::to_vec))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| PreprocessError::TrialTooShort {
                    subject: t.subject.clone(),
                    trial: t.trial,
                    onset: c.onset,
                    pre,
                    post,
                    len: c.channels[0].len(),
                })?;
            Ok(AlignedTrial {
                subject: t.subject.clone(),
                trial: t.trial,
                onset: c.onset,
                bias: c.bias.clone(),
                channels,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Manifest, Trial};
    use serde_json::json;

    const FS: f64 = 1000.0;

    fn bump(n: usize, at: usize, amp: f64) -> f64 {
        if n >= at && n < at + 100 {
            amp * (std::f64::consts::PI * (n - at) as f64 / 100.0).sin()
        } else {
            0.0
        }
    }

    /// Two subjects x three trials; seat bump at `800 + jitter`, head = half
    /// the bump 20 samples later; per-trial sensor biases.
    fn dataset(filtered: Value, noise: f64) -> Dataset {
        let manifest: Manifest = serde_json::from_value(json!({
            "format": "wbv-dataset/1", "name": "t", "sample_rate_hz": FS, "units": "m/s^2",
            "input": "seat", "channels": ["seat", "head"],
            "excitation": {"kind": "speed-bump"}, "filtered": filtered,
            "subjects": [{"id": "S01", "mass_kg": 70.0}, {"id": "S02", "mass_kg": 80.0}],
            "trials": (0..6).map(|i| json!({"subject": if i < 3 {"S01"} else {"S02"},
                "trial": i % 3 + 1, "file": format!("t{i}.csv")})).collect::<Vec<_>>(),
        }))
        .unwrap();
        let trials = (0..6)
            .map(|i| {
                let at = 800 + JITTER[i];
                let len = 2500 + 37 * i;
                let wobble = |n: usize| noise * ((n * n + 7 * i) % 101) as f64 / 50.0 - noise;
                Trial {
                    subject: manifest.trials[i].subject.clone(),
                    trial: manifest.trials[i].trial,
                    t0_s: 0.0,
                    channels: vec![
                        (0..len)
                            .map(|n| 0.1 * i as f64 + bump(n, at, 2.0) + wobble(n))
                            .collect(),
                        (0..len)
                            .map(|n| -0.3 + bump(n, at + 20, 1.0) + wobble(n + 3))
                            .collect(),
                    ],
                }
            })
            .collect();
        Dataset { manifest, trials }
    }

    const JITTER: [usize; 6] = [0, 13, 40, 7, 55, 21];

    #[test]
    fn aligns_removes_bias_and_averages() {
        let p = preprocess(&dataset(Value::Null, 0.0), &PreprocessOptions::default()).unwrap();
        assert!(matches!(p.steps[0], Step::Filtered(_)));
        assert!(p.steps.contains(&Step::BiasRemoved));
        for (t, j) in p.trials.iter().zip(JITTER) {
            assert_eq!(t.onset - p.trials[0].onset, j, "trial {}", t.trial);
            assert!((t.bias[1] + 0.3).abs() < 1e-12);
        }
        // Identical shapes after alignment: the scatter is rounding noise.
        let head = &p.population.channels[1];
        assert!(
            head.sd.iter().all(|s| *s < 1e-9),
            "max sd {:?}",
            head.sd.iter().cloned().fold(0.0, f64::max)
        );
        assert_eq!(p.time_s[p.pre], 0.0);
        assert_eq!(p.time_s.len(), p.trials[0].channels[0].len());
        // Longest common window: the earliest onset before, the shortest tail after.
        assert_eq!(p.pre, p.trials[0].onset);
        assert_eq!(p.subjects.len(), 2);
        assert_eq!(p.subjects[1].average.n_trials, 3);
        // The head peak (half the seat bump, low-passed) is 20 ms after onset.
        let (imax, _) =
            head.mean
                .iter()
                .enumerate()
                .fold((0, 0.0), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
        let t_peak = p.time_s[imax];
        assert!((0.06..0.08).contains(&t_peak), "head peak at {t_peak} s");
    }

    #[test]
    fn already_filtered_data_are_not_filtered_again() {
        let done = json!({"kind": "butterworth-lowpass", "order": 2, "cutoff_hz": 15.0, "zero_phase": true});
        let opts = PreprocessOptions {
            pre_s: Some(0.1),
            post_s: Some(0.5),
            ..PreprocessOptions::default()
        };
        let data = dataset(done.clone(), 0.0);
        let p = preprocess(&data, &opts).unwrap();
        assert_eq!(p.steps[0], Step::FilterSkipped(done));
        // Raw samples minus the bias, untouched otherwise.
        let t = &p.trials[2];
        let raw = &data.trials[2].channels[0];
        assert_eq!(t.channels[0][0], raw[t.onset - 100] - t.bias[0]);
        assert_eq!(t.channels[0].len(), 601);
    }

    #[test]
    fn xcorr_refinement_recovers_the_jitter_in_noise() {
        let opts = PreprocessOptions {
            xcorr_max_lag_s: Some(0.03),
            ..PreprocessOptions::default()
        };
        let p = preprocess(&dataset(Value::Null, 0.05), &opts).unwrap();
        assert!(p.steps.contains(&Step::OnsetXcorr { max_lag: 30 }));
        for (t, j) in p.trials.iter().zip(JITTER) {
            let d = t.onset as i64 - p.trials[0].onset as i64;
            assert!(
                (d - j as i64).abs() <= 1,
                "trial {}: shift {d}, jitter {j}",
                t.trial
            );
        }
    }

    #[test]
    fn errors_name_the_trial() {
        let mut data = dataset(Value::Null, 0.0);
        data.trials[4].channels[0].iter_mut().for_each(|v| *v = 0.0);
        let Err(e) = preprocess(&data, &PreprocessOptions::default()) else {
            panic!("a flat input must not give an onset");
        };
        assert_eq!(
            e.to_string(),
            "subject S02 trial 2: no event onset found on input channel \"seat\""
        );

        let data = dataset(Value::Null, 0.0);
        let opts = PreprocessOptions {
            post_s: Some(1.71),
            ..PreprocessOptions::default()
        };
        // Trial S01/1 has the shortest tail after its onset (2500 - 1 - 794).
        let Err(e) = preprocess(&data, &opts) else {
            panic!("a 1.71 s tail does not fit trial S01/1");
        };
        assert!(
            matches!(e, PreprocessError::TrialTooShort { ref subject, trial: 1, .. } if subject == "S01"),
            "{e}"
        );

        let mut data = dataset(Value::Null, 0.0);
        data.manifest.input = "floor".into();
        assert!(matches!(
            preprocess(&data, &PreprocessOptions::default()),
            Err(PreprocessError::UnknownInput { .. })
        ));

        let mut data = dataset(Value::Null, 0.0);
        data.trials[1].channels[1].truncate(5);
        assert!(matches!(
            preprocess(&data, &PreprocessOptions::default()),
            Err(PreprocessError::RaggedChannels {
                trial: 2,
                found: 5,
                ..
            })
        ));
    }
}
