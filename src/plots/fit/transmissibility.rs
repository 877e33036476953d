//! Seat-to-site transmissibility: per target and channel the fitted
//! model's gain (its linear(ised) state space) and, as points, the data's
//! H1 gain where the data allow (see [`super`]).

use super::FitPlotData;
use crate::plots::svg::{font, legend_line, series_legend, Area, Drawn, FAINT, MODEL};
use plotters::prelude::*;

/// Draws the transmissibility of `data` on `root`.
pub(super) fn draw(data: &FitPlotData, root: &Area) -> Drawn {
    let root = root.titled(
        &format!(
            "Seat-to-site transmissibility: fitted {} vs data H1 ({})",
            data.model, data.dataset
        ),
        font(18),
    )?;
    let f = &data.freq_hz;
    let (f_lo, f_hi) = (f[0], f[f.len() - 1].max(f[0] * 2.0));
    let nc = data.channels.len();
    let cells = root.split_evenly((data.targets.len(), nc));
    for (s, target) in data.targets.iter().enumerate() {
        for (k, ch) in data.channels.iter().enumerate() {
            let model = &data.model_gain[s][k];
            let h1 = &data.h1[s][k];
            let top = model
                .iter()
                .chain(h1.iter().map(|p| &p.1))
                .filter(|v| v.is_finite())
                .fold(1.0f64, |m, v| m.max(*v));
            let mut c = ChartBuilder::on(&cells[s * nc + k])
                .caption(format!("{target}, seat to {ch}"), font(14))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(55)
                .build_cartesian_2d((f_lo..f_hi).log_scale(), 0.0..1.1 * top)?;
            c.configure_mesh()
                .light_line_style(FAINT)
                .x_desc("frequency (Hz)")
                .y_desc("gain (-)")
                .label_style(font(11))
                .axis_desc_style(font(12))
                .draw()?;
            c.draw_series(LineSeries::new(
                f.iter()
                    .zip(model)
                    .filter(|(_, g)| g.is_finite())
                    .map(|(f, g)| (*f, *g)),
                MODEL.stroke_width(2),
            ))?
            .label(format!("fitted {}", data.model))
            .legend(legend_line(MODEL));
            c.draw_series(
                h1.iter()
                    .filter(|(f, g)| g.is_finite() && *f >= f_lo && *f <= f_hi)
                    .map(|&p| Circle::new(p, 2, BLACK.filled())),
            )?
            .label("data H1 (where the input has energy)")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
            series_legend(&mut c, 11)?;
        }
    }
    Ok(())
}
