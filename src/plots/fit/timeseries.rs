//! Measured against fitted: per target and channel the measured average
//! with its ± 2 SE band and the fitted model's response, and beneath, on
//! its own axis, the residual (measured − fitted) against the ± 2 SE band
//! about zero (overlaid curves would hide it).

use super::FitPlotData;
use crate::plots::svg::{
    band, font, legend_strip, padded_range, thin, time_panel, Area, Drawn, Key, TimeAxes, FLOOR,
    MODEL, SECOND,
};
use plotters::prelude::*;

/// Draws the time series of `data` on `root`.
pub(super) fn draw(data: &FitPlotData, root: &Area) -> Drawn {
    let root = root.titled(
        &format!(
            "Measured averages vs fitted {} ({}), residual beneath",
            data.model, data.dataset
        ),
        font(18),
    )?;
    let band_style = FLOOR.mix(0.35).filled();
    let keys = vec![
        ("measured (average)".to_string(), Key::Line(BLACK)),
        (format!("fitted {}", data.model), Key::Line(MODEL)),
        (
            "residual (measured - fitted)".to_string(),
            Key::Line(SECOND),
        ),
        ("± 2 SE of the average".to_string(), Key::Fill(band_style)),
    ];
    let (strip, grid) = root.split_vertically(50);
    legend_strip(&strip, &keys)?;
    let nc = data.channels.len();
    let cells = grid.split_evenly((data.targets.len(), nc));
    for (s, target) in data.targets.iter().enumerate() {
        let t = &data.time_s[s];
        let (t0, t1) = (t[0], t[t.len() - 1].max(t[0] + 1e-9));
        for (k, ch) in data.channels.iter().enumerate() {
            let cell = &cells[s * nc + k];
            let px = cell.dim_in_pixel().0 as usize;
            let (top, bottom) = cell.split_vertically(cell.dim_in_pixel().1 as i32 * 62 / 100);
            let meas = &data.measured[s][k];
            let fit = &data.fitted[s][k];
            let two_se = |centre: &[f64], sign: f64| -> Vec<f64> {
                centre
                    .iter()
                    .zip(&data.se[s][k])
                    .map(|(m, v)| m + sign * 2.0 * v.abs())
                    .collect()
            };
            let (upper, lower) = (two_se(meas, 1.0), two_se(meas, -1.0));
            let (lo, hi) = padded_range(upper.iter().chain(&lower).chain(fit));
            let mut c = time_panel(
                &top,
                TimeAxes {
                    caption: Some(format!("{target}, {ch}")),
                    x_label_area: 25,
                    x: t0..t1,
                    y: lo..hi,
                    x_desc: None,
                    y_desc: "acceleration (m/s²)",
                },
            )?;
            c.draw_series([Polygon::new(band(t, &upper, &lower, px), band_style)])?;
            for (colour, y) in [(BLACK, meas), (MODEL, fit)] {
                c.draw_series(LineSeries::new(thin(t, y, px), colour.stroke_width(1)))?;
            }

            let residual: Vec<f64> = meas.iter().zip(fit).map(|(m, f)| m - f).collect();
            let zero = vec![0.0; residual.len()];
            let (r_up, r_lo) = (two_se(&zero, 1.0), two_se(&zero, -1.0));
            let (lo, hi) = padded_range(residual.iter().chain(&r_up).chain(&r_lo));
            let mut c = time_panel(
                &bottom,
                TimeAxes {
                    caption: None,
                    x_label_area: 35,
                    x: t0..t1,
                    y: lo..hi,
                    x_desc: Some("time (s)"),
                    y_desc: "residual (m/s²)",
                },
            )?;
            c.draw_series([Polygon::new(band(t, &r_up, &r_lo, px), band_style)])?;
            c.draw_series(LineSeries::new(
                thin(t, &residual, px),
                SECOND.stroke_width(1),
            ))?;
        }
    }
    Ok(())
}
