//! What the diagnosis's plots need beyond the report: the held-out series
//! ([`crate::plots::diagnosis`] draws them).

use super::design::Design;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::dsp::spectrum::WelchOptions;
use crate::model::effects::Effect;
use std::collections::BTreeMap;

/// What the plots need beyond the report: the held-out series, with
/// indices `[subject][channel][sample or bin]`.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotData {
    /// Scored channels (the model's sites).
    pub channels: Vec<String>,
    /// Subject ids.
    pub subjects: Vec<String>,
    /// Time of each sample relative to the event onset, s.
    pub time_s: Vec<f64>,
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Welch segmenting of the spectra.
    pub welch: WelchOptions,
    /// Bin frequencies of the spectra, Hz.
    pub freq_hz: Vec<f64>,
    /// Measured test-half averages, m/s².
    pub measured: Vec<Vec<Vec<f64>>>,
    /// Noise floor `se²` of the test-half averages, (m/s²)².
    pub floor_se2: Vec<Vec<Vec<f64>>>,
    /// Noise floor PSD of the test-half averages, (m/s²)²/Hz.
    pub floor_psd: Vec<Vec<Vec<f64>>>,
    /// The base model's held-out predictions, m/s².
    pub base: Vec<Vec<Vec<f64>>>,
    /// Each candidate's held-out predictions, by effect, m/s².
    pub candidates: BTreeMap<Effect, Vec<Vec<Vec<f64>>>>,
}

impl PlotData {
    /// Collects the test halves of design `d` (on the scored channels of
    /// `cx`) with the predictions `base[s][k][t]` and `candidates`.
    pub(super) fn new(
        d: &Design,
        cx: &Context,
        base: Vec<Vec<Vec<f64>>>,
        candidates: BTreeMap<Effect, Vec<Vec<Vec<f64>>>>,
    ) -> Result<Self, DiagnoseError> {
        let measured = d
            .subjects
            .iter()
            .map(|s| {
                Ok(cx
                    .measured(s.test)?
                    .into_iter()
                    .map(<[f64]>::to_vec)
                    .collect())
            })
            .collect::<Result<Vec<_>, DiagnoseError>>()?;
        Ok(PlotData {
            channels: cx.scored.iter().map(|&c| d.channels[c].clone()).collect(),
            subjects: d.subjects.iter().map(|s| s.id.clone()).collect(),
            time_s: d.time_s.clone(),
            fs_hz: d.fs_hz,
            welch: d.welch,
            freq_hz: d.freq_hz.clone(),
            measured,
            floor_se2: d.subjects.iter().map(|s| s.floor_se2.clone()).collect(),
            floor_psd: d.subjects.iter().map(|s| s.floor_psd.clone()).collect(),
            base,
            candidates,
        })
    }
}
