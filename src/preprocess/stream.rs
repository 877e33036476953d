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
//! average) was 1.6 % of a 150-subject dataset's CPU.

use super::align;
use super::average::{average, Average, Sums};
use super::header::{no_onset, Header, Setup, Step};
use super::mode::{self, Mode};
use super::options::PreprocessOptions;
use super::pipeline::{crop_trial, subtract};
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
    /// Rate, channels, mode (transient, and why), window and steps.
    pub header: Header,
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

/// Pass 1's findings on one trial: its threshold onset, dominance, bias
/// and length.
struct First {
    dominant: bool,
    onset: Option<usize>,
    bias: Result<(usize, Vec<f64>), PreprocessError>,
    len: usize,
}

/// A trial source: trial `i` of the manifest, read.
type Read<'a, E> = &'a (dyn Fn(usize) -> Result<Trial, E> + Sync);

/// Preprocesses the trials `read(0..)` of `manifest` in passes (module
/// doc); `Ok(None)` when they are continuous records (not averaged: the
/// in-memory [`super::preprocess`] serves them).
pub fn stream<E>(
    manifest: &Manifest,
    read: Read<'_, E>,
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
    let (first, filtered) = filter_pass(m, read, &setup, opts)?;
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
    let mut steps = setup.transient_steps(opts, &choice)?;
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
    if let Some(max_lag) = setup.max_lag(opts)? {
        let input = Input {
            filtered: &filtered,
            biases: &biases,
            channel: setup.input,
        };
        onsets = input.refined::<E>(&onsets, bounds, max_lag)?;
        steps.push(Step::OnsetXcorr { max_lag });
        bounds = window(&onsets)?;
    }
    let mut streamed = Streamed {
        header: setup.transient_header(m, choice, steps, bounds),
        onsets,
        biases,
        peaks: Vec::new(),
        population: Average {
            n_trials: 0,
            channels: Vec::new(),
        },
        bounds,
        filtered,
    };
    (streamed.population, streamed.peaks) = streamed.population_pass::<E>()?;
    Ok(Some(streamed))
}

/// Pass 1: every trial read, checked and filtered (spilled), its
/// [`First`] findings kept.
fn filter_pass<E>(
    m: &Manifest,
    read: Read<'_, E>,
    setup: &Setup,
    opts: &PreprocessOptions,
) -> Result<(Vec<First>, Spill), E>
where
    E: From<PreprocessError> + From<DatasetError> + Send,
{
    let (fs, input) = (setup.fs, setup.input);
    let mut first = Vec::with_capacity(m.trials.len());
    let mut spill = SpillWriter::new(m)?;
    in_order(
        m.trials.len(),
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
    Ok((first, spill.finish()?))
}

/// The spilled trials' input channel, conditioned: what the onsets'
/// refinement reads.
struct Input<'a> {
    filtered: &'a Spill,
    biases: &'a [Vec<f64>],
    channel: usize,
}

impl Input<'_> {
    /// The input channel of trial `i` conditioned (and the trial).
    fn of<E: From<DatasetError>>(&self, i: usize) -> Result<(Trial, Vec<f64>), E> {
        let mut t = self.filtered.trial(i)?;
        let mut ch = std::mem::take(&mut t.channels[self.channel]);
        ch.iter_mut()
            .for_each(|v| *v -= self.biases[i][self.channel]);
        Ok((t, ch))
    }

    /// Passes 2 and 3: the template (the input's mean over the window
    /// `bounds` at the threshold `onsets`), then every onset refined by
    /// cross-correlation with it within `max_lag` samples.
    fn refined<E>(
        &self,
        onsets: &[usize],
        bounds: (usize, usize),
        max_lag: usize,
    ) -> Result<Vec<usize>, E>
    where
        E: From<PreprocessError> + From<DatasetError> + Send,
    {
        let n = onsets.len();
        let mut sums: Option<Sums> = None;
        in_order(
            n,
            |i| -> Result<Vec<Vec<f64>>, E> {
                let (t, ch) = self.of::<E>(i)?;
                let crop = crop_trial(&t, onsets[i], &self.biases[i], &[ch], bounds)?;
                Ok(crop.channels)
            },
            |_, c| {
                sums.get_or_insert_with(|| Sums::new(&c)).add(&c)?;
                Ok(())
            },
        )?;
        let dev = sums.ok_or(PreprocessError::EmptyAverage)?.finish()?;
        let template = &dev.mean()[0];
        let mut refined = Vec::with_capacity(n);
        in_order(
            n,
            |i| -> Result<usize, E> {
                let (_, ch) = self.of::<E>(i)?;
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
        Ok(refined)
    }
}

impl Streamed {
    /// Passes 4 and 5: the population's means (and each trial's input
    /// peak), then its squared deviations.
    fn population_pass<E>(&self) -> Result<(Average, Vec<f64>), E>
    where
        E: From<PreprocessError> + From<DatasetError> + Send,
    {
        let n = self.onsets.len();
        let input = self.header.input;
        let mut sums: Option<Sums> = None;
        let mut peaks = Vec::with_capacity(n);
        in_order(
            n,
            |i| self.trial::<E>(i),
            |_, t| {
                peaks.push(t.channels[input].iter().fold(0.0f64, |m, v| m.max(v.abs())));
                sums.get_or_insert_with(|| Sums::new(&t.channels))
                    .add(&t.channels)?;
                Ok(())
            },
        )?;
        let mut dev = sums.ok_or(PreprocessError::EmptyAverage)?.finish()?;
        in_order(n, |i| self.trial::<E>(i), |_, t| Ok(dev.add(&t.channels)?))?;
        Ok((dev.finish(), peaks))
    }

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
