//! The residual spectra: per channel the held-out residual PSD of the base
//! model and of the shown candidate against the noise floor, and the
//! base residual's coherence with the seat input per octave band.

use crate::diagnose::transient::analysis::bands;
use crate::diagnose::{Diagnosis, PlotData};
use crate::dsp::spectrum::Welch;
use crate::model::effects::Effect;
use crate::plots::svg::{
    font, legend_line, series_legend, Area, Drawn, FAINT, FLOOR, MODEL, SECOND,
};
use plotters::prelude::*;
use std::error::Error as StdError;

/// Mean over subjects of the Welch PSD of `measured − pred`.
fn residual_psd(
    data: &PlotData,
    pred: &[Vec<Vec<f64>>],
    k: usize,
) -> Result<Vec<f64>, Box<dyn StdError>> {
    let mut w = Welch::new(data.fs_hz, &data.welch)?;
    let mut p = vec![0.0; w.n_freqs()];
    let mut acc = vec![0.0; w.n_freqs()];
    let n = data.subjects.len() as f64;
    for (m, pr) in data.measured.iter().zip(pred) {
        let r: Vec<f64> = m[k].iter().zip(&pr[k]).map(|(a, b)| a - b).collect();
        w.psd_into(&r, &mut p)?;
        acc.iter_mut().zip(&p).for_each(|(a, v)| *a += v / n);
    }
    Ok(acc)
}

/// Draws the spectra of `diag` (with the `shown` candidate) on `root`.
pub(super) fn draw(diag: &Diagnosis, shown: Option<&(Effect, String)>, root: &Area) -> Drawn {
    let data = &diag.plot_data;
    let root = root.titled(
        &format!(
            "Held-out residual spectra and input-residual coherence: {} on {} (mean over {} subjects)",
            diag.model,
            diag.dataset,
            data.subjects.len()
        ),
        font(18),
    )?;
    let freq = &data.freq_hz;
    let nf = freq.len();
    let f_lo = freq.iter().copied().find(|&f| f > 0.0).unwrap_or(1.0);
    let f_hi = freq[nf - 1].max(2.0 * f_lo);
    for (k, (col, ch)) in root
        .split_evenly((1, data.channels.len()))
        .iter()
        .zip(&data.channels)
        .enumerate()
    {
        let (top, bottom) = col.split_vertically(col.dim_in_pixel().1 as i32 * 62 / 100);
        psd_panel(diag, shown, &top, (k, ch), (f_lo, f_hi))?;
        coherence_panel(diag, &bottom, ch, (f_lo, f_hi))?;
    }
    Ok(())
}

/// Channel `k` (`ch`)'s residual PSD of the base model and the `shown`
/// candidate against the noise floor, over `(f_lo, f_hi)`, on `area`.
fn psd_panel(
    diag: &Diagnosis,
    shown: Option<&(Effect, String)>,
    area: &Area,
    (k, ch): (usize, &str),
    (f_lo, f_hi): (f64, f64),
) -> Drawn {
    let data = &diag.plot_data;
    let freq = &data.freq_hz;
    let nf = freq.len();
    let mut lines = vec![
        (
            "residual, base model".to_string(),
            MODEL,
            residual_psd(data, &data.base, k)?,
        ),
        (
            "noise floor".to_string(),
            FLOOR,
            (0..nf)
                .map(|f| {
                    data.floor_psd.iter().map(|s| s[k][f]).sum::<f64>() / data.subjects.len() as f64
                })
                .collect(),
        ),
    ];
    if let Some((effect, label)) = shown {
        let label = format!("residual, {label}");
        lines.push((
            label,
            SECOND,
            residual_psd(data, &data.candidates[effect], k)?,
        ));
    }
    let positive = lines
        .iter()
        .flat_map(|l| l.2.iter().zip(freq))
        .filter(|(v, f)| **v > 0.0 && **f > 0.0)
        .map(|(v, _)| *v);
    let (lo, hi) = positive.fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(v), h.max(v)));
    // Ten decades below the peak: the anti-alias roll-off would
    // squash the band the data speak about.
    let (lo, hi) = if lo.is_finite() && hi > lo {
        ((lo / 2.0).max(hi * 1e-10), hi * 2.0)
    } else {
        (1e-12, 1.0)
    };
    let mut c = ChartBuilder::on(area)
        .caption(format!("{ch}: residual PSD"), font(16))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), (lo..hi).log_scale())?;
    c.configure_mesh()
        .light_line_style(FAINT)
        .x_desc("frequency (Hz)")
        .y_desc("PSD ((m/s²)²/Hz)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    for (label, colour, p) in &lines {
        c.draw_series(LineSeries::new(
            freq.iter()
                .zip(p)
                .filter(|(f, v)| **f > 0.0 && **v > 0.0)
                .map(|(f, v)| (*f, v.max(lo))),
            colour.stroke_width(2),
        ))?
        .label(label.as_str())
        .legend(legend_line(*colour));
    }
    series_legend(&mut c, 12)?;
    Ok(())
}

/// Channel `ch`'s input–residual coherence per octave band (base model),
/// over `(f_lo, f_hi)`, on `area`.
fn coherence_panel(diag: &Diagnosis, area: &Area, ch: &str, (f_lo, f_hi): (f64, f64)) -> Drawn {
    let band_edges = bands(&diag.plot_data.freq_hz);
    let mut c = ChartBuilder::on(area)
        .caption(
            format!("{ch}: coherence with the seat input (base model)"),
            font(16),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), 0.0..1.05)?;
    c.configure_mesh()
        .light_line_style(FAINT)
        .x_desc("frequency (Hz)")
        .y_desc("coherence / share (-)")
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    let per_band = diag.coherence.get(ch).map(Vec::as_slice).unwrap_or(&[]);
    let steps = |value: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
        band_edges
            .iter()
            .enumerate()
            .filter(|&(b, _)| b < per_band.len() && value(b).is_finite())
            .flat_map(|(b, &(l, h))| [(l.max(f_lo), value(b)), (h.min(f_hi), value(b))])
            .collect()
    };
    let series = [
        (
            "coherence (power-weighted, per octave band)",
            MODEL,
            steps(&|b| per_band[b].coherence),
        ),
        (
            "coherent share of the trial-to-trial repeating power",
            SECOND,
            steps(&|b| per_band[b].coherent_fraction),
        ),
        (
            "coherence significance level (alpha = 0.01)",
            FLOOR,
            steps(&|b| per_band[b].coherence_critical),
        ),
    ];
    for (label, colour, pts) in series {
        c.draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
            .label(label)
            .legend(legend_line(colour));
    }
    series_legend(&mut c, 12)?;
    Ok(())
}
