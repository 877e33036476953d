//! The held-out design and the noise floor, from the data alone.
//!
//! Every subject with at least four trials is split in manifest order:
//! trials 1st, 3rd, 5th, … are averaged into the *fit* half, 2nd, 4th, …
//! into the *test* half. Models are fitted on the fit half and scored on
//! the test half, so a candidate that only adds freedom gains nothing.
//!
//! The noise floor of a test-half average is the standard error of its
//! trials' residuals (each trial's output minus the base model driven by
//! that trial's own input): the trial-to-trial scatter over √n, per sample
//! (`se²`) and per frequency (the Welch PSD of the residuals' deviations
//! from their mean, over n·(n − 1)). The SE of the raw outputs would not
//! do: trials differ mostly because their inputs differ (speed, road),
//! which the model explains.
//!
//!
//! The null distribution of the gap statistic is set once the base model
//! is fitted ([`Design::set_null`], in `null.rs`).

use crate::dataset::{Dataset, Subject};
use crate::diagnose::error::DiagnoseError;
use crate::dsp::spectrum::{Welch, WelchOptions};
use crate::fit::{TargetKind, TargetMeta, TargetSeries, TargetStore};
use crate::model::anthropometry::segments_for;
use crate::preprocess::average::average;
use crate::preprocess::Preprocessed;

/// One subject of the design.
#[derive(Clone, Debug, PartialEq)]
pub struct SubjectSplit {
    /// Subject id.
    pub id: String,
    /// Target index of the fit-half average.
    pub fit: usize,
    /// Target index of the test-half average.
    pub test: usize,
    /// Target indices of every trial of the subject (manifest order).
    pub trials: Vec<usize>,
    /// Largest |input| of each trial, m/s² (same order).
    pub peaks: Vec<f64>,
    /// Positions (in `trials`) of the test-half trials.
    pub test_trials: Vec<usize>,
    /// `se²` of the test-half mean residual, per scored channel and sample
    /// (set by [`Design::set_floor`]).
    pub floor_se2: Vec<Vec<f64>>,
    /// PSD of the test-half mean residual's scatter, per scored channel and bin.
    pub floor_psd: Vec<Vec<f64>>,
}

/// The null distribution of the gap statistic of one channel.
#[derive(Clone, Debug, PartialEq)]
pub struct NullStats {
    /// `Q` of each bootstrap replicate.
    pub q: Vec<f64>,
    /// Critical value: the `1 − α_gap / channels` quantile of `q`
    /// ([`crate::diagnose::stats::GAP_ALPHA`]).
    pub critical: f64,
    /// Effective number of independent samples of the held-out residual
    /// energy: `2 mean(E)² / var(E)` of the replicates' numerators `E =
    /// Σ residual²` (Satterthwaite; for `E = σ²χ²_ν` it is ν). The degrees
    /// of freedom of the likelihood-ratio test's Gaussian likelihood, which
    /// is a function of the residual energy alone: the floor's own scatter
    /// (the denominator of `Q`, estimated from a few trials) widens `q` but
    /// is no part of it, and counting it would halve ν and the LR's power.
    pub n_eff: f64,
    /// What a correct model is expected to leave: per subject, the mean
    /// over the replicates of its held-out residual energy `Σ residual²`,
    /// (m/s²)² — the level a candidate's shrink is measured against
    /// ([`crate::diagnose::shrink`]).
    pub expected_energy: Vec<f64>,
}

/// Everything the diagnosis needs from the data before any fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    /// The targets the workers see: per subject the fit and test averages,
    /// then every trial.
    pub store: TargetStore,
    /// The subjects split.
    pub subjects: Vec<SubjectSplit>,
    /// Subjects left out (fewer than four trials).
    pub skipped: Vec<String>,
    /// Output channels, store order.
    pub channels: Vec<String>,
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Time of each sample relative to the event onset, s.
    pub time_s: Vec<f64>,
    /// Welch segmenting of the spectra.
    pub welch: WelchOptions,
    /// Bin frequencies of the spectra, Hz.
    pub freq_hz: Vec<f64>,
    /// The channels the floor was set for (the model's sites among `channels`).
    pub scored: Vec<String>,
    /// Null distribution per scored channel (set by [`Design::set_null`]).
    pub null: Vec<NullStats>,
    /// Bootstrap replicates (random re-splits) of the null.
    pub null_splits: usize,
}

/// Welch segment: the largest power of two up to a third of the record
/// (at least three half-overlapping segments), at least 16 samples.
fn welch_options(len: usize) -> WelchOptions {
    let mut n = 16;
    while n * 2 <= len / 3 {
        n *= 2;
    }
    WelchOptions {
        nperseg: n,
        noverlap: None,
    }
}

/// Builds the design of `pre` (the preprocessed `ds`), with `null_splits`
/// bootstrap replicates (random re-splits) for the null distribution
/// (seeded: deterministic); the floor and the null are set once the base
/// model is fitted ([`Design::set_floor`], [`Design::set_null`]).
pub fn design(
    ds: &Dataset,
    pre: &Preprocessed,
    null_splits: usize,
) -> Result<Design, DiagnoseError> {
    let outputs: Vec<usize> = (0..pre.header.channels.len())
        .filter(|&c| c != pre.header.input)
        .collect();
    let channels: Vec<String> = outputs
        .iter()
        .map(|&c| pre.header.channels[c].clone())
        .collect();
    let welch = welch_options(pre.header.time_s.len());
    let w = Welch::new(pre.header.fs_hz, &welch)?;
    let mut store = TargetStore::new(
        &ds.manifest.name,
        pre.header.fs_hz,
        pre.header.time_s.first().copied().unwrap_or(0.0),
        &pre.header.channels[pre.header.input],
        channels.clone(),
    );
    let mut subjects = Vec::new();
    let mut skipped = Vec::new();
    // Each subject's trials' channel data.
    let mut groups: Vec<Vec<&[Vec<f64>]>> = Vec::new();
    for sa in &pre.subjects {
        let trials: Vec<&[Vec<f64>]> = pre
            .trials
            .iter()
            .filter(|t| t.subject == sa.subject)
            .map(|t| t.channels.as_slice())
            .collect();
        let Some(subject) = ds.manifest.subjects.iter().find(|s| s.id == sa.subject) else {
            continue;
        };
        if trials.len() < 4 {
            skipped.push(sa.subject.clone());
            continue;
        }
        subjects.push(push_halves(&mut store, pre, &outputs, subject, &trials)?);
        groups.push(trials);
    }
    if subjects.is_empty() {
        return Err(DiagnoseError::Design(
            "no subject has the four trials a held-out split needs (two to fit, two to test)"
                .into(),
        ));
    }
    for (s, trials) in subjects.iter_mut().zip(&groups) {
        push_trials(&mut store, pre, &outputs, s, trials)?;
    }
    Ok(Design {
        store,
        subjects,
        skipped,
        channels,
        fs_hz: pre.header.fs_hz,
        time_s: pre.header.time_s.clone(),
        freq_hz: w.freqs(),
        welch,
        scored: Vec::new(),
        null: Vec::new(),
        null_splits,
    })
}

/// Pushes `subject`'s fit- and test-half averages of `trials` (channel
/// data of `pre`; `outputs` its output channels) onto `store`; the
/// subject's split, its trials not yet pushed.
fn push_halves(
    store: &mut TargetStore,
    pre: &Preprocessed,
    outputs: &[usize],
    subject: &Subject,
    trials: &[&[Vec<f64>]],
) -> Result<SubjectSplit, DiagnoseError> {
    let peak = |t: &[Vec<f64>]| {
        t[pre.header.input]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
    };
    let fit: Vec<&[Vec<f64>]> = trials.iter().step_by(2).copied().collect();
    let test: Vec<&[Vec<f64>]> = trials.iter().skip(1).step_by(2).copied().collect();
    let meta = |id: String, kind, n: usize, peak_input: f64| TargetMeta {
        id,
        kind,
        subject: Some(subject.id.clone()),
        trials: n,
        mass_kg: subject.mass_kg,
        segments_kg: segments_for(subject),
        given_segments_kg: subject.segments_kg.clone().unwrap_or_default(),
        peak_input,
        len: 0,
        offset: 0,
    };
    let peaks: Vec<f64> = trials.iter().map(|t| peak(t)).collect();
    let mean_peak = peaks.iter().sum::<f64>() / peaks.len() as f64;
    let mut ids = [0usize; 2];
    for (h, (half, name)) in [(&fit, "fit"), (&test, "test")].into_iter().enumerate() {
        let avg = average(half.iter().copied())?;
        ids[h] = store.index().targets.len();
        store.push(TargetSeries::from_average(
            meta(
                format!("{}/{name}", subject.id),
                TargetKind::Subject,
                half.len(),
                mean_peak,
            ),
            &avg,
            pre.header.input,
            outputs,
        ))?;
    }
    Ok(SubjectSplit {
        id: subject.id.clone(),
        fit: ids[0],
        test: ids[1],
        trials: Vec::new(),
        peaks,
        test_trials: (1..trials.len()).step_by(2).collect(),
        floor_se2: Vec::new(),
        floor_psd: Vec::new(),
    })
}

/// Pushes every one of `s`'s `trials` onto `store` as a target of its own
/// (with the subject's masses), recording their indices in `s.trials`.
fn push_trials(
    store: &mut TargetStore,
    pre: &Preprocessed,
    outputs: &[usize],
    s: &mut SubjectSplit,
    trials: &[&[Vec<f64>]],
) -> Result<(), DiagnoseError> {
    let len = pre.header.time_s.len();
    for (k, t) in trials.iter().enumerate() {
        s.trials.push(store.index().targets.len());
        store.push(TargetSeries {
            meta: TargetMeta {
                id: format!("{}/trial{}", s.id, k + 1),
                kind: TargetKind::Trial,
                subject: Some(s.id.clone()),
                trials: 1,
                mass_kg: store.index().targets[s.fit].mass_kg,
                segments_kg: store.index().targets[s.fit].segments_kg.clone(),
                given_segments_kg: store.index().targets[s.fit].given_segments_kg.clone(),
                peak_input: s.peaks[k],
                len: 0,
                offset: 0,
            },
            input: t[pre.header.input].clone(),
            outputs: outputs.iter().map(|&c| t[c].clone()).collect(),
            se: vec![vec![0.0; len]; outputs.len()],
        })?;
    }
    Ok(())
}

impl Design {
    /// Sets the noise floor from the trials' residuals: `residuals[s][i][k]`
    /// is subject `s`'s trial `i` (order of `trials`), channel `scored[k]`.
    pub fn set_floor(
        &mut self,
        scored: &[String],
        residuals: &[Vec<Vec<Vec<f64>>>],
    ) -> Result<(), DiagnoseError> {
        let mut w = Welch::new(self.fs_hz, &self.welch)?;
        let nf = w.n_freqs();
        let mut p = vec![0.0; nf];
        for (s, res) in self.subjects.iter_mut().zip(residuals) {
            let test: Vec<&[Vec<f64>]> = s.test_trials.iter().map(|&i| res[i].as_slice()).collect();
            let avg = average(test.iter().copied())?;
            let n = test.len() as f64;
            s.floor_se2 = avg
                .channels
                .iter()
                .map(|c| c.se.iter().map(|v| v * v).collect())
                .collect();
            s.floor_psd = Vec::with_capacity(scored.len());
            for (k, ch) in avg.channels.iter().enumerate() {
                let mut acc = vec![0.0; nf];
                for t in &test {
                    let d: Vec<f64> = t[k].iter().zip(&ch.mean).map(|(x, m)| x - m).collect();
                    w.psd_into(&d, &mut p)?;
                    acc.iter_mut().zip(&p).for_each(|(a, v)| *a += v);
                }
                acc.iter_mut().for_each(|a| *a /= n * (n - 1.0));
                s.floor_psd.push(acc);
            }
        }
        self.scored = scored.to_vec();
        Ok(())
    }
}

impl Design {
    /// The null of scored `channel` (`None` if not scored).
    pub fn null_of(&self, channel: &str) -> Option<&NullStats> {
        let c = self.scored.iter().position(|c| c == channel)?;
        self.null.get(c)
    }

    /// Effective independent samples of scored `channel` (NaN if not scored).
    pub fn n_eff(&self, channel: &str) -> f64 {
        self.null_of(channel).map_or(f64::NAN, |n| n.n_eff)
    }
}
