//! The held-out time series: per subject and channel the measured
//! test-half average with its ±2 SE band, the base model and the shown
//! candidate, and the time windows' bounds.

use crate::diagnose::Diagnosis;
use crate::model::effects::Effect;
use crate::plots::svg::{
    band, font, legend_strip, padded_range, thin, time_panel, Area, Drawn, Key, TimeAxes, FLOOR,
    MODEL, SECOND,
};
use plotters::prelude::*;

/// Draws the time series of `diag` (with the `shown` candidate) on `root`.
pub(super) fn draw(diag: &Diagnosis, shown: Option<&(Effect, String)>, root: &Area) -> Drawn {
    let data = &diag.plot_data;
    let root = root.titled(
        &format!(
            "Held-out test-half averages: measured vs {} vs {} ({})",
            diag.model,
            shown.map_or("no candidate", |s| s.0.name()),
            diag.dataset
        ),
        font(18),
    )?;
    let band_style = FLOOR.mix(0.35).filled();
    let bounds = RGBColor(44, 160, 44);
    let mut keys = vec![
        ("measured (test-half average)".to_string(), Key::Line(BLACK)),
        (format!("base model {}", diag.model), Key::Line(MODEL)),
    ];
    if let Some((_, label)) = shown {
        keys.push((label.clone(), Key::Line(SECOND)));
    }
    keys.push((
        "measured ± 2 SE (noise floor)".to_string(),
        Key::Fill(band_style),
    ));
    keys.push((
        "window starts: impact, first rebound, free decay".to_string(),
        Key::Line(bounds),
    ));
    let (strip, grid) = root.split_vertically(50);
    legend_strip(&strip, &keys)?;
    let t = &data.time_s;
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let cells = grid.split_evenly((data.subjects.len(), data.channels.len()));
    for (s, subject) in data.subjects.iter().enumerate() {
        for (k, ch) in data.channels.iter().enumerate() {
            let area = &cells[s * data.channels.len() + k];
            let px = area.dim_in_pixel().0 as usize;
            let meas = &data.measured[s][k];
            let two_se = |sign: f64| -> Vec<f64> {
                meas.iter()
                    .zip(&data.floor_se2[s][k])
                    .map(|(m, v)| m + sign * 2.0 * v.max(0.0).sqrt())
                    .collect()
            };
            let (upper, lower) = (two_se(1.0), two_se(-1.0));
            let mut lines = vec![(BLACK, meas), (MODEL, &data.base[s][k])];
            if let Some((e, _)) = shown {
                lines.push((SECOND, &data.candidates[e][s][k]));
            }
            let (lo, hi) = padded_range(
                upper
                    .iter()
                    .chain(&lower)
                    .chain(lines.iter().flat_map(|l| l.1.iter())),
            );
            let mut c = time_panel(
                area,
                TimeAxes {
                    caption: Some(format!("{subject}, {ch}")),
                    x_label_area: 35,
                    x: t0..t1,
                    y: lo..hi,
                    x_desc: Some("time after onset (s)"),
                    y_desc: "acceleration (m/s²)",
                },
            )?;
            c.draw_series([Polygon::new(band(t, &upper, &lower, px), band_style)])?;
            for (colour, y) in lines {
                c.draw_series(LineSeries::new(thin(t, y, px), colour.stroke_width(1)))?;
            }
            for w in diag.gap.windows.iter().skip(1) {
                c.draw_series(LineSeries::new([(w.start_s, lo), (w.start_s, hi)], bounds))?;
            }
        }
    }
    Ok(())
}
