//! The fit report: what the bump study (seed 000) reported — parameters as
//! population value and mean ± SD across subjects, correlation per body
//! site, head resonance peaks by FFT — as JSON for machines and a table for
//! people.

use super::assessment::mean_sd;
use super::search::{FitPlan, TargetFit};
use super::FitError;
use crate::dsp::spectrum::{amplitude_spectrum, AmplitudeOptions, PeakOptions, Window};
use crate::sim::simulate_with;
use crate::targets::{TargetKind, TargetView};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Identifies the JSON layout.
pub const SCHEMA: &str = "biodyn-fit-report/1";

/// One parameter across the fits.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamSummary {
    /// Fitted to the population average.
    pub population: f64,
    /// Mean of the per-subject fits.
    pub mean: f64,
    /// Sample standard deviation of the per-subject fits.
    pub sd: f64,
    /// Unit.
    pub unit: String,
    /// Search bounds (log-spaced grid).
    pub bounds: [f64; 2],
}

/// Agreement on one channel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelFit {
    /// Pearson correlation.
    pub pcc: f64,
    /// Normalised RMSD (seed 002 eq. 1).
    pub rmsd: f64,
    /// The bump study's correlation percentage, 100 · PCC.
    pub correlation_percent: f64,
}

/// One fit (a subject's average, or the population's).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TargetReport {
    /// Trials averaged.
    pub trials: usize,
    /// Fitted free parameters.
    pub parameters: BTreeMap<String, f64>,
    /// Per-channel agreement at the optimum.
    pub channels: BTreeMap<String, ChannelFit>,
    /// The objective at the optimum.
    pub objective: f64,
    /// Head resonance peaks of the fitted model's response, Hz.
    pub head_peaks_hz: Vec<f64>,
    /// Model evaluations spent.
    pub evaluations: u64,
}

/// A channel across subjects.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelSummary {
    /// Correlation percent of the population fit.
    pub population_correlation_percent: f64,
    /// Lowest and highest correlation percent over the subject fits.
    pub correlation_percent_range: [f64; 2],
    /// Mean normalised RMSD over the subject fits.
    pub rmsd_mean: f64,
}

/// A head resonance across subjects.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Resonance {
    /// Peak of the population fit, Hz.
    pub population: f64,
    /// Mean of the subjects' nearest peaks, Hz.
    pub mean: f64,
    /// Their sample standard deviation, Hz.
    pub sd: f64,
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitReport {
    /// [`SCHEMA`].
    pub schema: &'static str,
    /// Model name.
    pub model: String,
    /// Where the model comes from.
    pub citation: String,
    /// Effects added to the model.
    pub effects: Vec<crate::model::effects::Effect>,
    /// Dataset name.
    pub dataset: String,
    /// The objective's criterion and channel weights.
    pub objective: super::Objective,
    /// Per free parameter.
    pub parameters: BTreeMap<String, ParamSummary>,
    /// Per channel.
    pub channels: BTreeMap<String, ChannelSummary>,
    /// The population-average fit.
    pub population: TargetReport,
    /// Per subject.
    pub subjects: BTreeMap<String, TargetReport>,
    /// Head resonances, ascending.
    pub head_resonances_hz: Vec<Resonance>,
    /// Model evaluations over the whole fit.
    pub evaluations: u64,
}

/// Number of head resonances reported (the bump study reports three).
pub const HEAD_PEAKS: usize = 3;

/// Resonance peaks (Hz, ascending) of the head response of the fitted
/// model to the target's measured seat input: the bump study's "FFT of the
/// model under the optimised conditions". Hann window, zero-padded to at
/// least 16384 points, peaks between 0.5 and 20 Hz with a prominence of at
/// least 5 % of the largest, the [`HEAD_PEAKS`] largest.
pub fn head_peaks(
    plan: &FitPlan,
    view: &TargetView,
    fit: &TargetFit,
) -> Result<Vec<f64>, FitError> {
    let model = plan.model.build(view, fit.target)?;
    let mut values = model.values();
    for (name, v) in plan.free.iter().zip(&fit.best) {
        values[model.param_index(name)?] = *v;
    }
    let input = view.input(fit.target)?;
    let r = simulate_with(&model, &values, view.index.fs_hz, input)?;
    let Some(head) = r.site("head") else {
        return Ok(Vec::new());
    };
    let nfft = head.len().next_power_of_two().max(16384);
    let spec = amplitude_spectrum(
        head,
        view.index.fs_hz,
        &AmplitudeOptions {
            window: Window::Hann,
            nfft: Some(nfft),
        },
    )?;
    let mut peaks = spec.peaks(&PeakOptions {
        min_freq_hz: 0.5,
        max_freq_hz: 20.0,
        min_prominence: 0.05,
        min_distance_hz: 0.5,
        max_peaks: Some(HEAD_PEAKS),
    });
    peaks.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    Ok(peaks.iter().map(|p| p.freq_hz).collect())
}

fn target_report(
    plan: &FitPlan,
    view: &TargetView,
    fit: &TargetFit,
) -> Result<TargetReport, FitError> {
    let channels = plan
        .objective
        .weights
        .iter()
        .enumerate()
        .map(|(i, (ch, _))| {
            (
                ch.clone(),
                ChannelFit {
                    pcc: fit.score.pcc[i],
                    rmsd: fit.score.rmsd[i],
                    correlation_percent: 100.0 * fit.score.pcc[i],
                },
            )
        })
        .collect();
    Ok(TargetReport {
        trials: view.meta(fit.target)?.trials,
        parameters: plan
            .free
            .iter()
            .cloned()
            .zip(fit.best.iter().copied())
            .collect(),
        channels,
        objective: fit.score.objective,
        head_peaks_hz: head_peaks(plan, view, fit)?,
        evaluations: fit.evaluations,
    })
}

/// Builds the report from the fits of a plan whose targets are the
/// population average and the subject averages.
pub fn build(plan: &FitPlan, view: &TargetView, fits: &[TargetFit]) -> Result<FitReport, FitError> {
    let mut population = None;
    let mut subjects = BTreeMap::new();
    for fit in fits {
        let meta = view.meta(fit.target)?;
        let rep = target_report(plan, view, fit)?;
        match meta.kind {
            TargetKind::Population => population = Some(rep),
            _ => {
                subjects.insert(meta.id.clone(), rep);
            }
        }
    }
    let population = population.ok_or(FitError::NoPopulation)?;
    let subj: Vec<&TargetReport> = subjects.values().collect();
    let model = plan.model.build(view, fits[0].target)?;
    let mut parameters = BTreeMap::new();
    for (i, name) in plan.free.iter().enumerate() {
        let vals: Vec<f64> = subj.iter().map(|s| s.parameters[name]).collect();
        let (mean, sd) = if vals.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_sd(&vals)
        };
        let unit = model.params[model.param_index(name)?].unit.clone();
        let d = plan.defaults[i];
        parameters.insert(
            name.clone(),
            ParamSummary {
                population: population.parameters[name],
                mean,
                sd,
                unit,
                bounds: [d / plan.options.span, d * plan.options.span],
            },
        );
    }
    let mut channels = BTreeMap::new();
    for (ch, _) in &plan.objective.weights {
        let cp: Vec<f64> = subj
            .iter()
            .map(|s| s.channels[ch].correlation_percent)
            .collect();
        let rm: Vec<f64> = subj.iter().map(|s| s.channels[ch].rmsd).collect();
        channels.insert(
            ch.clone(),
            ChannelSummary {
                population_correlation_percent: population.channels[ch].correlation_percent,
                correlation_percent_range: [
                    cp.iter().cloned().fold(f64::INFINITY, f64::min),
                    cp.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                ],
                rmsd_mean: if rm.is_empty() {
                    f64::NAN
                } else {
                    mean_sd(&rm).0
                },
            },
        );
    }
    let head_resonances_hz = population
        .head_peaks_hz
        .iter()
        .map(|&p| {
            let near: Vec<f64> = subj
                .iter()
                .filter_map(|s| {
                    s.head_peaks_hz
                        .iter()
                        .copied()
                        .min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()))
                })
                .collect();
            let (mean, sd) = if near.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                mean_sd(&near)
            };
            Resonance {
                population: p,
                mean,
                sd,
            }
        })
        .collect();
    let evaluations = fits.iter().map(|f| f.evaluations).sum();
    Ok(FitReport {
        schema: SCHEMA,
        model: plan.model.name.clone(),
        citation: model.citation.clone(),
        effects: plan.model.effects.clone(),
        dataset: view.index.dataset.clone(),
        objective: plan.objective.clone(),
        parameters,
        channels,
        population,
        subjects,
        head_resonances_hz,
        evaluations,
    })
}

impl FitReport {
    /// The report as a readable table.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "model {} on dataset {} ({} subjects)",
            self.model,
            self.dataset,
            self.subjects.len()
        );
        let _ = writeln!(s, "  {}", self.citation);
        let _ = writeln!(
            s,
            "\n{:<14} {:>12} {:>12} {:>10}  unit",
            "parameter", "population", "mean", "sd"
        );
        for (name, p) in &self.parameters {
            let _ = writeln!(
                s,
                "{:<14} {:>12.4} {:>12.4} {:>10.4}  {}",
                name, p.population, p.mean, p.sd, p.unit
            );
        }
        let _ = writeln!(
            s,
            "\n{:<14} {:>12} {:>24} {:>10}",
            "channel", "population %", "subjects % (min–max)", "RMSD mean"
        );
        for (ch, c) in &self.channels {
            let _ = writeln!(
                s,
                "{:<14} {:>12.2} {:>11.2} – {:<10.2} {:>10.3}",
                ch,
                c.population_correlation_percent,
                c.correlation_percent_range[0],
                c.correlation_percent_range[1],
                c.rmsd_mean
            );
        }
        let _ = writeln!(
            s,
            "\nhead resonances (FFT of the fitted model's head response)"
        );
        for r in &self.head_resonances_hz {
            let _ = writeln!(
                s,
                "  {:>6.2} Hz population, {:.2} ± {:.2} Hz across subjects",
                r.population, r.mean, r.sd
            );
        }
        let _ = writeln!(
            s,
            "\n{:<8} {}",
            "subject",
            self.parameters
                .keys()
                .map(|k| format!("{k:>11}"))
                .collect::<String>()
                + "  correlation %"
        );
        for (id, t) in &self.subjects {
            let params: String = t
                .parameters
                .values()
                .map(|v| format!("{v:>11.1}"))
                .collect();
            let corr: Vec<String> = t
                .channels
                .iter()
                .map(|(c, f)| format!("{c} {:.1}", f.correlation_percent))
                .collect();
            let _ = writeln!(s, "{:<8} {}  {}", id, params, corr.join(", "));
        }
        let _ = writeln!(s, "\nmodel evaluations: {}", self.evaluations);
        s
    }
}
