//! What a dataset's preprocessing is, apart from its trials' samples,
//! worked out once for the in-memory [`super::preprocess`] and the streamed
//! [`super::stream`] passes alike: the rate, input channel, bias guard and
//! filter known before any trial is read ([`Setup`]), the steps applied and
//! the window the trials are cropped to, and the result's [`Header`].

use super::align::OnsetOptions;
use super::bias::{pre_event_mean, Bias};
use super::mode::{Align, Mode, ModeChoice};
use super::options::PreprocessOptions;
use super::PreprocessError;
use crate::dataset::{Manifest, Trial};
use crate::dsp::{Butterworth, ButterworthSpec};
use serde_json::Value;

/// A step the preprocessing applied, in order.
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

/// A dataset's preprocessing apart from its trials: the same for the
/// in-memory ([`super::Preprocessed`]) and the streamed ([`super::stream::Streamed`]) passes.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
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
    /// What was applied, in order.
    pub steps: Vec<Step>,
}

/// What every trial's preprocessing needs, known before any trial is read:
/// the input channel, the bias guard and the filter.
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
fn seconds(fs: f64, what: &str, s: f64) -> Result<usize, PreprocessError> {
    if s.is_finite() && s >= 0.0 {
        Ok((s * fs).round() as usize)
    } else {
        Err(PreprocessError::BadOption(format!(
            "{what} must be finite and >= 0 s, got {s}"
        )))
    }
}

/// Filters channel `ch` of trial `i` (`t`) zero-phase with `f`, in place;
/// an error names the trial and its file.
pub(super) fn filtfilt(
    f: &Butterworth,
    m: &Manifest,
    (i, t): (usize, &Trial),
    ch: &mut [f64],
    work: &mut Vec<f64>,
) -> Result<(), PreprocessError> {
    f.filtfilt_inplace(ch, work)
        .map_err(|source| PreprocessError::Filter {
            subject: t.subject.clone(),
            trial: t.trial,
            file: file_of(m, i),
            source,
        })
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
        match &self.filter {
            Some(f) => filtfilt(f, m, (i, t), ch, work),
            None => Ok(()),
        }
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

    /// The steps of a transient preprocessing up to the alignment: the
    /// filter's, threshold onsets, bias removal. A stated high-pass is
    /// refused: it applies to continuous records only.
    pub fn transient_steps(
        &self,
        opts: &PreprocessOptions,
        choice: &ModeChoice,
    ) -> Result<Vec<Step>, PreprocessError> {
        if opts.remove_bias && matches!(opts.bias, Bias::HighPass { .. }) {
            return Err(PreprocessError::BadOption(format!(
                "bias {}: a stated high-pass applies to continuous records; these trials are \
                preprocessed as transient ({}), whose bias is the pre-event mean",
                opts.bias, choice.reason
            )));
        }
        let mut steps = self.steps.clone();
        steps.push(Step::OnsetThreshold(opts.onset));
        if opts.remove_bias {
            steps.push(Step::BiasRemoved);
        }
        Ok(steps)
    }

    /// The onsets' cross-correlation refinement: its largest shift, samples
    /// (`None`: off).
    pub fn max_lag(&self, opts: &PreprocessOptions) -> Result<Option<usize>, PreprocessError> {
        opts.xcorr_max_lag_s
            .map(|s| seconds(self.fs, "xcorr_max_lag_s", s))
            .transpose()
    }

    /// Samples the low-pass's edge transient takes at each end of a
    /// continuous record (0 without a low-pass).
    pub fn edge(&self, opts: &PreprocessOptions) -> usize {
        match (&self.filter, opts.filter) {
            (Some(_), Some(spec)) => edge_samples(&spec, self.fs),
            _ => 0,
        }
    }

    /// The header of a transient preprocessing of `m` that applied `steps`
    /// and crops every trial to `bounds` (the crop is its last step).
    pub fn transient_header(
        &self,
        m: &Manifest,
        mode: ModeChoice,
        mut steps: Vec<Step>,
        bounds: (usize, usize),
    ) -> Header {
        steps.push(Step::Cropped {
            pre: bounds.0,
            post: bounds.1,
        });
        Header {
            fs_hz: self.fs,
            channels: m.channels.clone(),
            input: self.input,
            mode,
            time_s: window_times(bounds, self.fs),
            pre: bounds.0,
            steps,
        }
    }

    /// The header of a continuous preprocessing of `m` that applied `steps`
    /// and kept at most `longest` samples of a record.
    pub fn continuous_header(
        &self,
        m: &Manifest,
        mode: ModeChoice,
        steps: Vec<Step>,
        longest: usize,
    ) -> Header {
        Header {
            fs_hz: self.fs,
            channels: m.channels.clone(),
            input: self.input,
            mode,
            time_s: (0..longest).map(|i| i as f64 / self.fs).collect(),
            pre: 0,
            steps,
        }
    }
}

/// Times of the window's samples relative to the onset, s.
fn window_times((pre, post): (usize, usize), fs: f64) -> Vec<f64> {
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

/// Samples cut at each end of a continuous record filtered zero-phase by
/// `spec` at `fs_hz`: `max(order, 2)` periods of the cut-off (a 2nd-order
/// Butterworth's impulse response falls below 1 % of its peak within about
/// one period, a 4th-order's within two).
pub fn edge_samples(spec: &ButterworthSpec, fs_hz: f64) -> usize {
    (spec.order.max(2) as f64 / spec.cutoff_hz * fs_hz).ceil() as usize
}
