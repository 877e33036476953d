//! The transient branch of [`super::preprocess`] with bounded memory: the
//! trials are read once from a source (a dataset read trial by trial),
//! filtered, and spilled to a temporary file ([`SpillWriter`]) that the
//! later passes read again and again instead of holding the trials
//! together; only a few numbers per trial (its onset, its bias, its
//! input's peak) and the population's average stay in memory. Every pass
//! visits the trials in manifest order and uses the very steps of the
//! in-memory preprocessing, so every number is bit for bit the same as
//! [`super::preprocess`]'s.
//!
//! Passes: (1) shape checks, filter (spilled), threshold onsets and biases;
//! (2) the input's average over the first window (the cross-correlation
//! template); (3) the refined onsets; (4) the population's means; (5) its
//! squared deviations. [`Streamed::trial`] then gives any one trial
//! preprocessed (a subject's trials for its average). Each trial is
//! filtered once: filtering it again in every pass (and for its subject's
//! average) was 1.6 % of a 150-subject campaign's CPU.

use super::align;
use super::average::{average, Average, Sums};
use super::mode::{self, Mode, ModeChoice};
use super::pipeline::{
    crop_trial, no_onset, seconds, subtract, window_times, PreprocessOptions, Setup, Step,
};
use super::{AlignedTrial, PreprocessError};
use crate::dataset::{DatasetError, Manifest, Spill, SpillWriter, Trial};
use rayon::prelude::*;

/// Trials read and processed in parallel at once (their results are
/// consumed in order): bounds the trials in memory.
const CHUNK: usize = 64;

/// Calls `map` on every trial index, in parallel by chunks, and `fold` on
/// the results in index order; stops at the first error in index order.
fn in_order<T: Send, E: Send>(
    n: usize,
    map: impl Fn(usize) -> Result<T, E> + Sync,
    mut fold: impl FnMut(usize, T) -> Result<(), E>,
) -> Result<(), E> {
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let done: Vec<Result<T, E>> = (start..end).into_par_iter().map(&map).collect();
        for (i, r) in (start..end).zip(done) {
            fold(i, r?)?;
        }
    }
    Ok(())
}

/// A dataset's transient preprocessing without its trials: what it takes
/// to give any trial preprocessed, and the population average.
#[derive(Debug)]
pub struct Streamed {
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Channel names, manifest order.
    pub channels: Vec<String>,
    /// Index of the input channel in `channels`.
    pub input: usize,
    /// Transient, and why.
    pub mode: ModeChoice,
    /// Time of each window sample relative to the onset, s.
    pub time_s: Vec<f64>,
    /// Index of the onset in the window.
    pub pre: usize,
    /// What was applied, in order.
    pub steps: Vec<Step>,
    /// Final onset of each trial, manifest order.
    pub onsets: Vec<usize>,
    /// Bias removed per trial and channel.
    pub biases: Vec<Vec<f64>>,
    /// Largest |input| of each preprocessed trial.
    pub peaks: Vec<f64>,
    /// Average over all trials.
    pub population: Average,
    bounds: (usize, usize),
    /// Every trial filtered (bias not removed, not cropped).
    filtered: Spill,
}

/// Preprocesses the trials `read(0..)` of `manifest` in passes (module
/// doc); `Ok(None)` when they are continuous records (not averaged: the
/// in-memory [`super::preprocess`] serves them).
pub fn stream<E>(
    manifest: &Manifest,
    read: &(dyn Fn(usize) -> Result<Trial, E> + Sync),
    opts: &PreprocessOptions,
) -> Result<Option<Streamed>, E>
where
    E: From<PreprocessError> + From<DatasetError> + Send,
{
    let m = manifest;
    let n = m.trials.len();
    let setup = Setup::new(m, opts)?;
    if n == 0 {
        return Err(PreprocessError::NoTrials.into());
    }
    let (fs, input) = (setup.fs, setup.input);
    // Pass 1: per trial its threshold onset, dominance, bias and length.
    struct First {
        dominant: bool,
        onset: Option<usize>,
        bias: Result<(usize, Vec<f64>), PreprocessError>,
        len: usize,
    }
    let mut first = Vec::with_capacity(n);
    let mut spill = SpillWriter::new(m)?;
    in_order(
        n,
        |i| -> Result<(First, Trial), E> {
            let t = read(i)?;
            let ch = setup.filtered(m, i, &t, &mut Vec::new())?;
            let onset = align::detect_onset_filtered(&ch[input], fs, &opts.onset);
            let f = First {
                dominant: mode::single_dominant_event(&ch[input], fs),
                onset,
                bias: setup.onset_and_bias(m, i, &t, onset, opts.remove_bias),
                len: ch[input].len(),
            };
            Ok((f, Trial { channels: ch, ..t }))
        },
        |_, (f, filtered)| {
            first.push(f);
            Ok(spill.push(&filtered)?)
        },
    )?;
    let filtered = spill.finish()?;
    let mut choice = mode::choose(opts.align, &m.excitation.kind, || {
        first.iter().all(|f| f.dominant)
    });
    if choice.mode == Mode::Transient {
        if let Some(i) = first.iter().position(|f| f.onset.is_none()) {
            choice = no_onset(opts, m, choice, &read(i)?, i);
        }
    }
    if choice.mode == Mode::Continuous {
        return Ok(None);
    }
    let mut steps = setup.steps.clone();
    steps.push(Step::OnsetThreshold(opts.onset));
    if opts.remove_bias {
        steps.push(Step::BiasRemoved);
    }
    let mut onsets = Vec::with_capacity(n);
    let mut biases = Vec::with_capacity(n);
    let mut lens = Vec::with_capacity(n);
    for f in first {
        let (onset, bias) = f.bias?;
        onsets.push(onset);
        biases.push(bias);
        lens.push(f.len);
    }
    let window =
        |onsets: &[usize]| setup.window(opts, onsets.iter().copied().zip(lens.iter().copied()));
    let mut bounds = window(&onsets)?;
    // The input channel of trial `i` conditioned (and the trial).
    let input_of = |i: usize| -> Result<(Trial, Vec<f64>), E> {
        let mut t = filtered.trial(i)?;
        let mut ch = std::mem::take(&mut t.channels[input]);
        ch.iter_mut().for_each(|v| *v -= biases[i][input]);
        Ok((t, ch))
    };
    if let Some(lag_s) = opts.xcorr_max_lag_s {
        let max_lag = seconds(fs, "xcorr_max_lag_s", lag_s)?;
        // Pass 2: the template, the input's mean over the first window.
        let mut sums: Option<Sums> = None;
        in_order(
            n,
            |i| -> Result<Vec<Vec<f64>>, E> {
                let (t, ch) = input_of(i)?;
                let crop = crop_trial(&t, onsets[i], &biases[i], &[ch], bounds)?;
                Ok(crop.channels)
            },
            |_, c| {
                sums.get_or_insert_with(|| Sums::new(&c)).add(&c)?;
                Ok(())
            },
        )?;
        let dev = sums.ok_or(PreprocessError::EmptyAverage)?.finish()?;
        let template = &dev.mean()[0];
        // Pass 3: refined onsets.
        let mut refined = Vec::with_capacity(n);
        in_order(
            n,
            |i| -> Result<usize, E> {
                let (_, ch) = input_of(i)?;
                Ok(
                    align::refine_by_xcorr(&ch, onsets[i], template, bounds.0, max_lag)
                        .unwrap_or(onsets[i]),
                )
            },
            |_, o| {
                refined.push(o);
                Ok(())
            },
        )?;
        onsets = refined;
        steps.push(Step::OnsetXcorr { max_lag });
        bounds = window(&onsets)?;
    }
    steps.push(Step::Cropped {
        pre: bounds.0,
        post: bounds.1,
    });
    let mut streamed = Streamed {
        fs_hz: fs,
        channels: m.channels.clone(),
        input,
        mode: choice,
        time_s: window_times(bounds, fs),
        pre: bounds.0,
        steps,
        onsets,
        biases,
        peaks: Vec::with_capacity(n),
        population: Average {
            n_trials: 0,
            channels: Vec::new(),
        },
        bounds,
        filtered,
    };
    // Pass 4: the population's means (and each trial's input peak).
    let s = &streamed;
    let mut sums: Option<Sums> = None;
    let mut peaks = Vec::with_capacity(n);
    in_order(
        n,
        |i| s.trial::<E>(i),
        |_, t| {
            peaks.push(t.channels[input].iter().fold(0.0f64, |m, v| m.max(v.abs())));
            sums.get_or_insert_with(|| Sums::new(&t.channels))
                .add(&t.channels)?;
            Ok(())
        },
    )?;
    let mut dev = sums.ok_or(PreprocessError::EmptyAverage)?.finish()?;
    // Pass 5: their squared deviations.
    in_order(n, |i| s.trial::<E>(i), |_, t| Ok(dev.add(&t.channels)?))?;
    streamed.population = dev.finish();
    streamed.peaks = peaks;
    Ok(Some(streamed))
}

impl Streamed {
    /// Trial `i` preprocessed: filtered, bias removed, cropped to the
    /// common window.
    pub fn trial<E>(&self, i: usize) -> Result<AlignedTrial, E>
    where
        E: From<PreprocessError> + From<DatasetError>,
    {
        let t = self.filtered.trial(i)?;
        let mut ch = t.channels;
        subtract(&mut ch, &self.biases[i]);
        let t = Trial {
            channels: Vec::new(),
            ..t
        };
        Ok(crop_trial(
            &t,
            self.onsets[i],
            &self.biases[i],
            &ch,
            self.bounds,
        )?)
    }

    /// The average of the preprocessed trials `indices`, in the given order.
    pub fn average<E>(&self, indices: &[usize]) -> Result<Average, E>
    where
        E: From<PreprocessError> + From<DatasetError> + Send,
    {
        let trials = indices
            .par_iter()
            .map(|&i| self.trial(i))
            .collect::<Result<Vec<_>, E>>()?;
        Ok(average(trials.iter().map(|t| t.channels.as_slice()))?)
    }
}
