//! SVG plots of a fit (`coordinator --plots DIR`): per target (population
//! and subject averages) and channel, the measured average (± 2 SE)
//! against the fitted model with the residual on its own axis
//! ([`timeseries`]), and the seat-to-site transmissibility of the fitted
//! model beside the data's H1 estimate ([`transmissibility`]).
//!
//! The data's H1 is `Pxy / Pxx` of the average's whole record (one
//! rectangular segment: the bump responses are transients that start and
//! end near rest), shown only where the data allow: bins between
//! [`F_LO_HZ`] and [`F_HI_HZ`] where the input's PSD is at least
//! [`H1_MIN_INPUT`] of its largest value there (elsewhere the input has no
//! energy and the ratio is noise over noise).

mod timeseries;
mod transmissibility;

use super::{svg, PlotError, Svg};
use crate::dsp::spectrum::{Complex, Welch};
use crate::fit::report::FitReport;
use crate::fit::{FitError, FitPlan, TargetKind, TargetView};
use crate::sim::simulate_with;

/// The plots' file names, in order: time series, transmissibility.
pub const FILES: [&str; 2] = ["fit_timeseries.svg", "fit_transmissibility.svg"];

/// Lowest frequency of the transmissibility plot, Hz.
pub const F_LO_HZ: f64 = 0.5;
/// Highest frequency of the transmissibility plot, Hz (below Nyquist).
pub const F_HI_HZ: f64 = 20.0;
/// Smallest input PSD, relative to its largest in the band, at which the
/// data's H1 is shown.
pub const H1_MIN_INPUT: f64 = 0.01;
/// Frequencies of the model's transmissibility curve (log-spaced).
const MODEL_FREQS: usize = 400;

/// What the fit's plots show, `[target][channel][sample or bin]`.
#[derive(Clone, Debug, PartialEq)]
pub struct FitPlotData {
    /// Dataset name.
    pub dataset: String,
    /// Model name.
    pub model: String,
    /// Scored channels (the objective's).
    pub channels: Vec<String>,
    /// Target ids, in the plan's order (population first as fitted).
    pub targets: Vec<String>,
    /// Time of each sample of each target, s.
    pub time_s: Vec<Vec<f64>>,
    /// Measured averages, m/s².
    pub measured: Vec<Vec<Vec<f64>>>,
    /// Their standard errors, m/s².
    pub se: Vec<Vec<Vec<f64>>>,
    /// The fitted model's response to each target's measured input, m/s².
    pub fitted: Vec<Vec<Vec<f64>>>,
    /// Frequencies of the model's transmissibility, Hz.
    pub freq_hz: Vec<f64>,
    /// The fitted model's transmissibility gain at `freq_hz`.
    pub model_gain: Vec<Vec<Vec<f64>>>,
    /// The data's H1 gain `(Hz, |H1|)` where the data allow.
    pub h1: Vec<Vec<Vec<(f64, f64)>>>,
}

impl FitPlotData {
    /// Simulates the fitted model of `report` (from `plan` on `view`) for
    /// every target of the plan and estimates the data's H1.
    pub fn new(plan: &FitPlan, view: &TargetView, report: &FitReport) -> Result<Self, PlotError> {
        let channels = plan.objective.channels();
        let fs = view.index.fs_hz;
        let hi = F_HI_HZ.min(0.45 * fs);
        let freq_hz: Vec<f64> = (0..MODEL_FREQS)
            .map(|i| F_LO_HZ * (hi / F_LO_HZ).powf(i as f64 / (MODEL_FREQS - 1) as f64))
            .collect();
        let mut data = FitPlotData {
            dataset: report.dataset.clone(),
            model: report.model.clone(),
            channels,
            targets: Vec::new(),
            time_s: Vec::new(),
            measured: Vec::new(),
            se: Vec::new(),
            fitted: Vec::new(),
            freq_hz,
            model_gain: Vec::new(),
            h1: Vec::new(),
        };
        for &t in &plan.targets {
            let meta = view.meta(t).map_err(|e| fit_error("?", e.into()))?;
            let id = meta.id.clone();
            let fitted = match meta.kind {
                TargetKind::Population => Some(&report.population),
                _ => report.subjects.get(&id),
            }
            .ok_or_else(|| PlotError::Data(format!("the report has no fit of target `{id}`")))?;
            data.push_target(plan, view, t, &fitted.parameters)
                .map_err(|e| fit_error(&id, e))?;
            data.targets.push(id);
        }
        Ok(data)
    }

    fn push_target(
        &mut self,
        plan: &FitPlan,
        view: &TargetView,
        t: usize,
        parameters: &std::collections::BTreeMap<String, f64>,
    ) -> Result<(), FitError> {
        let fs = view.index.fs_hz;
        let mut model = plan.model.build(view, t)?;
        for name in &plan.free {
            let v = parameters
                .get(name)
                .copied()
                .ok_or_else(|| FitError::Plan(format!("the report has no value of `{name}`")))?;
            model.set_param(name, v)?;
        }
        let input = view.input(t)?;
        let r = simulate_with(&model, &model.values(), fs, input)?;
        let (mut measured, mut se, mut fitted, mut gain, mut h1) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut welch = Welch::periodogram(fs, input.len())?;
        let bins = welch.freqs();
        let n = welch.n_freqs();
        for ch in &self.channels {
            let c = view.require_channel(ch)?;
            let y = view.output(t, c)?;
            let site = r
                .site(ch)
                .ok_or_else(|| FitError::Plan(format!("the model has no site `{ch}`")))?;
            measured.push(y.to_vec());
            se.push(view.se(t, c)?.to_vec());
            fitted.push(site.to_vec());
            gain.push(
                model
                    .transmissibility(ch, &self.freq_hz)?
                    .into_iter()
                    .map(|(g, _)| g)
                    .collect(),
            );
            let (mut pxx, mut pyy) = (vec![0.0; n], vec![0.0; n]);
            let mut pxy = vec![Complex::new(0.0, 0.0); n];
            welch.cross_into(input, y, &mut pxx, &mut pyy, &mut pxy)?;
            let in_band = |f: f64| f >= F_LO_HZ && f <= F_HI_HZ.min(0.45 * fs);
            let top = bins
                .iter()
                .zip(&pxx)
                .filter(|(f, _)| in_band(**f))
                .fold(0.0f64, |m, (_, p)| m.max(*p));
            h1.push(
                bins.iter()
                    .zip(pxx.iter().zip(&pxy))
                    .filter(|(f, (p, _))| in_band(**f) && top > 0.0 && **p >= H1_MIN_INPUT * top)
                    .map(|(f, (p, c))| (*f, c.norm() / p))
                    .collect(),
            );
        }
        let t0 = view.index.t0_s;
        self.time_s
            .push((0..input.len()).map(|i| t0 + i as f64 / fs).collect());
        self.measured.push(measured);
        self.se.push(se);
        self.fitted.push(fitted);
        self.model_gain.push(gain);
        self.h1.push(h1);
        Ok(())
    }
}

fn fit_error(target: &str, source: FitError) -> PlotError {
    PlotError::Fit {
        target: target.to_string(),
        source,
    }
}

/// The SVG documents of [`FILES`], in order.
pub fn render(data: &FitPlotData) -> Result<Vec<Svg>, PlotError> {
    if data.targets.is_empty() || data.channels.is_empty() {
        return Err(PlotError::Data("no targets or channels".into()));
    }
    let nc = data.channels.len() as u32;
    let nt = data.targets.len() as u32;
    Ok(vec![
        svg::render(FILES[0], (560 * nc, 90 + 330 * nt), |a| {
            timeseries::draw(data, a)
        })?,
        svg::render(FILES[1], (520 * nc, 90 + 260 * nt), |a| {
            transmissibility::draw(data, a)
        })?,
    ])
}
