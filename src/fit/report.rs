//! The fit report: what the bump study (seed 000) reported — parameters as
//! population value and mean ± SD across subjects, correlation per body
//! site, peaks of the FFT of the head response — and what it takes to trust
//! it ([`super::trust`]: bounds, standard errors and correlations, the
//! fitted model's modes and transmissibility peaks), as JSON for machines
//! and a table for people. Assembled from the appraised fits
//! ([`super::appraisal`]): nothing here simulates or refits.

use super::appraisal::{Appraised, AveragesAppraisal};
use super::bounds::Bound;
use super::comfort::{self, ComfortSummary, FitComfort};
use super::identifiability::STRONG_CORRELATION;
use super::search::FitPlan;
use super::trust::{
    self, nearest, FitAssessment, ModeSummary, PairSummary, ParameterAssessment, PeakSummary,
    SeedPeak, Spread,
};
use super::FitError;
use crate::metrics::mean_sd;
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
    /// Search bounds of the first search (log-spaced grid).
    pub bounds: [f64; 2],
    /// Bounds flags, standard errors, correlations.
    #[serde(flatten)]
    pub assessment: ParameterAssessment,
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
    /// Peaks of the FFT of the fitted model's head response to the measured
    /// seat input, Hz (they contain the input's spectrum).
    pub head_peaks_hz: Vec<f64>,
    /// Model evaluations spent.
    pub evaluations: u64,
    /// ISO 2631-1 comfort of the measured series and of the fitted model's
    /// predicted response.
    pub comfort: FitComfort,
    /// Bounds, standard errors, correlations, modes, transmissibility peaks.
    #[serde(flatten)]
    pub assessment: FitAssessment,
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

/// A peak of the FFT of the head response across subjects.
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
    /// Peaks of the FFT of the fitted model's head response to the measured
    /// seat input, ascending: they contain the input's own spectrum and are
    /// not resonances of the occupant (see `occupant_modes`).
    pub head_resonances_hz: Vec<Resonance>,
    /// Model evaluations over the whole fit.
    pub evaluations: u64,
    /// Modes of the fitted model (eigenvalues of its state matrix).
    pub occupant_modes: Vec<ModeSummary>,
    /// Seat-to-head transmissibility peaks of the fitted model.
    pub head_transmissibility_peaks: Vec<PeakSummary>,
    /// Seed 000's FFT head peaks beside this report's.
    pub fft_head_peaks_vs_seed_000: Vec<SeedPeak>,
    /// Parameter pairs with |ρ| > 0.95 in the population or a subject fit.
    pub strongly_correlated: Vec<PairSummary>,
    /// Per channel: ISO 2631-1 comfort measured and predicted by the fit,
    /// population and mean ± SD over subjects (of the averaged records).
    pub comfort: BTreeMap<String, ComfortSummary>,
    /// How the data were joined to the model (sites, masses, placement) and
    /// what looks wrong: `data_model` and `warnings`.
    #[serde(flatten)]
    pub contract: crate::contract::Contract,
}

/// The report of one appraised fit: what [`assemble`] makes of each.
fn target_report(plan: &FitPlan, one: &Appraised) -> TargetReport {
    let (fit, a) = (&one.fit, &one.appraisal);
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
    TargetReport {
        trials: a.trials,
        parameters: plan
            .free
            .iter()
            .cloned()
            .zip(fit.best.iter().copied())
            .collect(),
        channels,
        objective: fit.score.objective,
        head_peaks_hz: a.head_peaks_hz.clone(),
        evaluations: fit.evaluations,
        comfort: a.comfort.clone(),
        assessment: a.assessment.clone(),
    }
}

/// Builds the report of `plan`'s appraised fits ([`super::appraisal`]):
/// the population's and each subject's.
pub fn assemble(plan: &FitPlan, fits: &AveragesAppraisal) -> Result<FitReport, FitError> {
    let population = fits.population.as_ref().ok_or(FitError::NoPopulation)?;
    let population = target_report(plan, population);
    let subjects: BTreeMap<String, TargetReport> = fits
        .subjects
        .iter()
        .map(|(id, one)| (id.clone(), target_report(plan, one)))
        .collect();
    let model = &fits.model;
    let subj: Vec<&TargetReport> = subjects.values().collect();
    let sa: Vec<&FitAssessment> = subj.iter().map(|s| &s.assessment).collect();
    let mut parameters = BTreeMap::new();
    for (i, name) in plan.free.iter().enumerate() {
        let vals: Vec<f64> = subj.iter().map(|s| s.parameters[name]).collect();
        let (mean, sd) = mean_sd(&vals);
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
                assessment: trust::summarise_parameter(plan, i, &population.assessment, &sa),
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
                rmsd_mean: mean_sd(&rm).0,
            },
        );
    }
    let head_resonances_hz = population
        .head_peaks_hz
        .iter()
        .map(|&p| {
            let near: Vec<f64> = subj
                .iter()
                .filter_map(|s| nearest(&s.head_peaks_hz, p).map(|i| s.head_peaks_hz[i]))
                .collect();
            let (mean, sd) = mean_sd(&near);
            Resonance {
                population: p,
                mean,
                sd,
            }
        })
        .collect();
    let evaluations = population.evaluations + subj.iter().map(|s| s.evaluations).sum::<u64>();
    let subject_peaks: Vec<&[f64]> = subj.iter().map(|s| s.head_peaks_hz.as_slice()).collect();
    Ok(FitReport {
        occupant_modes: trust::summarise_modes(&population.assessment, &sa),
        head_transmissibility_peaks: trust::summarise_peaks(&population.assessment, &sa),
        fft_head_peaks_vs_seed_000: trust::versus_seed_000(
            &population.head_peaks_hz,
            &subject_peaks,
        ),
        strongly_correlated: trust::summarise_pairs(&population.assessment, &sa),
        comfort: comfort::summarise(
            &population.comfort,
            &subj.iter().map(|s| &s.comfort).collect::<Vec<_>>(),
        ),
        schema: SCHEMA,
        model: plan.model.name.clone(),
        citation: model.citation.clone(),
        effects: plan.model.effects.clone(),
        dataset: fits.dataset.clone(),
        objective: plan.objective.clone(),
        parameters,
        channels,
        population,
        subjects,
        head_resonances_hz,
        evaluations,
        contract: crate::contract::Contract::default(),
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
        s.push_str(&self.contract.to_table());
        let _ = writeln!(
            s,
            "\n{:<14} {:>12} {:>11} {:>12} {:>10}  {:<6} at bound (population; subjects lower/upper)",
            "parameter", "population", "± SE", "mean", "sd", "unit"
        );
        for (name, p) in &self.parameters {
            let a = &p.assessment;
            let _ = writeln!(
                s,
                "{:<14} {:>12.4} {:>11} {:>12.4} {:>10.4}  {:<6} {}; {} / {}",
                name,
                p.population,
                se_text(a.se, 4),
                p.mean,
                p.sd,
                p.unit,
                a.at_bound.map_or("-", Bound::name),
                a.subjects_at_lower,
                a.subjects_at_upper
            );
        }
        self.write_bounds(&mut s);
        self.write_identifiability(&mut s);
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
        self.write_resonances(&mut s);
        self.write_comfort(&mut s);
        let _ = writeln!(
            s,
            "\n{:<8} {}  correlation %   (< / >: at the lower / upper bound)",
            "subject",
            self.parameters
                .keys()
                .map(|k| format!("{:>20}", format!("{k} ± SE ")))
                .collect::<String>()
        );
        for (id, t) in &self.subjects {
            let params: String = t
                .assessment
                .parameter_details
                .values()
                .map(|p| {
                    let flag = match p.at_bound {
                        Some(Bound::Lower) => "<",
                        Some(Bound::Upper) => ">",
                        None => " ",
                    };
                    format!("{:>10.1} {:<8}{flag}", p.value, se_text(p.se, 1))
                })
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

/// `± value` with `digits` decimals, or `± n/a` when not identifiable.
fn se_text(se: Option<f64>, digits: usize) -> String {
    se.map_or("± n/a".into(), |v| format!("± {v:.digits$}"))
}

impl FitReport {
    fn write_bounds(&self, s: &mut String) {
        let Some(p) = self.parameters.values().next() else {
            return;
        };
        let a = &p.assessment;
        let span = (p.bounds[1] / p.bounds[0]).sqrt();
        let limit = (a.limits[1] / a.limits[0]).sqrt();
        let _ = writeln!(
            s,
            "\nbounds: first search default ÷ {span:.3} to default × {span:.3}; an optimum within a finest\n  \
             grid step of a bound (×{:.3} in the first search) is searched again with bounds re-centred on\n  \
             it and twice as wide (log), never beyond the physical limit default ÷ {limit:.0} to default × {limit:.0}",
            a.at_bound_factor
        );
        for (name, p) in &self.parameters {
            let a = &p.assessment;
            let fits = self.subjects.len() + 1;
            let at_limit = |side: Option<Bound>| match side {
                Some(Bound::Lower) => a.final_bounds[0] <= a.limits[0] * (1.0 + 1e-12),
                Some(Bound::Upper) => a.final_bounds[1] >= a.limits[1] * (1.0 - 1e-12),
                None => false,
            };
            let _ = writeln!(
                s,
                "  {name}: bounds widened in {} of {fits} fits; population fit searched {:.4} – {:.4} {}{}",
                a.widened_fits,
                a.final_bounds[0],
                a.final_bounds[1],
                p.unit,
                match a.at_bound {
                    Some(b) if at_limit(Some(b)) =>
                        format!(", ends at its {} bound = the physical limit", b.name()),
                    Some(b) => format!(", ends at its {} bound", b.name()),
                    None => String::new(),
                }
            );
        }
    }

    fn write_identifiability(&self, s: &mut String) {
        let pop = &self.population.assessment;
        let _ = writeln!(
            s,
            "\nSE: Gauss–Newton covariance at each optimum (finite-difference Jacobian of the residuals),\n  \
             scaled by the residual variance and n / n_eff, n_eff = n / (1 + 2 Σ ρ_k) from the residuals'\n  \
             autocorrelation; population fit: n = {}, n_eff = {:.1}",
            pop.residual_samples, pop.effective_samples
        );
        let names: Vec<&String> = self.parameters.keys().collect();
        let _ = writeln!(
            s,
            "correlation of the estimates (population fit)\n{:<10}{}",
            "",
            names.iter().map(|n| format!("{n:>8}")).collect::<String>()
        );
        for a in &names {
            let row: String = names
                .iter()
                .map(|b| {
                    if a == b {
                        format!("{:>8}", "1")
                    } else {
                        pop.parameter_details[*a].correlation[*b]
                            .map_or(format!("{:>8}", "n/a"), |r| format!("{r:>8.3}"))
                    }
                })
                .collect();
            let _ = writeln!(s, "  {a:<8}{row}");
        }
        if self.strongly_correlated.is_empty() {
            let _ = writeln!(s, "no pair with |ρ| > {STRONG_CORRELATION} in any fit");
        }
        for p in &self.strongly_correlated {
            let _ = writeln!(
                s,
                "|ρ| > {STRONG_CORRELATION}: {}–{} (population ρ = {}; {} of {} subject fits): not separately identifiable",
                p.a,
                p.b,
                p.population_rho.map_or("n/a".into(), |r| format!("{r:.3}")),
                p.subjects_flagged,
                self.subjects.len()
            );
        }
    }

    fn write_comfort(&self, s: &mut String) {
        if let Some(why) = &self.population.comfort.not_assessed {
            let _ = writeln!(s, "\ncomfort (ISO 2631-1): not assessed: {why}");
            return;
        }
        let _ = writeln!(
            s,
            "\ncomfort (ISO 2631-1 clause 6) of the averaged records: measured / predicted by the fitted model;\n  \
             population (mean ± SD across subjects)\n{:<8} {:<3} {:<46} {:<46} pred/meas",
            "channel", "w", "a_w m/s²", "VDV m/s^1.75"
        );
        let cell = |m: &Spread, p: &Option<Spread>| match p {
            Some(p) => format!(
                "{:.3} / {:.3} ({:.3} ± {:.3} / {:.3} ± {:.3})",
                m.population, p.population, m.mean, m.sd, p.mean, p.sd
            ),
            None => format!("{:.3} ({:.3} ± {:.3})", m.population, m.mean, m.sd),
        };
        for (name, c) in &self.comfort {
            let _ = writeln!(
                s,
                "{:<8} {:<3} {:<46} {:<46} {}",
                name,
                c.weighting.name(),
                cell(&c.a_w_measured, &c.a_w_predicted),
                cell(&c.vdv_measured, &c.vdv_predicted),
                c.a_w_ratio_population
                    .map_or("-".into(), |r| format!("{r:.3}"))
            );
        }
        if let Some(head) = self.population.comfort.channels.get("head") {
            if let Some(p) = &head.predicted {
                let bands: Vec<&str> = p.comfort.iter().map(|b| b.label()).collect();
                let _ = writeln!(
                    s,
                    "  predicted head a_w {:.3} m/s² (population): ISO 2631-1 Annex C \"{}\"",
                    p.metrics.a_w,
                    bands.join("\" / \"")
                );
            }
        }
    }

    fn write_resonances(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\noccupant modes (eigenvalues of the fitted model's state matrix): population; mean ± SD across subjects"
        );
        for (k, m) in self.occupant_modes.iter().enumerate() {
            let (f, z) = (&m.frequency_hz, &m.damping_ratio);
            let _ = writeln!(
                s,
                "  mode {}: f_n {:>6.3} Hz; {:.3} ± {:.3} Hz   damping ratio {:.3}; {:.3} ± {:.3}",
                k + 1,
                f.population,
                f.mean,
                f.sd,
                z.population,
                z.mean,
                z.sd
            );
        }
        let overdamped = &self.population.assessment.overdamped_decay_rates;
        if !overdamped.is_empty() {
            let _ = writeln!(
                s,
                "  overdamped (population fit): decay rates {overdamped:.3?} 1/s"
            );
        }
        let _ = writeln!(
            s,
            "seat-to-head transmissibility peaks (fitted model's frequency response, {}–{} Hz)",
            trust::PEAK_BAND_HZ[0],
            trust::PEAK_BAND_HZ[1]
        );
        for p in &self.head_transmissibility_peaks {
            let (f, g) = (&p.frequency_hz, &p.gain);
            let _ = writeln!(
                s,
                "  {:>6.3} Hz, gain {:.3}; {:.3} ± {:.3} Hz, gain {:.3} ± {:.3} across subjects",
                f.population, g.population, f.mean, f.sd, g.mean, g.sd
            );
        }
        let _ = writeln!(
            s,
            "peaks of the FFT of the fitted model's head response to the measured seat input\n  \
             (they contain the input's own spectrum: not resonances of the occupant)"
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
            "  seed 000's FFT head peaks against the nearest FFT peak here"
        );
        for p in &self.fft_head_peaks_vs_seed_000 {
            let here = p.fft_hz.map_or("no peak".into(), |f| {
                format!(
                    "{:.2} Hz population, {:.2} ± {:.2} Hz across subjects",
                    f.population, f.mean, f.sd
                )
            });
            let _ = writeln!(
                s,
                "  {:>6.2} ± {:.2} Hz (seed 000)  vs  {here}",
                p.seed_hz, p.seed_sd_hz
            );
        }
    }
}
