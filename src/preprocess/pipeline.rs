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
//! ([`edge_samples`]) at both ends, and each channel's bias is the mean of
//! the kept record or, when stated ([`Bias::HighPass`]), whatever a
//! zero-phase high-pass removes (its edge transient cut as well). Trials
//! keep their own lengths; nothing is averaged.

use super::align::{self, OnsetOptions};
use super::average::{average, Average};
use super::bias::{pre_event_mean, Bias, HIGHPASS_ORDER};
use super::mode::{self, Align, Mode, ModeChoice};
use super::PreprocessError;
use crate::dataset::{Dataset, Manifest, Trial};
use crate::dsp::{Butterworth, ButterworthSpec};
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
    /// Onset alignment and averaging, whole records, or chosen from the
    /// manifest and the data (the default).
    pub align: Align,
    /// Continuous records: bias from the kept record's mean (the default)
    /// or a stated high-pass (refused for transient excitation, whose bias
    /// is the pre-event mean). Ignored without `remove_bias`.
    pub bias: Bias,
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
            align: Align::Auto,
            bias: Bias::Mean,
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
    /// Continuous records: the filter's edge transient cut at both ends.
    EdgesTrimmed {
        /// Samples cut at each end.
        edge: usize,
    },
    /// Per-channel means of each kept record subtracted.
    RecordMeanRemoved,
    /// Continuous records: zero-phase Butterworth high-pass (the stated
    /// bias removal), before the edges were cut.
    HighPassed(ButterworthSpec),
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
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Channel names, manifest order.
    pub channels: Vec<String>,
    /// Index of the input channel in `channels`.
    pub input: usize,
    /// Transient or continuous, and why.
    pub mode: ModeChoice,
    /// Time of each window sample relative to the onset, seconds
    /// (continuous: of the longest kept record from its first sample).
    pub time_s: Vec<f64>,
    /// Index of the onset in the window (continuous: 0).
    pub pre: usize,
    /// Aligned trials (continuous: whole records), manifest order.
    pub trials: Vec<AlignedTrial>,
    /// Per-subject averages, manifest subject order (subjects without
    /// trials omitted; empty for continuous records).
    pub subjects: Vec<SubjectAverage>,
    /// Average over all trials (`None` for continuous records).
    pub population: Option<Average>,
    /// What was applied, in order.
    pub steps: Vec<Step>,
}

/// Samples cut at each end of a continuous record filtered zero-phase by
/// `spec` at `fs_hz`: `max(order, 2)` periods of the cut-off (a 2nd-order
/// Butterworth's impulse response falls below 1 % of its peak within about
/// one period, a 4th-order's within two).
pub fn edge_samples(spec: &ButterworthSpec, fs_hz: f64) -> usize {
    (spec.order.max(2) as f64 / spec.cutoff_hz * fs_hz).ceil() as usize
}

/// A filtered, bias-removed full-length trial before cropping.
struct Conditioned {
    onset: usize,
    bias: Vec<f64>,
    channels: Vec<Vec<f64>>,
}

/// What every trial's preprocessing needs, known before any trial is read:
/// the input channel, the bias guard and the filter (shared by
/// [`preprocess`] and the streamed [`super::stream`]).
#[derive(Clone, Debug)]
pub(super) struct Setup {
    /// Sample rate, Hz.
    pub fs: f64,
    /// Index of the input channel.
    pub input: usize,
    /// Bias guard, samples.
    pub guard: usize,
    /// The low-pass, if one is applied.
    pub filter: Option<Butterworth>,
    /// The steps so far (filtering).
    pub steps: Vec<Step>,
}

/// `s` seconds as samples at `fs`, or an error naming option `what`.
pub(super) fn seconds(fs: f64, what: &str, s: f64) -> Result<usize, PreprocessError> {
    if s.is_finite() && s >= 0.0 {
        Ok((s * fs).round() as usize)
    } else {
        Err(PreprocessError::BadOption(format!(
            "{what} must be finite and >= 0 s, got {s}"
        )))
    }
}

/// The trial file of manifest trial `i` (empty if there is none).
pub(super) fn file_of(m: &Manifest, i: usize) -> String {
    m.trials.get(i).map_or_else(String::new, |t| t.file.clone())
}

impl Setup {
    /// The setup of manifest `m` under `opts`.
    pub fn new(m: &Manifest, opts: &PreprocessOptions) -> Result<Self, PreprocessError> {
        let fs = m.sample_rate_hz;
        let input = m
            .channels
            .iter()
            .position(|c| *c == m.input)
            .ok_or_else(|| PreprocessError::UnknownInput {
                input: m.input.clone(),
                channels: m.channels.clone(),
            })?;
        let guard = seconds(fs, "bias_guard_s", opts.bias_guard_s)?;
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
        Ok(Setup {
            fs,
            input,
            guard,
            filter,
            steps,
        })
    }

    /// Checks trial `i`'s shape and returns its channels filtered.
    pub fn filtered(
        &self,
        m: &Manifest,
        i: usize,
        t: &Trial,
        work: &mut Vec<f64>,
    ) -> Result<Vec<Vec<f64>>, PreprocessError> {
        if t.channels.len() != m.channels.len() {
            return Err(PreprocessError::ChannelCount {
                subject: t.subject.clone(),
                trial: t.trial,
                expected: m.channels.len(),
                found: t.channels.len(),
            });
        }
        let len = t.channels[self.input].len();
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
        for ch in &mut channels {
            self.filter_channel(m, i, t, ch, work)?;
        }
        Ok(channels)
    }

    /// Filters one channel of trial `i` in place (nothing without a filter).
    pub fn filter_channel(
        &self,
        m: &Manifest,
        i: usize,
        t: &Trial,
        ch: &mut [f64],
        work: &mut Vec<f64>,
    ) -> Result<(), PreprocessError> {
        if let Some(f) = &self.filter {
            f.filtfilt_inplace(ch, work)
                .map_err(|source| PreprocessError::Filter {
                    subject: t.subject.clone(),
                    trial: t.trial,
                    file: file_of(m, i),
                    source,
                })?;
        }
        Ok(())
    }

    /// Trial `i`'s threshold onset (or the error of a trial without one)
    /// and per-channel bias (the raw pre-event means, zeros without bias
    /// removal).
    pub fn onset_and_bias(
        &self,
        m: &Manifest,
        i: usize,
        t: &Trial,
        onset: Option<usize>,
        remove_bias: bool,
    ) -> Result<(usize, Vec<f64>), PreprocessError> {
        let onset = onset.ok_or_else(|| PreprocessError::NoOnset {
            subject: t.subject.clone(),
            trial: t.trial,
            file: file_of(m, i),
            input: m.input.clone(),
        })?;
        let mut bias = vec![0.0; t.channels.len()];
        if remove_bias {
            let end = onset.saturating_sub(self.guard);
            for (b, raw) in bias.iter_mut().zip(&t.channels) {
                *b = pre_event_mean(raw, end).ok_or_else(|| PreprocessError::NoPreEventWindow {
                    subject: t.subject.clone(),
                    trial: t.trial,
                    onset,
                    guard: self.guard,
                })?;
            }
        }
        Ok((onset, bias))
    }

    /// The common window `(pre, post)`: the options', else the longest every
    /// trial `(onset, length)` allows.
    pub fn window(
        &self,
        opts: &PreprocessOptions,
        trials: impl Iterator<Item = (usize, usize)> + Clone,
    ) -> Result<(usize, usize), PreprocessError> {
        let pre = match opts.pre_s {
            Some(s) => seconds(self.fs, "pre_s", s)?,
            None => trials.clone().map(|(o, _)| o).min().unwrap_or(0),
        };
        let post = match opts.post_s {
            Some(s) => seconds(self.fs, "post_s", s)?,
            None => trials.map(|(o, len)| len - 1 - o).min().unwrap_or(0),
        };
        Ok((pre, post))
    }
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
    let mut steps = setup.steps.clone();
    if choice.mode == Mode::Continuous {
        let edge = match (&setup.filter, opts.filter) {
            (Some(_), Some(spec)) => edge_samples(&spec, fs),
            _ => 0,
        };
        let bias = opts.remove_bias.then_some(opts.bias);
        return continuous(data, filtered, edge, input, choice, steps, bias);
    }
    if opts.remove_bias && matches!(opts.bias, Bias::HighPass { .. }) {
        return Err(PreprocessError::BadOption(format!(
            "bias {}: a stated high-pass applies to continuous records; these trials are \
            preprocessed as transient ({}), whose bias is the pre-event mean",
            opts.bias, choice.reason
        )));
    }

    steps.push(Step::OnsetThreshold(opts.onset));
    if opts.remove_bias {
        steps.push(Step::BiasRemoved);
    }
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
    if let Some(lag_s) = opts.xcorr_max_lag_s {
        let max_lag = seconds(fs, "xcorr_max_lag_s", lag_s)?;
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
    Ok(Preprocessed {
        fs_hz: fs,
        channels: m.channels.clone(),
        input,
        mode: choice,
        time_s: window_times(bounds, fs),
        pre,
        trials,
        subjects,
        population: Some(population),
        steps,
    })
}

/// Times of the window's samples relative to the onset, s.
pub(super) fn window_times((pre, post): (usize, usize), fs: f64) -> Vec<f64> {
    (0..=pre + post)
        .map(|i| (i as f64 - pre as f64) / fs)
        .collect()
}

/// The mode when trial `i` has no event onset: continuous if the mode was
/// chosen automatically (only an explicit `--align onset` refuses it,
/// later), else `choice` unchanged.
pub(super) fn no_onset(
    opts: &PreprocessOptions,
    m: &Manifest,
    choice: ModeChoice,
    t: &Trial,
    i: usize,
) -> ModeChoice {
    if opts.align != Align::Auto {
        return choice;
    }
    ModeChoice {
        mode: Mode::Continuous,
        reason: format!(
            "{}, but subject {} trial {} (file {}) has no event onset on input channel {:?}",
            choice.reason,
            t.subject,
            t.trial,
            file_of(m, i),
            m.input
        ),
    }
}

/// The continuous branch of [`preprocess`]: filtered records, high-passed
/// if stated, cut by the longer of the filters' edges at each end, the
/// kept record's mean removed per channel unless high-passed (`bias`:
/// `None` = no bias removal).
fn continuous(
    data: &Dataset,
    mut filtered: Vec<Vec<Vec<f64>>>,
    edge: usize,
    input: usize,
    choice: ModeChoice,
    mut steps: Vec<Step>,
    bias: Option<Bias>,
) -> Result<Preprocessed, PreprocessError> {
    let m = &data.manifest;
    let file_of = |i: usize| m.trials.get(i).map_or_else(String::new, |t| t.file.clone());
    let mut edge = edge;
    // The raw (low-passed) records, kept to report what the high-pass removed.
    let mut before_highpass = None;
    if let Some(Bias::HighPass { cutoff_hz }) = bias {
        let spec = ButterworthSpec {
            order: HIGHPASS_ORDER,
            cutoff_hz,
        };
        let highpass = Butterworth::highpass(spec.order, cutoff_hz, m.sample_rate_hz)
            .map_err(PreprocessError::FilterDesign)?;
        steps.push(Step::HighPassed(spec));
        edge = edge.max(edge_samples(&spec, m.sample_rate_hz));
        before_highpass = Some(filtered.clone());
        let mut work = Vec::new();
        for (i, (t, channels)) in data.trials.iter().zip(&mut filtered).enumerate() {
            for ch in channels.iter_mut() {
                highpass.filtfilt_inplace(ch, &mut work).map_err(|source| {
                    PreprocessError::Filter {
                        subject: t.subject.clone(),
                        trial: t.trial,
                        file: file_of(i),
                        source,
                    }
                })?;
            }
        }
    }
    steps.push(Step::EdgesTrimmed { edge });
    if bias == Some(Bias::Mean) {
        steps.push(Step::RecordMeanRemoved);
    }
    // A record must keep at least one second after its edges are cut (a
    // shorter one holds less than a period of the lowest body mode).
    let min_kept = m.sample_rate_hz.ceil() as usize;
    let mut trials = Vec::with_capacity(filtered.len());
    for (i, (t, channels)) in data.trials.iter().zip(filtered).enumerate() {
        let len = channels[input].len();
        if len < 2 * edge + min_kept {
            return Err(PreprocessError::RecordTooShort {
                subject: t.subject.clone(),
                trial: t.trial,
                file: file_of(i),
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
                match (bias, &before_highpass) {
                    (Some(Bias::Mean), _) => {
                        *b = mean(&k);
                        k.iter_mut().for_each(|v| *v -= *b);
                    }
                    // The high-pass's share of the kept record's mean.
                    (Some(Bias::HighPass { .. }), Some(raw)) => {
                        *b = mean(&raw[i][c][edge..len - edge]) - mean(&k);
                    }
                    _ => {}
                }
                k
            })
            .collect();
        trials.push(AlignedTrial {
            subject: t.subject.clone(),
            trial: t.trial,
            onset: edge,
            bias: removed,
            channels: kept,
        });
    }
    let longest = trials
        .iter()
        .map(|t| t.channels[input].len())
        .max()
        .unwrap_or(0);
    Ok(Preprocessed {
        fs_hz: m.sample_rate_hz,
        channels: m.channels.clone(),
        input,
        mode: choice,
        time_s: (0..longest).map(|i| i as f64 / m.sample_rate_hz).collect(),
        pre: 0,
        trials,
        subjects: Vec::new(),
        population: None,
        steps,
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
        let head = &p.population.as_ref().unwrap().channels[1];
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
        assert_eq!(p.mode.mode, Mode::Continuous);
        assert!(p.mode.reason.contains("road"), "{}", p.mode.reason);
        assert!(p.population.is_none() && p.subjects.is_empty());
        // 2 periods of 15 Hz at 1 kHz: 134 samples cut at each end.
        let edge = edge_samples(&ButterworthSpec::default(), FS);
        assert_eq!(edge, 134);
        assert!(p.steps.contains(&Step::EdgesTrimmed { edge }));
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
        assert_eq!(p.time_s.len(), 5000 - 2 * edge);
    }

    #[test]
    fn other_excitation_is_continuous_without_a_dominant_event_and_align_overrides() {
        let p = preprocess(&rides("other"), &PreprocessOptions::default()).unwrap();
        assert_eq!(p.mode.mode, Mode::Continuous);
        // A bump campaign forced to whole records.
        let opts = PreprocessOptions {
            align: Align::None,
            ..PreprocessOptions::default()
        };
        let p = preprocess(&dataset(Value::Null, 0.0), &opts).unwrap();
        assert_eq!(p.mode.mode, Mode::Continuous);
        assert_eq!(p.trials[5].channels[1].len(), 2500 + 37 * 5 - 2 * 134);
        // A bump campaign's bumps are single dominant events.
        let mut data = dataset(Value::Null, 0.0);
        data.manifest.excitation.kind = "other".into();
        let p = preprocess(&data, &PreprocessOptions::default()).unwrap();
        assert_eq!(p.mode.mode, Mode::Transient);
    }

    #[test]
    fn only_asked_onset_alignment_refuses_a_trial_without_an_event() {
        let mut data = dataset(Value::Null, 0.0);
        data.trials[4].channels[0].iter_mut().for_each(|v| *v = 0.0);
        let p = preprocess(&data, &PreprocessOptions::default()).unwrap();
        assert_eq!(p.mode.mode, Mode::Continuous);
        assert!(
            p.mode.reason.contains("trial 2 (file t4.csv)"),
            "{}",
            p.mode.reason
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
        assert!(p.steps.contains(&Step::RecordMeanRemoved));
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
        assert!(p.steps.contains(&Step::HighPassed(spec)));
        assert!(!p.steps.contains(&Step::RecordMeanRemoved));
        // The high-pass's edge (2 periods of 1 Hz) is longer than the low-pass's.
        assert!(p.steps.contains(&Step::EdgesTrimmed { edge: 2000 }));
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
