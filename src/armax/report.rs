//! The report of an ARMAX order search (seed 003): the ranked candidates,
//! the best one in full, and its seat-to-output transmissibility beside a
//! physical model's — as JSON and as a table.

use super::checks::{check_fit, root_moduli, Prefilter, Warning};
use super::search::{Criterion, Ranked};
use super::{ArmaxError, ArmaxFit, ArmaxOptions, BodeData, BodePeak, Orders, Termination};
use crate::dsp::ButterworthSpec;
use crate::fit::{FitError, ModelSpec};
use crate::preprocess::bias::HIGHPASS_ORDER;
use crate::preprocess::{Bias, Mode, ModeChoice};
use crate::targets::TargetStore;
use serde::Serialize;

/// What the preprocessing did, as the report states it, for the mode the
/// targets were made in and the low-pass asked for.
fn preprocessing(mode: Mode, lowpass: Option<ButterworthSpec>, bias: Bias) -> String {
    let filter = match lowpass {
        Some(spec) => format!(
            "zero-phase {}-order Butterworth low-pass at {} Hz (skipped when the manifest's \
            `filtered` says the data already are)",
            spec.order, spec.cutoff_hz
        ),
        None => "no filter".to_string(),
    };
    match mode {
        Mode::Transient => format!(
            "biodyn::preprocess per trial: pre-event bias removed, {filter}, onset-aligned, \
            longest common window"
        ),
        Mode::Continuous => {
            let bias = match bias {
                Bias::Mean => "the record's mean removed".to_string(),
                Bias::HighPass { cutoff_hz } => format!(
                    "the bias removed by a zero-phase {HIGHPASS_ORDER}-order Butterworth \
                    high-pass at {cutoff_hz} Hz (its edge transient cut as well)"
                ),
            };
            let edge = if lowpass.is_some() {
                ", the filter's edge transient cut at both ends"
            } else {
                ""
            };
            format!(
                "biodyn::preprocess per trial: {filter}{edge}, {bias}; no alignment, each \
                trial's whole record one experiment"
            )
        }
    }
}

/// Why a report could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The identified model's frequency response failed.
    #[error(transparent)]
    Armax(#[from] ArmaxError),
    /// The physical model of the comparison could not be built or evaluated.
    #[error("comparison model `{model}`")]
    Compare {
        /// Its name.
        model: String,
        /// Why.
        #[source]
        source: Box<FitError>,
    },
}

/// What a report shows beside the fits.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportSettings {
    /// Output channel (the input is the targets' input).
    pub output: String,
    /// Ranking criterion.
    pub criterion: Criterion,
    /// Estimation settings of the candidates.
    pub options: ArmaxOptions,
    /// Library model whose transmissibility is shown beside the identified one.
    pub compare_model: String,
    /// Frequencies of the transmissibility curves, 0 Hz to Nyquist (>= 2).
    pub bode_points: usize,
    /// The low-pass the targets were preprocessed with (`None`: unfiltered).
    pub lowpass: Option<ButterworthSpec>,
    /// How continuous records' bias was removed.
    pub bias: Bias,
    /// How the low-pass was chosen.
    pub lowpass_choice: LowpassChoice,
    /// The mode the targets were preprocessed in, and why (normally the store's; the one chosen
    /// before the low-pass when the low-pass follows from the mode).
    pub preprocessing_mode: ModeChoice,
    /// The manifest's `filtered` as JSON text, `None` when it is null (raw data).
    pub data_filtered: Option<String>,
}

/// Whether the low-pass followed from the kind of data or from `--lowpass-hz`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Chosen {
    /// From the preprocessing mode: transient sets 15 Hz, continuous ones none.
    Auto,
    /// Given on the command line.
    Given,
}

/// The low-pass of the report: its cut-off, how it was chosen and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LowpassChoice {
    /// Cut-off of the zero-phase low-pass applied to input and output, Hz; `None`: none applied
    /// (raw records, or data that came filtered).
    pub cutoff_hz: Option<f64>,
    /// `auto` or `given`.
    pub chosen: Chosen,
    /// Why, in words.
    pub reason: String,
}

/// The JSON report of `coordinator armax` (its fields are documented in
/// README.md, "ARMAX").
#[derive(Serialize)]
pub struct Report {
    dataset: String,
    fs_hz: f64,
    input: String,
    output: String,
    preprocessing: String,
    /// Transient (onset-aligned) or continuous (whole records), and why.
    preprocessing_mode: ModeChoice,
    /// Continuous records' bias removal asked for: `mean` or `highpass:F` (Hz).
    bias: String,
    /// The low-pass applied, how it was chosen and why.
    lowpass: LowpassChoice,
    /// Failed checks of the best model's noise model ([`super::checks`]).
    warnings: Vec<Warning>,
    trials: Vec<TrialInfo>,
    criterion: &'static str,
    estimation_trials: Vec<String>,
    held_out_trial: Option<String>,
    options: ArmaxOptions,
    best: Best,
    candidates: Vec<Candidate>,
    transmissibility: Transmissibility,
}

#[derive(Serialize)]
struct TrialInfo {
    id: String,
    samples: usize,
}

/// The winning candidate in full.
#[derive(Serialize)]
struct Best {
    na: usize,
    nb: usize,
    nc: usize,
    nk: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    a_std_errors: Vec<f64>,
    b_std_errors: Vec<f64>,
    c_std_errors: Vec<f64>,
    fit_percent_prediction: Vec<f64>,
    fit_percent_simulation: Vec<f64>,
    aic: f64,
    bic: f64,
    fpe: f64,
    loss: f64,
    noise_variance: f64,
    held_out_loss: Option<f64>,
    n_samples: usize,
    start: usize,
    iterations: usize,
    termination: Termination,
    residual_autocorrelation_exceedances: usize,
    residual_cross_correlation_exceedances: usize,
    /// Largest modulus of the roots of `C(z)`; `None` for `nc = 0` or roots not computable.
    c_max_root_modulus: Option<f64>,
}

/// One row of the ranking.
#[derive(Serialize)]
struct Candidate {
    rank: usize,
    na: usize,
    nb: usize,
    nc: usize,
    nk: usize,
    parameters: usize,
    score: f64,
    aic: f64,
    bic: f64,
    fpe: f64,
    loss: f64,
    held_out_loss: Option<f64>,
    fit_percent_prediction: Vec<f64>,
    fit_percent_simulation: Vec<f64>,
    iterations: usize,
    termination: Termination,
}

/// One curve with its peak.
#[derive(Serialize)]
struct Curve {
    model: String,
    freq_hz: Vec<f64>,
    magnitude: Vec<f64>,
    phase_deg: Vec<f64>,
    peak: Option<BodePeak>,
}

#[derive(Serialize)]
struct Transmissibility {
    identified: Curve,
    physical: Curve,
}

impl ReportSettings {
    /// What filtered the records before the estimation: the manifest's `filtered` when not null
    /// (the preprocessing then skips its own low-pass), else the low-pass applied, if any.
    pub fn prefilter(&self) -> Prefilter {
        match (&self.data_filtered, self.lowpass_choice.cutoff_hz) {
            (Some(how), _) => Prefilter::Manifest(how.clone()),
            (None, Some(hz)) => Prefilter::LowPass(hz),
            (None, None) => Prefilter::None,
        }
    }
}

impl Report {
    /// The report of candidate `fits` (in candidate order) ranked as
    /// `ranked` (best first), estimated on `estimation` and scored on
    /// `held_out` targets of `store`.
    pub fn build(
        store: &TargetStore,
        estimation: &[usize],
        held_out: &[usize],
        fits: &[ArmaxFit],
        ranked: &[Ranked],
        settings: &ReportSettings,
    ) -> Result<Self, ReportError> {
        let winner = &fits[ranked[0].index];
        let targets = &store.index().targets;
        let ids =
            |ts: &[usize]| -> Vec<String> { ts.iter().map(|&t| targets[t].id.clone()).collect() };
        Ok(Report {
            dataset: store.index().dataset.clone(),
            fs_hz: store.index().fs_hz,
            input: store.index().input.clone(),
            output: settings.output.clone(),
            preprocessing: preprocessing(
                settings.preprocessing_mode.mode,
                settings.lowpass,
                settings.bias,
            ),
            preprocessing_mode: settings.preprocessing_mode.clone(),
            bias: settings.bias.to_string(),
            lowpass: settings.lowpass_choice.clone(),
            warnings: check_fit(winner, &settings.prefilter()),
            trials: estimation
                .iter()
                .chain(held_out)
                .map(|&t| TrialInfo {
                    id: targets[t].id.clone(),
                    samples: targets[t].len,
                })
                .collect(),
            criterion: settings.criterion.name(),
            estimation_trials: ids(estimation),
            held_out_trial: ids(held_out).pop(),
            options: settings.options.clone(),
            best: best(winner),
            candidates: ranked
                .iter()
                .enumerate()
                .map(|(i, r)| candidate(i + 1, r, &fits[r.index]))
                .collect(),
            transmissibility: transmissibility(store, winner, estimation[0], settings)?,
        })
    }
}

/// Splits `[a…, b…, c…]` (parameters or their standard errors) by the orders.
fn split3(v: &[f64], o: Orders) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (a, rest) = v.split_at(o.na);
    let (b, c) = rest.split_at(o.nb);
    (a.to_vec(), b.to_vec(), c.to_vec())
}

fn best(fit: &ArmaxFit) -> Best {
    let o = fit.orders;
    let (a, b, c) = split3(&fit.parameters, o);
    let (a_se, b_se, c_se) = split3(&fit.std_errors, o);
    Best {
        na: o.na,
        nb: o.nb,
        nc: o.nc,
        nk: o.nk,
        a,
        b,
        c,
        a_std_errors: a_se,
        b_std_errors: b_se,
        c_std_errors: c_se,
        fit_percent_prediction: fit.fit_percent_prediction.clone(),
        fit_percent_simulation: fit.fit_percent_simulation.clone(),
        aic: fit.aic,
        bic: fit.bic,
        fpe: fit.fpe,
        loss: fit.loss,
        noise_variance: fit.noise_variance,
        held_out_loss: fit.held_out_loss,
        n_samples: fit.n_samples,
        start: fit.start,
        iterations: fit.iterations,
        termination: fit.termination,
        residual_autocorrelation_exceedances: fit.residuals.autocorrelation_exceedances(),
        residual_cross_correlation_exceedances: fit.residuals.cross_correlation_exceedances(),
        c_max_root_modulus: root_moduli(&fit.model.c).and_then(|m| m.first().copied()),
    }
}

fn candidate(rank: usize, r: &Ranked, fit: &ArmaxFit) -> Candidate {
    let o = r.orders;
    Candidate {
        rank,
        na: o.na,
        nb: o.nb,
        nc: o.nc,
        nk: o.nk,
        parameters: o.parameters(),
        score: r.score,
        aic: fit.aic,
        bic: fit.bic,
        fpe: fit.fpe,
        loss: fit.loss,
        held_out_loss: fit.held_out_loss,
        fit_percent_prediction: fit.fit_percent_prediction.clone(),
        fit_percent_simulation: fit.fit_percent_simulation.clone(),
        iterations: fit.iterations,
        termination: fit.termination,
    }
}

fn curve(model: String, bode: BodeData) -> Curve {
    let peak = bode.peak();
    Curve {
        model,
        freq_hz: bode.freq_hz,
        magnitude: bode.magnitude,
        phase_deg: bode.phase_deg,
        peak,
    }
}

/// The identified model's and the physical model's seat-to-`output` transmissibility on the
/// same frequencies, 0 Hz to Nyquist; the physical model gets the masses of target `trial`.
fn transmissibility(
    store: &TargetStore,
    fit: &ArmaxFit,
    trial: usize,
    settings: &ReportSettings,
) -> Result<Transmissibility, ReportError> {
    let fs = store.index().fs_hz;
    let identified = fit.model.bode(fs, settings.bode_points)?;
    let compare = |source: FitError| ReportError::Compare {
        model: settings.compare_model.clone(),
        source: Box::new(source),
    };
    let physical = ModelSpec::named(&settings.compare_model)
        .build(&store.view(), trial)
        .map_err(compare)?;
    let response = physical
        .transmissibility(&settings.output, &identified.freq_hz)
        .map_err(|e| compare(e.into()))?;
    let physical = BodeData {
        freq_hz: identified.freq_hz.clone(),
        magnitude: response.iter().map(|r| r.0).collect(),
        phase_deg: response.iter().map(|r| r.1).collect(),
    };
    Ok(Transmissibility {
        identified: curve(format!("ARMAX{}", fit.orders), identified),
        physical: curve(settings.compare_model.clone(), physical),
    })
}

fn list(v: &[f64], digits: usize) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.digits$}")).collect();
    s.join(" ")
}

fn with_se(v: &[f64], se: &[f64]) -> String {
    let s: Vec<String> = v
        .iter()
        .zip(se)
        .map(|(x, e)| format!("{x:.5}±{e:.5}"))
        .collect();
    s.join(" ")
}

fn peak_text(p: &Option<BodePeak>) -> String {
    p.map_or_else(
        || "none".into(),
        |p| format!("{:.3} at {:.2} Hz", p.magnitude, p.freq_hz),
    )
}

impl Report {
    /// The readable summary: the `top` candidates, the best one in full, its
    /// transmissibility beside the physical model's.
    pub fn to_table(&self, top: usize) -> String {
        let mut s = String::new();
        self.write_header(&mut s);
        self.write_candidates(&mut s, top);
        self.write_best(&mut s);
        self.write_transmissibility(&mut s);
        s
    }

    /// The data, the criterion and the low-pass filter.
    fn write_header(&self, s: &mut String) {
        use std::fmt::Write;
        let trials: Vec<String> = self
            .trials
            .iter()
            .map(|t| format!("{} ({} samples)", t.id, t.samples))
            .collect();
        let _ = writeln!(
            s,
            "ARMAX {} -> {}, dataset {} at {} Hz, trials {}",
            self.input,
            self.output,
            self.dataset,
            self.fs_hz,
            trials.join(", ")
        );
        let _ = writeln!(
            s,
            "criterion {}; estimated on {}{}; tolerance {} %, {} iterations at most",
            self.criterion,
            self.estimation_trials.join(", "),
            self.held_out_trial
                .as_ref()
                .map_or_else(String::new, |t| format!("; scored on held-out trial {t}")),
            self.options.tolerance_percent,
            self.options.max_iterations
        );
        let _ = writeln!(
            s,
            "low-pass {} ({}: {})",
            self.lowpass
                .cutoff_hz
                .map_or_else(|| "none".to_string(), |hz| format!("{hz} Hz")),
            match self.lowpass.chosen {
                Chosen::Auto => "auto",
                Chosen::Given => "given",
            },
            self.lowpass.reason
        );
    }

    /// The `top` candidates, ranked.
    fn write_candidates(&self, s: &mut String, top: usize) {
        use std::fmt::Write;
        let _ = writeln!(
            s,
            "\n{:>4} {:>3} {:>3} {:>3} {:>3} {:>5} {:>13} {:>13} {:>11} {:>11} {:>9} {:>9} {:>5}",
            "rank",
            "na",
            "nb",
            "nc",
            "nk",
            "par",
            "AIC",
            "BIC",
            "FPE",
            "held-out",
            "pred %",
            "sim %",
            "iter"
        );
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        for c in self.candidates.iter().take(top) {
            let _ = writeln!(
                s,
                "{:>4} {:>3} {:>3} {:>3} {:>3} {:>5} {:>13.3} {:>13.3} {:>11.4e} {:>11} {:>9.2} {:>9.2} {:>5}",
                c.rank,
                c.na,
                c.nb,
                c.nc,
                c.nk,
                c.parameters,
                c.aic,
                c.bic,
                c.fpe,
                c.held_out_loss.map_or_else(|| "-".into(), |v| format!("{v:.4e}")),
                mean(&c.fit_percent_prediction),
                mean(&c.fit_percent_simulation),
                c.iterations
            );
        }
        if self.candidates.len() > top {
            let _ = writeln!(s, "({} candidates in all)", self.candidates.len());
        }
    }

    /// The best candidate's polynomials, fit and checks.
    fn write_best(&self, s: &mut String) {
        use std::fmt::Write;
        let b = &self.best;
        let _ = writeln!(
            s,
            "\nbest [{} {} {} {}] ({} iterations, {:?})",
            b.na, b.nb, b.nc, b.nk, b.iterations, b.termination
        );
        let _ = writeln!(s, "  a = {}", with_se(&b.a, &b.a_std_errors));
        let _ = writeln!(s, "  b = {}", with_se(&b.b, &b.b_std_errors));
        let _ = writeln!(s, "  c = {}", with_se(&b.c, &b.c_std_errors));
        let _ = writeln!(
            s,
            "  fit % prediction {} / simulation {} (per estimation trial)",
            list(&b.fit_percent_prediction, 2),
            list(&b.fit_percent_simulation, 2)
        );
        let _ = writeln!(
            s,
            "  C roots: largest modulus {}",
            b.c_max_root_modulus
                .map_or_else(|| "none".to_string(), |m| format!("{m:.4}"))
        );
        if self.warnings.is_empty() {
            let _ = writeln!(
                s,
                "  checks: C invertible, residuals white and independent of the input"
            );
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {}", w.message);
        }
    }

    /// The identified transmissibility beside the physical model's.
    fn write_transmissibility(&self, s: &mut String) {
        use std::fmt::Write;
        let t = &self.transmissibility;
        let _ = writeln!(
            s,
            "\nseat-to-{} transmissibility, peak gain: identified {}, {} {}",
            self.output,
            peak_text(&t.identified.peak),
            t.physical.model,
            peak_text(&t.physical.peak)
        );
        let _ = writeln!(
            s,
            "{:>8} {:>10} {:>10} {:>10} {:>10}",
            "f Hz", "|H| ARMAX", "deg", "|H| model", "deg"
        );
        let n = t.identified.freq_hz.len();
        let step = n.div_ceil(16).max(1);
        for i in (0..n).step_by(step).chain(std::iter::once(n - 1)) {
            let _ = writeln!(
                s,
                "{:>8.3} {:>10.4} {:>10.1} {:>10.4} {:>10.1}",
                t.identified.freq_hz[i],
                t.identified.magnitude[i],
                t.identified.phase_deg[i],
                t.physical.magnitude[i],
                t.physical.phase_deg[i]
            );
        }
    }
}
