//! The preprocessing entry point: a [`Dataset`] in, filtered trials (and,
//! for a transient excitation, their aligned averages: the fit targets) out.
//!
//! Per trial, in manifest order, every channel is low-pass filtered
//! zero-phase (skipped when the manifest's `filtered` says it already was,
//! or when no filter is set). Then the mode is chosen ([`super::mode`]).
//!
//! Transient excitation (one dominant event):
//! 1. the onset is detected on the filtered input channel
//!    ([`align::detect_onset_filtered`]);
//! 2. each channel's bias is the mean of its *raw* samples before
//!    `onset - guard` and is subtracted from the filtered channel, which
//!    equals filtering the bias-removed record because the filter is linear
//!    with unit DC gain and maps a constant to itself;
//! 3. the onset is refined by cross-correlation with the average of the
//!    input channel ([`align::refine_by_xcorr`]; on by default, can be off);
//! 4. all trials are cropped to `[onset - pre, onset + post]`;
//!
//! then per-subject (its trials) and population (all trials) averages.
//!
//! Continuous excitation (a ride, a sine, a sweep, random vibration): each
//! trial keeps its whole record less the filter's edge transient
//! ([`super::edge_samples`]) at both ends, and each channel's bias is the mean of
//! the kept record or, when stated ([`Bias::HighPass`]), whatever a
//! zero-phase high-pass removes (its edge transient cut as well). Trials
//! keep their own lengths; nothing is averaged.

use super::align;
use super::average::{average, Average};
use super::bias::{Bias, HIGHPASS_ORDER};
use super::header::{edge_samples, file_of, filtfilt, no_onset, Header, Setup, Step};
use super::mode::{self, Mode, ModeChoice};
use super::options::PreprocessOptions;
use super::PreprocessError;
use crate::dataset::{Dataset, Trial};
use crate::dsp::{Butterworth, ButterworthSpec};

/// One trial after preprocessing.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignedTrial {
    /// Subject id.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// Onset, as a sample index of the original record (continuous
    /// records: the first kept sample).
    pub onset: usize,
    /// Bias removed per channel (all 0 when bias removal is off).
    pub bias: Vec<f64>,
    /// Cropped channels, channel-major, manifest order; onset at index `pre`
    /// (continuous records: the kept record, its own length).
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
    /// Rate, channels, mode, window and steps.
    pub header: Header,
    /// Aligned trials (continuous: whole records), manifest order.
    pub trials: Vec<AlignedTrial>,
    /// Per-subject averages, manifest subject order (subjects without
    /// trials omitted; empty for continuous records).
    pub subjects: Vec<SubjectAverage>,
    /// Average over all trials (`None` for continuous records).
    pub population: Option<Average>,
}

/// A filtered, bias-removed full-length trial before cropping.
struct Conditioned {
    onset: usize,
    bias: Vec<f64>,
    channels: Vec<Vec<f64>>,
}

/// Subtracts each channel's bias.
pub(super) fn subtract(channels: &mut [Vec<f64>], bias: &[f64]) {
    for (ch, b) in channels.iter_mut().zip(bias) {
        ch.iter_mut().for_each(|v| *v -= *b);
    }
}

/// Preprocesses `data` (see the module doc for the order of the steps).
pub fn preprocess(
    data: &Dataset,
    opts: &PreprocessOptions,
) -> Result<Preprocessed, PreprocessError> {
    let m = &data.manifest;
    let setup = Setup::new(m, opts)?;
    if data.trials.is_empty() {
        return Err(PreprocessError::NoTrials);
    }
    let (fs, input) = (setup.fs, setup.input);
    let mut work = Vec::new();
    let mut filtered = Vec::with_capacity(data.trials.len());
    for (i, t) in data.trials.iter().enumerate() {
        filtered.push(setup.filtered(m, i, t, &mut work)?);
    }

    let mut choice = mode::choose(opts.align, &m.excitation.kind, || {
        filtered
            .iter()
            .all(|ch| mode::single_dominant_event(&ch[input], fs))
    });
    let onsets: Vec<Option<usize>> = match choice.mode {
        Mode::Transient => filtered
            .iter()
            .map(|ch| align::detect_onset_filtered(&ch[input], fs, &opts.onset))
            .collect(),
        Mode::Continuous => Vec::new(),
    };
    if let Some(i) = onsets.iter().position(Option::is_none) {
        choice = no_onset(opts, m, choice, &data.trials[i], i);
    }
    match choice.mode {
        Mode::Continuous => continuous(data, &setup, opts, filtered, choice),
        Mode::Transient => transient(data, &setup, opts, (filtered, onsets), choice),
    }
}

/// The transient branch of [`preprocess`]: the `filtered` trials with
/// their threshold `onsets` conditioned, aligned, cropped and averaged.
fn transient(
    data: &Dataset,
    setup: &Setup,
    opts: &PreprocessOptions,
    (filtered, onsets): (Vec<Vec<Vec<f64>>>, Vec<Option<usize>>),
    choice: ModeChoice,
) -> Result<Preprocessed, PreprocessError> {
    let m = &data.manifest;
    let input = setup.input;
    let mut steps = setup.transient_steps(opts, &choice)?;
    let mut conditioned = Vec::with_capacity(data.trials.len());
    for (i, ((t, mut channels), onset)) in data.trials.iter().zip(filtered).zip(onsets).enumerate()
    {
        let (onset, bias) = setup.onset_and_bias(m, i, t, onset, opts.remove_bias)?;
        subtract(&mut channels, &bias);
        conditioned.push(Conditioned {
            onset,
            bias,
            channels,
        });
    }

    let window = |cond: &[Conditioned]| {
        setup.window(
            opts,
            cond.iter().map(|c| (c.onset, c.channels[input].len())),
        )
    };
    let mut bounds = window(&conditioned)?;
    if let Some(max_lag) = setup.max_lag(opts)? {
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
    let subjects = subject_averages(data, &trials)?;
    let population = average(trials.iter().map(|t| t.channels.as_slice()))?;
    Ok(Preprocessed {
        header: setup.transient_header(m, choice, steps, bounds),
        trials,
        subjects,
        population: Some(population),
    })
}

/// The average of each subject's `trials`, manifest subject order
/// (subjects without trials omitted).
fn subject_averages(
    data: &Dataset,
    trials: &[AlignedTrial],
) -> Result<Vec<SubjectAverage>, PreprocessError> {
    data.manifest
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
        .collect()
}

/// The continuous branch of [`preprocess`]: filtered records, high-passed
/// if stated, cut by the longer of the filters' edges at each end, the
/// kept record's mean removed per channel unless high-passed (nothing
/// without bias removal).
fn continuous(
    data: &Dataset,
    setup: &Setup,
    opts: &PreprocessOptions,
    mut filtered: Vec<Vec<Vec<f64>>>,
    choice: ModeChoice,
) -> Result<Preprocessed, PreprocessError> {
    let m = &data.manifest;
    let bias = opts.remove_bias.then_some(opts.bias);
    let mut steps = setup.steps.clone();
    let mut edge = setup.edge(opts);
    // The raw (low-passed) records, kept to report what the high-pass removed.
    let mut before_highpass = None;
    if let Some(Bias::HighPass { cutoff_hz }) = bias {
        let spec = ButterworthSpec {
            order: HIGHPASS_ORDER,
            cutoff_hz,
        };
        steps.push(Step::HighPassed(spec));
        edge = edge.max(edge_samples(&spec, m.sample_rate_hz));
        before_highpass = Some(filtered.clone());
        highpass(data, spec, &mut filtered)?;
    }
    steps.push(Step::EdgesTrimmed { edge });
    if bias == Some(Bias::Mean) {
        steps.push(Step::RecordMeanRemoved);
    }
    let trials = data
        .trials
        .iter()
        .zip(filtered)
        .enumerate()
        .map(|(i, (t, channels))| {
            let raw = before_highpass.as_ref().map(|r| r[i].as_slice());
            keep(data, i, t, (channels, raw), (setup.input, edge), bias)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let longest = trials
        .iter()
        .map(|t| t.channels[setup.input].len())
        .max()
        .unwrap_or(0);
    Ok(Preprocessed {
        header: setup.continuous_header(m, choice, steps, longest),
        trials,
        subjects: Vec::new(),
        population: None,
    })
}

/// Applies the stated zero-phase high-pass `spec` to every channel of the
/// `filtered` records of `data`.
fn highpass(
    data: &Dataset,
    spec: ButterworthSpec,
    filtered: &mut [Vec<Vec<f64>>],
) -> Result<(), PreprocessError> {
    let m = &data.manifest;
    let highpass = Butterworth::highpass(spec.order, spec.cutoff_hz, m.sample_rate_hz)
        .map_err(PreprocessError::FilterDesign)?;
    let mut work = Vec::new();
    for (i, (t, channels)) in data.trials.iter().zip(filtered).enumerate() {
        for ch in channels.iter_mut() {
            filtfilt(&highpass, m, (i, t), ch, &mut work)?;
        }
    }
    Ok(())
}

/// Continuous trial `i` (`t`) kept: its `channels` less `edge` samples at
/// each end (refused when less than a second would remain), each channel's
/// bias removed as `bias` says; `raw`: its records before the stated
/// high-pass, whose share of the kept mean is the bias reported.
fn keep(
    data: &Dataset,
    i: usize,
    t: &Trial,
    (channels, raw): (Vec<Vec<f64>>, Option<&[Vec<f64>]>),
    (input, edge): (usize, usize),
    bias: Option<Bias>,
) -> Result<AlignedTrial, PreprocessError> {
    let m = &data.manifest;
    // A record must keep at least one second after its edges are cut (a
    // shorter one holds less than a period of the lowest body mode).
    let min_kept = m.sample_rate_hz.ceil() as usize;
    let len = channels[input].len();
    if len < 2 * edge + min_kept {
        return Err(PreprocessError::RecordTooShort {
            subject: t.subject.clone(),
            trial: t.trial,
            file: file_of(m, i),
            len,
            needed: 2 * edge + min_kept,
            edge,
        });
    }
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let mut removed = vec![0.0; channels.len()];
    let kept: Vec<Vec<f64>> = channels
        .iter()
        .zip(&mut removed)
        .enumerate()
        .map(|(c, (ch, b))| {
            let mut k = ch[edge..len - edge].to_vec();
            match (bias, raw) {
                (Some(Bias::Mean), _) => {
                    *b = mean(&k);
                    k.iter_mut().for_each(|v| *v -= *b);
                }
                // The high-pass's share of the kept record's mean.
                (Some(Bias::HighPass { .. }), Some(raw)) => {
                    *b = mean(&raw[c][edge..len - edge]) - mean(&k);
                }
                _ => {}
            }
            k
        })
        .collect();
    Ok(AlignedTrial {
        subject: t.subject.clone(),
        trial: t.trial,
        onset: edge,
        bias: removed,
        channels: kept,
    })
}

/// Crops every conditioned trial to `[onset - pre, onset + post]`.
fn crop_all(
    data: &Dataset,
    cond: &[Conditioned],
    bounds: (usize, usize),
) -> Result<Vec<AlignedTrial>, PreprocessError> {
    data.trials
        .iter()
        .zip(cond)
        .map(|(t, c)| crop_trial(t, c.onset, &c.bias, &c.channels, bounds))
        .collect()
}

/// Crops the conditioned `channels` of trial `t` to `[onset - pre, onset + post]`.
pub(super) fn crop_trial(
    t: &Trial,
    onset: usize,
    bias: &[f64],
    channels: &[Vec<f64>],
    (pre, post): (usize, usize),
) -> Result<AlignedTrial, PreprocessError> {
    let cropped = channels
        .iter()
        .map(|ch| align::crop(ch, onset, pre, post).map(<[f64]>::to_vec))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| PreprocessError::TrialTooShort {
            subject: t.subject.clone(),
            trial: t.trial,
            onset,
            pre,
            post,
            len: channels[0].len(),
        })?;
    Ok(AlignedTrial {
        subject: t.subject.clone(),
        trial: t.trial,
        onset,
        bias: bias.to_vec(),
        channels: cropped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Manifest, Trial};
    use crate::preprocess::Align;
    use serde_json::json;
    use serde_json::Value;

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
        assert!(matches!(p.header.steps[0], Step::Filtered(_)));
        assert!(p.header.steps.contains(&Step::BiasRemoved));
        for (t, j) in p.trials.iter().zip(JITTER) {
            assert_eq!(t.onset - p.trials[0].onset, j, "trial {}", t.trial);
            assert!((t.bias[1] + 0.3).abs() < 1e-12);
        }
        // Identical shapes after alignment: the scatter is rounding noise.
        let head = &p.population.as_ref().unwrap().channels[1];
        assert!(
            head.sd.iter().all(|s| *s < 1e-9),
            "max sd {:?}",
            head.sd.iter().cloned().fold(0.0, f64::max)
        );
        assert_eq!(p.header.time_s[p.header.pre], 0.0);
        assert_eq!(p.header.time_s.len(), p.trials[0].channels[0].len());
        // Longest common window: the earliest onset before, the shortest tail after.
        assert_eq!(p.header.pre, p.trials[0].onset);
        assert_eq!(p.subjects.len(), 2);
        assert_eq!(p.subjects[1].average.n_trials, 3);
        // The head peak (half the seat bump, low-passed) is 20 ms after onset.
        let (imax, _) =
            head.mean
                .iter()
                .enumerate()
                .fold((0, 0.0), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
        let t_peak = p.header.time_s[imax];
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
        assert_eq!(p.header.steps[0], Step::FilterSkipped(done));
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
        assert!(p.header.steps.contains(&Step::OnsetXcorr { max_lag: 30 }));
        for (t, j) in p.trials.iter().zip(JITTER) {
            let d = t.onset as i64 - p.trials[0].onset as i64;
            assert!(
                (d - j as i64).abs() <= 1,
                "trial {}: shift {d}, jitter {j}",
                t.trial
            );
        }
    }

    /// Three rides of different lengths: a seat record of summed sines with
    /// a bias, the head half the seat; `kind` is the manifest's excitation.
    fn rides(kind: &str) -> Dataset {
        let manifest: Manifest = serde_json::from_value(json!({
            "format": "wbv-dataset/1", "name": "r", "sample_rate_hz": FS, "units": "m/s^2",
            "input": "seat", "channels": ["seat", "head"],
            "excitation": {"kind": kind}, "filtered": null,
            "subjects": [{"id": "S01", "mass_kg": 55.0}],
            "trials": (0..3).map(|i| json!({"subject": "S01", "trial": i + 1,
                "file": format!("r{i}.csv")})).collect::<Vec<_>>(),
        }))
        .unwrap();
        let trials = (0..3)
            .map(|i| {
                let len = 4000 + 500 * i;
                let seat: Vec<f64> = (0..len)
                    .map(|n| {
                        let t = n as f64 / FS;
                        0.3 + (2.0 * std::f64::consts::PI * (1.3 + 0.2 * i as f64) * t).sin()
                            + 0.7 * (2.0 * std::f64::consts::PI * 4.1 * t + i as f64).sin()
                    })
                    .collect();
                let head = seat.iter().map(|v| 0.5 * v - 0.1).collect();
                Trial {
                    subject: "S01".into(),
                    trial: i as u32 + 1,
                    t0_s: 0.0,
                    channels: vec![seat, head],
                }
            })
            .collect();
        Dataset { manifest, trials }
    }

    #[test]
    fn road_rides_keep_whole_records_without_averaging() {
        let p = preprocess(&rides("road"), &PreprocessOptions::default()).unwrap();
        assert_eq!(p.header.mode.mode, Mode::Continuous);
        assert!(
            p.header.mode.reason.contains("road"),
            "{}",
            p.header.mode.reason
        );
        assert!(p.population.is_none() && p.subjects.is_empty());
        // 2 periods of 15 Hz at 1 kHz: 134 samples cut at each end.
        let edge = edge_samples(&ButterworthSpec::default(), FS);
        assert_eq!(edge, 134);
        assert!(p.header.steps.contains(&Step::EdgesTrimmed { edge }));
        for (i, t) in p.trials.iter().enumerate() {
            assert_eq!(t.channels[0].len(), 4000 + 500 * i - 2 * edge);
            assert_eq!(t.onset, edge);
            // The kept record has zero mean on every channel.
            for ch in &t.channels {
                assert!(ch.iter().sum::<f64>().abs() < 1e-9 * ch.len() as f64);
            }
            // Bias ≈ the offset (the sines leave a small mean over a finite record).
            assert!((t.bias[0] - 0.3).abs() < 0.05, "{}", t.bias[0]);
        }
        assert_eq!(p.header.time_s.len(), 5000 - 2 * edge);
    }

    #[test]
    fn other_excitation_is_continuous_without_a_dominant_event_and_align_overrides() {
        let p = preprocess(&rides("other"), &PreprocessOptions::default()).unwrap();
        assert_eq!(p.header.mode.mode, Mode::Continuous);
        // A bump session forced to whole records.
        let opts = PreprocessOptions {
            align: Align::None,
            ..PreprocessOptions::default()
        };
        let p = preprocess(&dataset(Value::Null, 0.0), &opts).unwrap();
        assert_eq!(p.header.mode.mode, Mode::Continuous);
        assert_eq!(p.trials[5].channels[1].len(), 2500 + 37 * 5 - 2 * 134);
        // A bump session's bumps are single dominant events.
        let mut data = dataset(Value::Null, 0.0);
        data.manifest.excitation.kind = "other".into();
        let p = preprocess(&data, &PreprocessOptions::default()).unwrap();
        assert_eq!(p.header.mode.mode, Mode::Transient);
    }

    #[test]
    fn only_asked_onset_alignment_refuses_a_trial_without_an_event() {
        let mut data = dataset(Value::Null, 0.0);
        data.trials[4].channels[0].iter_mut().for_each(|v| *v = 0.0);
        let p = preprocess(&data, &PreprocessOptions::default()).unwrap();
        assert_eq!(p.header.mode.mode, Mode::Continuous);
        assert!(
            p.header.mode.reason.contains("trial 2 (file t4.csv)"),
            "{}",
            p.header.mode.reason
        );
        let opts = PreprocessOptions {
            align: Align::Onset,
            ..PreprocessOptions::default()
        };
        let e = preprocess(&rides("road"), &opts).unwrap_err();
        assert!(
            matches!(e, PreprocessError::NoOnset { trial: 1, ref file, .. } if file == "r0.csv"),
            "{e}"
        );
    }

    /// `rides("road")` with both channels replaced by a 4.1 Hz sine plus a
    /// 0.3 offset and a drift of 0.2 per second, 8 s long.
    fn drifting_rides() -> (Dataset, impl Fn(usize) -> f64) {
        let sine = |n: usize| (2.0 * std::f64::consts::PI * 4.1 * n as f64 / FS).sin();
        let mut data = rides("road");
        for t in &mut data.trials {
            for ch in &mut t.channels {
                *ch = (0..8000)
                    .map(|n| sine(n) + 0.3 + 0.2 * n as f64 / FS)
                    .collect();
            }
        }
        (data, sine)
    }

    #[test]
    fn stated_highpass_removes_a_drift_that_the_record_mean_leaves() {
        let (data, sine) = drifting_rides();
        let error = |p: &Preprocessed, gain: f64| {
            let t = &p.trials[0];
            t.channels[1]
                .iter()
                .enumerate()
                .map(|(k, v)| (v - gain * sine(k + t.onset)).abs())
                .fold(0.0, f64::max)
        };
        // The mean takes the offset only: the drift stays (±0.2/s × 3.87 s about the middle).
        let p = preprocess(&data, &PreprocessOptions::default()).unwrap();
        assert!(p.header.steps.contains(&Step::RecordMeanRemoved));
        assert!(error(&p, 1.0) > 0.3, "{}", error(&p, 1.0));
        let opts = PreprocessOptions {
            bias: Bias::HighPass { cutoff_hz: 1.0 },
            ..PreprocessOptions::default()
        };
        let p = preprocess(&data, &opts).unwrap();
        let spec = ButterworthSpec {
            order: 2,
            cutoff_hz: 1.0,
        };
        assert!(p.header.steps.contains(&Step::HighPassed(spec)));
        assert!(!p.header.steps.contains(&Step::RecordMeanRemoved));
        // The high-pass's edge (2 periods of 1 Hz) is longer than the low-pass's.
        assert!(p.header.steps.contains(&Step::EdgesTrimmed { edge: 2000 }));
        assert_eq!(p.trials[0].channels[1].len(), 4000);
        // Zero-phase 2nd order twice: |H|² = 1 / (1 + (tan(π fc/fs) / tan(π f/fs))⁴);
        // the 15 Hz low-pass's own gain at 4.1 Hz the same way.
        let tan = |f: f64| (std::f64::consts::PI * f / FS).tan();
        let gain =
            1.0 / (1.0 + (tan(1.0) / tan(4.1)).powi(4)) / (1.0 + (tan(4.1) / tan(15.0)).powi(4));
        assert!(error(&p, gain) < 0.01, "{}", error(&p, gain));
        // What the high-pass removed: offset plus the drift's mean over the kept part (2–6 s),
        // give or take the sine's mean over 16.4 periods (< 1 / (2π · 4.1 · 4)).
        let removed = p.trials[0].bias[1];
        assert!((removed - (0.3 + 0.2 * 4.0)).abs() < 0.02, "{removed}");
    }

    #[test]
    fn stated_highpass_is_refused_for_transient_trials_and_past_nyquist() {
        let opts = PreprocessOptions {
            bias: Bias::HighPass { cutoff_hz: 1.0 },
            ..PreprocessOptions::default()
        };
        let e = preprocess(&dataset(Value::Null, 0.0), &opts).unwrap_err();
        assert!(matches!(e, PreprocessError::BadOption(_)), "{e}");
        assert!(
            e.to_string().contains("applies to continuous records"),
            "{e}"
        );
        let opts = PreprocessOptions {
            bias: Bias::HighPass { cutoff_hz: 600.0 },
            ..PreprocessOptions::default()
        };
        let e = preprocess(&drifting_rides().0, &opts).unwrap_err();
        assert!(matches!(e, PreprocessError::FilterDesign(_)), "{e}");
    }

    #[test]
    fn a_continuous_record_too_short_for_the_filter_names_its_file() {
        let mut data = rides("road");
        for ch in &mut data.trials[1].channels {
            ch.truncate(1200);
        }
        let e = preprocess(&data, &PreprocessOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "subject S01 trial 2 (file r1.csv): 1200 samples, a continuous record needs at least \
             1268 (the filter's edge transient of 134 samples cut at each end, then one second)"
        );
    }

    #[test]
    fn errors_name_the_trial() {
        let mut data = dataset(Value::Null, 0.0);
        data.trials[4].channels[0].iter_mut().for_each(|v| *v = 0.0);
        let opts = PreprocessOptions {
            align: Align::Onset,
            ..PreprocessOptions::default()
        };
        let Err(e) = preprocess(&data, &opts) else {
            panic!("a flat input must not give an onset");
        };
        assert_eq!(
            e.to_string(),
            "subject S02 trial 2 (file t4.csv): no event onset found on input channel \"seat\""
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
