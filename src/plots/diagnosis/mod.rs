//! SVG plots of a diagnosis (`coordinator diagnose --plots DIR`): the
//! residual map ([`residual_map`]), the residual spectra with the
//! input–residual coherence ([`spectra`]), and the held-out time series
//! ([`timeseries`]).

mod residual_map;
mod spectra;
mod timeseries;

use super::{svg, PlotError, Svg};
use crate::diagnose::{Candidate, CandidateEffect, Diagnosis, PlotData};
use crate::dsp::spectrum::Welch;
use crate::model::effects::Effect;

/// The plots' file names, in order: residual map, spectra, time series.
pub const FILES: [&str; 3] = ["residual_map.svg", "spectra.svg", "timeseries.svg"];

/// Checks that every series of `data` has the subjects, channels and
/// lengths of the axes.
fn check_data(data: &PlotData) -> Result<(), PlotError> {
    let (ns, nc, nt, nf) = (
        data.subjects.len(),
        data.channels.len(),
        data.time_s.len(),
        data.freq_hz.len(),
    );
    if ns == 0 || nc == 0 || nt < 2 || nf < 2 {
        return Err(PlotError::Data("no subjects, channels or samples".into()));
    }
    let bins = Welch::new(data.fs_hz, &data.welch)
        .map_err(|e| PlotError::Data(e.to_string()))?
        .n_freqs();
    if bins != nf {
        return Err(PlotError::Data(format!(
            "{nf} frequencies, but the Welch segmenting gives {bins}"
        )));
    }
    let mut series = vec![
        ("measured", &data.measured, nt),
        ("floor se²", &data.floor_se2, nt),
        ("floor PSD", &data.floor_psd, nf),
        ("base", &data.base, nt),
    ];
    series.extend(data.candidates.iter().map(|(e, v)| (e.name(), v, nt)));
    for (name, v, len) in series {
        let ok = v.len() == ns
            && v.iter()
                .all(|s| s.len() == nc && s.iter().all(|c| c.len() == len));
        if !ok {
            return Err(PlotError::Data(format!(
                "`{name}` is not {ns} subjects × {nc} channels × {len}"
            )));
        }
    }
    Ok(())
}

/// The SVG documents of [`FILES`], in order.
pub fn render(diag: &Diagnosis) -> Result<Vec<Svg>, PlotError> {
    let data = &diag.plot_data;
    check_data(data)?;
    let shown = shown_candidate(diag);
    let nc = data.channels.len() as u32;
    let ns = data.subjects.len() as u32;
    Ok(vec![
        svg::render(FILES[0], (1000, 180 + 110 * nc), |a| {
            residual_map::draw(diag, a)
        })?,
        svg::render(FILES[1], (560 * nc, 720), |a| {
            spectra::draw(diag, shown.as_ref(), a)
        })?,
        svg::render(FILES[2], (560 * nc, 90 + 230 * ns), |a| {
            timeseries::draw(diag, shown.as_ref(), a)
        })?,
    ])
}

/// The candidate shown next to the base model: the verdict's, else the
/// best-ranked; with its legend label.
fn shown_candidate(diag: &Diagnosis) -> Option<(Effect, String)> {
    let named = |c: &&Candidate| {
        diag.verdict
            .effect()
            .is_some_and(|e| CandidateEffect::Single(e) == c.effect)
    };
    let c = diag
        .candidates
        .iter()
        .find(named)
        .or_else(|| diag.candidates.first())?;
    let effect = c.effect.single()?;
    diag.plot_data.candidates.get(&effect)?;
    let why = if named(&c) {
        "verdict"
    } else if c.significant {
        "best ranked"
    } else {
        "best ranked, n.s."
    };
    Some((effect, format!("base + {} ({why})", c.effect)))
}
