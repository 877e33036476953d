//! The comfort assessment of a whole `wbv-dataset/1` dataset: every channel
//! of every trial, each with its frequency weighting.

use super::metrics::{assess, Assessment};
use super::weighting::Weighting;
use super::ComfortError;
use crate::dataset::{Dataset, Manifest};
use serde::Serialize;
use std::collections::BTreeMap;

/// A user's `CHANNEL=WEIGHTING` choice, e.g. `head=Wk`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WeightingChoice {
    /// The channel name.
    pub channel: String,
    /// The weighting for it.
    pub weighting: Weighting,
}

impl std::str::FromStr for WeightingChoice {
    type Err = ComfortError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (channel, weighting) = s
            .split_once('=')
            .ok_or_else(|| ComfortError::BadChoice(s.to_string()))?;
        let channel = channel.trim();
        if channel.is_empty() {
            return Err(ComfortError::BadChoice(s.to_string()));
        }
        Ok(WeightingChoice {
            channel: channel.to_string(),
            weighting: weighting.parse()?,
        })
    }
}

/// The default weighting of a channel (all channels of `wbv-dataset/1` are
/// vertical): Wd for `backrest` (ISO 2631-1 Table 1: z on the backrest is
/// weighted Wd), Wk for everything else — seat and floor as ISO 2631-1
/// prescribes for vertical comfort, and body sites (head, trunk, ...) by the
/// same vertical weighting, for which ISO 2631-1 defines no weighting of its
/// own: their `a_w` is a comparable weighted level, not an exposure.
pub fn default_weighting(channel: &str) -> Weighting {
    match channel {
        "backrest" => Weighting::Wd,
        _ => Weighting::Wk,
    }
}

/// The weighting of every manifest channel: the default, replaced by the
/// choices given. A choice naming a channel the manifest lacks, or a rate too
/// low for a channel's weighting (checked in manifest order), is an error.
pub fn channel_weightings(
    manifest: &Manifest,
    choices: &[WeightingChoice],
) -> Result<BTreeMap<String, Weighting>, ComfortError> {
    let mut out: BTreeMap<String, Weighting> = manifest
        .channels
        .iter()
        .map(|c| (c.clone(), default_weighting(c)))
        .collect();
    for c in choices {
        match out.get_mut(&c.channel) {
            Some(w) => *w = c.weighting,
            None => {
                return Err(ComfortError::UnknownChannel {
                    channel: c.channel.clone(),
                    available: manifest.channels.join(", "),
                })
            }
        }
    }
    for channel in &manifest.channels {
        out[channel]
            .design(manifest.sample_rate_hz)
            .map_err(|e| ComfortError::Channel {
                channel: channel.clone(),
                source: Box::new(e),
            })?;
    }
    Ok(out)
}

/// One trial's channels assessed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialComfort {
    /// Subject id.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// Per channel name.
    pub channels: BTreeMap<String, Assessment>,
}

/// The assessment of a dataset, trials in manifest order.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComfortReport {
    /// Sample rate of the dataset, Hz.
    pub sample_rate_hz: f64,
    /// Per trial.
    pub trials: Vec<TrialComfort>,
}

/// Assesses every channel of every trial of `ds` with `weightings` (from
/// [`channel_weightings`]).
pub fn assess_dataset(
    ds: &Dataset,
    weightings: &BTreeMap<String, Weighting>,
) -> Result<ComfortReport, (String, ComfortError)> {
    let fs = ds.manifest.sample_rate_hz;
    let trials = ds
        .trials
        .iter()
        .map(|t| {
            let channels = ds
                .manifest
                .channels
                .iter()
                .zip(&t.channels)
                .filter_map(|(name, x)| weightings.get(name).map(|w| (name, x, *w)))
                .map(|(name, x, w)| {
                    assess(x, fs, w).map(|a| (name.clone(), a)).map_err(|e| {
                        (
                            format!("subject {} trial {} channel {name}", t.subject, t.trial),
                            e,
                        )
                    })
                })
                .collect::<Result<BTreeMap<_, _>, _>>()?;
            Ok(TrialComfort {
                subject: t.subject.clone(),
                trial: t.trial,
                channels,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ComfortReport {
        sample_rate_hz: fs,
        trials,
    })
}

impl ComfortReport {
    /// A fixed-width table: one row per trial and channel.
    pub fn to_table(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::new();
        let width = self
            .trials
            .iter()
            .flat_map(|t| t.channels.keys().map(String::len))
            .max()
            .unwrap_or(0)
            .max(7);
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{:<8} {:>5}  {:<width$}  {:<4} {:>9} {:>11} {:>9} {:>6}  comfort (ISO 2631-1 Annex C)",
            "subject", "trial", "channel", "wt", "a_w m/s²", "VDV m/s^1.75", "MTVV m/s²", "crest"
        );
        for t in &self.trials {
            for (name, a) in &t.channels {
                let m = &a.metrics;
                let crest = m
                    .crest_factor
                    .map_or_else(|| "-".to_string(), |c| format!("{c:.2}"));
                let bands: Vec<&str> = a.comfort.iter().map(|b| b.label()).collect();
                let _ = writeln!(
                    out,
                    "{:<8} {:>5}  {:<width$}  {:<4} {:>9.4} {:>11.4} {:>9.4} {:>6}  {}",
                    t.subject,
                    t.trial,
                    name,
                    a.weighting.name(),
                    m.a_w,
                    m.vdv,
                    m.mtvv,
                    crest,
                    bands.join(" / ")
                );
            }
        }
        out
    }
}
