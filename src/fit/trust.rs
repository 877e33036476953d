//! What makes a fit trustworthy, computed from its final optimum whatever
//! the search: whether a parameter ended at a search bound
//! ([`super::bounds`]), the parameters' standard errors and correlations
//! ([`super::identifiability`]), and the resonances of the fitted model —
//! its modes (eigenvalues of the state matrix) and its seat-to-head
//! transmissibility peaks ([`crate::model::modes`]) — per fit and as
//! population value and mean ± SD over subjects.

use super::bounds::{finest_step, limits, Bound};
use super::identifiability;
use super::search::{FitPlan, TargetFit};
use super::{FitError, TargetView};
use crate::model::{Mode, TransmissibilityPeak};
use serde::Serialize;
use std::collections::BTreeMap;

/// Band of the transmissibility peak search, Hz (the bump study's FFT band).
pub const PEAK_BAND_HZ: [f64; 2] = [0.5, 20.0];

/// Seed 000's head resonances (FFT of its fitted model's head response):
/// (Hz, SD Hz).
pub const SEED_000_HEAD_PEAKS_HZ: [(f64, f64); 3] = [(3.1, 0.15), (6.9, 0.19), (13.5, 0.23)];

/// One free parameter of one fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParameterFit {
    /// Fitted value.
    pub value: f64,
    /// Standard error (`null`: not identifiable).
    pub se: Option<f64>,
    /// The search bound it ended at (within a finest grid step), if any.
    pub at_bound: Option<Bound>,
    /// Bounds of the final search.
    pub bounds: [f64; 2],
    /// Correlation with each other free parameter (`null`: singular).
    pub correlation: BTreeMap<String, Option<f64>>,
}

/// Two parameters whose estimates correlate with |ρ| >
/// [`identifiability::STRONG_CORRELATION`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrelatedPair {
    /// First parameter (alphabetical).
    pub a: String,
    /// Second parameter.
    pub b: String,
    /// Their correlation.
    pub rho: f64,
}

/// The assessment of one fit (flattened into its report).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitAssessment {
    /// Per free parameter: value, SE, bound, correlations.
    pub parameter_details: BTreeMap<String, ParameterFit>,
    /// Times the search bounds were re-centred and widened.
    pub widenings: usize,
    /// Residual samples N behind the standard errors.
    pub residual_samples: usize,
    /// Their effective number of independent samples Σ n_eff.
    pub effective_samples: f64,
    /// Pairs with |ρ| > 0.95.
    pub strongly_correlated: Vec<CorrelatedPair>,
    /// Oscillating modes of the fitted model, ascending.
    pub modes: Vec<Mode>,
    /// Decay rates (1/s) of its overdamped (real) eigenvalues.
    pub overdamped_decay_rates: Vec<f64>,
    /// Seat-to-head transmissibility peaks of the fitted model, 0.5–20 Hz.
    pub head_transmissibility_peaks: Vec<TransmissibilityPeak>,
}

/// Assesses one fit at its optimum.
pub fn assess(
    plan: &FitPlan,
    view: &TargetView,
    fit: &TargetFit,
) -> Result<FitAssessment, FitError> {
    let id = identifiability::of_fit(plan, view, fit.target, &fit.best)?;
    let mut model = plan.model.build(view, fit.target)?;
    for (name, v) in plan.free.iter().zip(&fit.best) {
        model.set_param(name, *v)?;
    }
    let modes = model.modes()?;
    let head_transmissibility_peaks = if model.site_index("head").is_ok() {
        model.transmissibility_peaks("head", PEAK_BAND_HZ[0], PEAK_BAND_HZ[1])?
    } else {
        Vec::new()
    };
    let names = &plan.free;
    let parameter_details = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let correlation = names
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(j, other)| (other.clone(), id.correlation.as_ref().map(|c| c[i][j])))
                .collect();
            (
                name.clone(),
                ParameterFit {
                    value: fit.best[i],
                    se: id.se[i],
                    at_bound: fit.at_bound[i],
                    bounds: fit.bounds[i],
                    correlation,
                },
            )
        })
        .collect();
    let mut strongly_correlated: Vec<CorrelatedPair> = id
        .strong_pairs()
        .into_iter()
        .map(|(i, j, rho)| {
            let (a, b) = if names[i] <= names[j] { (i, j) } else { (j, i) };
            CorrelatedPair {
                a: names[a].clone(),
                b: names[b].clone(),
                rho,
            }
        })
        .collect();
    strongly_correlated.sort_by(|x, y| (&x.a, &x.b).cmp(&(&y.a, &y.b)));
    Ok(FitAssessment {
        parameter_details,
        widenings: fit.widenings,
        residual_samples: id.samples,
        effective_samples: id.effective_samples,
        strongly_correlated,
        modes: modes.oscillating,
        overdamped_decay_rates: modes.overdamped_decay_rates,
        head_transmissibility_peaks,
    })
}

/// A quantity as population value and mean ± SD over subjects.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Of the population fit.
    pub population: f64,
    /// Mean over the subject fits.
    pub mean: f64,
    /// Their sample standard deviation.
    pub sd: f64,
    /// Subject fits that have it.
    pub subjects: usize,
}

impl Spread {
    /// `population` and the spread of `values` (NaN mean and SD for none).
    pub fn of(population: f64, values: &[f64]) -> Self {
        let (mean, sd) = mean_sd(values);
        Spread {
            population,
            mean,
            sd,
            subjects: values.len(),
        }
    }
}

use crate::metrics::mean_sd;

/// Index of the value of `v` nearest to `x`.
pub fn nearest(v: &[f64], x: f64) -> Option<usize> {
    (0..v.len()).min_by(|&a, &b| (v[a] - x).abs().total_cmp(&(v[b] - x).abs()))
}

/// A mode across subjects (each subject's mode nearest in frequency).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModeSummary {
    /// Undamped natural frequency, Hz.
    pub frequency_hz: Spread,
    /// Damping ratio.
    pub damping_ratio: Spread,
}

/// A transmissibility peak across subjects (each subject's nearest peak).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeakSummary {
    /// Frequency, Hz.
    pub frequency_hz: Spread,
    /// Gain |H|.
    pub gain: Spread,
}

/// Seed 000's FFT peak beside this report's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedPeak {
    /// Seed 000's value, Hz.
    pub seed_hz: f64,
    /// Seed 000's SD, Hz.
    pub seed_sd_hz: f64,
    /// The FFT peak nearest to it: the population fit's, and each
    /// subject's nearest (`null` without peaks).
    pub fft_hz: Option<Spread>,
}

/// Across subjects, matched to the population's by nearest frequency.
fn matched<T>(
    population: &[T],
    subjects: &[&[T]],
    freq: impl Fn(&T) -> f64,
    other: impl Fn(&T) -> f64,
) -> Vec<(Spread, Spread)> {
    population
        .iter()
        .map(|p| {
            let near: Vec<&T> = subjects
                .iter()
                .filter_map(|s| {
                    let f: Vec<f64> = s.iter().map(&freq).collect();
                    nearest(&f, freq(p)).map(|i| &s[i])
                })
                .collect();
            let fs: Vec<f64> = near.iter().map(|m| freq(m)).collect();
            let os: Vec<f64> = near.iter().map(|m| other(m)).collect();
            (Spread::of(freq(p), &fs), Spread::of(other(p), &os))
        })
        .collect()
}

/// The population's modes with each subject's nearest mode.
pub fn summarise_modes(
    population: &FitAssessment,
    subjects: &[&FitAssessment],
) -> Vec<ModeSummary> {
    let s: Vec<&[Mode]> = subjects.iter().map(|a| a.modes.as_slice()).collect();
    matched(
        &population.modes,
        &s,
        |m| m.frequency_hz,
        |m| m.damping_ratio,
    )
    .into_iter()
    .map(|(frequency_hz, damping_ratio)| ModeSummary {
        frequency_hz,
        damping_ratio,
    })
    .collect()
}

/// The population's transmissibility peaks with each subject's nearest.
pub fn summarise_peaks(
    population: &FitAssessment,
    subjects: &[&FitAssessment],
) -> Vec<PeakSummary> {
    let s: Vec<&[TransmissibilityPeak]> = subjects
        .iter()
        .map(|a| a.head_transmissibility_peaks.as_slice())
        .collect();
    matched(
        &population.head_transmissibility_peaks,
        &s,
        |p| p.frequency_hz,
        |p| p.gain,
    )
    .into_iter()
    .map(|(frequency_hz, gain)| PeakSummary { frequency_hz, gain })
    .collect()
}

/// Seed 000's three FFT peaks, each with the nearest FFT peak of the
/// population fit and of every subject fit.
pub fn versus_seed_000(population: &[f64], subjects: &[&[f64]]) -> Vec<SeedPeak> {
    SEED_000_HEAD_PEAKS_HZ
        .iter()
        .map(|&(seed_hz, seed_sd_hz)| {
            let fft_hz = nearest(population, seed_hz).map(|i| {
                let near: Vec<f64> = subjects
                    .iter()
                    .filter_map(|s| nearest(s, seed_hz).map(|j| s[j]))
                    .collect();
                Spread::of(population[i], &near)
            });
            SeedPeak {
                seed_hz,
                seed_sd_hz,
                fft_hz,
            }
        })
        .collect()
}

/// Bounds and identifiability of one parameter across the fits (flattened
/// into its summary).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParameterAssessment {
    /// The bound the population fit ended at, if any.
    pub at_bound: Option<Bound>,
    /// Standard error of the population fit (`null`: not identifiable).
    pub se: Option<f64>,
    /// Mean standard error of the subject fits.
    pub subject_se_mean: Option<f64>,
    /// Correlations of the population fit with the other parameters.
    pub correlation: BTreeMap<String, Option<f64>>,
    /// Subject fits that ended at the lower bound.
    pub subjects_at_lower: usize,
    /// Subject fits that ended at the upper bound.
    pub subjects_at_upper: usize,
    /// Fits (population and subjects) whose bounds were widened.
    pub widened_fits: usize,
    /// Bounds of the population fit's final search.
    pub final_bounds: [f64; 2],
    /// The physical limit of widening: [default / limit, default · limit].
    pub limits: [f64; 2],
    /// In the first search, a value within this factor of a bound is at it
    /// (one step of the finest grid level).
    pub at_bound_factor: f64,
}

/// The assessment of parameter `i` of the plan across the fits.
pub fn summarise_parameter(
    plan: &FitPlan,
    i: usize,
    population: &FitAssessment,
    subjects: &[&FitAssessment],
) -> ParameterAssessment {
    let name = &plan.free[i];
    let first = [
        plan.defaults[i] / plan.options.span,
        plan.defaults[i] * plan.options.span,
    ];
    let p = &population.parameter_details[name];
    let of = |a: &&FitAssessment| a.parameter_details[name].clone();
    let subj: Vec<ParameterFit> = subjects.iter().map(of).collect();
    let count = |b: Bound| subj.iter().filter(|s| s.at_bound == Some(b)).count();
    let ses: Option<Vec<f64>> = subj.iter().map(|s| s.se).collect();
    ParameterAssessment {
        at_bound: p.at_bound,
        se: p.se,
        subject_se_mean: ses.filter(|v| !v.is_empty()).map(|v| mean_sd(&v).0),
        correlation: p.correlation.clone(),
        subjects_at_lower: count(Bound::Lower),
        subjects_at_upper: count(Bound::Upper),
        widened_fits: std::iter::once(p)
            .chain(&subj)
            .filter(|s| s.bounds != first)
            .count(),
        final_bounds: p.bounds,
        limits: limits(&plan.options.bound_rule(), &plan.defaults)[i],
        at_bound_factor: finest_step(&plan.options.bound_rule(), first).exp(),
    }
}

/// A strongly correlated pair across the fits.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairSummary {
    /// First parameter (alphabetical).
    pub a: String,
    /// Second parameter.
    pub b: String,
    /// Correlation in the population fit (`null`: singular).
    pub population_rho: Option<f64>,
    /// Subject fits in which |ρ| > 0.95.
    pub subjects_flagged: usize,
}

/// Every pair flagged in the population fit or in a subject fit.
pub fn summarise_pairs(
    population: &FitAssessment,
    subjects: &[&FitAssessment],
) -> Vec<PairSummary> {
    let mut pairs: BTreeMap<(String, String), usize> = BTreeMap::new();
    for p in &population.strongly_correlated {
        pairs.entry((p.a.clone(), p.b.clone())).or_insert(0);
    }
    for s in subjects {
        for p in &s.strongly_correlated {
            *pairs.entry((p.a.clone(), p.b.clone())).or_insert(0) += 1;
        }
    }
    pairs
        .into_iter()
        .map(|((a, b), subjects_flagged)| PairSummary {
            population_rho: population.parameter_details[&a].correlation[&b],
            a,
            b,
            subjects_flagged,
        })
        .collect()
}
