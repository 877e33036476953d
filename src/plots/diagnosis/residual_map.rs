//! The residual map: held-out residual energy over the noise floor's, per
//! channel and time window, with its colour scale.

use crate::diagnose::Diagnosis;
use crate::plots::svg::{font, Area, Drawn};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Heat-map colour of `log10(ratio)`: white at the floor, red above
/// (full at `top`), blue below (full at a tenth).
fn heat(t: f64, top: f64) -> (RGBColor, f64) {
    let (a, rgb) = if t >= 0.0 {
        ((t / top).min(1.0), (200.0, 20.0, 30.0))
    } else {
        ((-t).min(1.0), (40.0, 90.0, 200.0))
    };
    let mix = |c: f64| (255.0 + a * (c - 255.0)).round() as u8;
    (RGBColor(mix(rgb.0), mix(rgb.1), mix(rgb.2)), a)
}

/// A ratio with two or three significant digits.
fn ratio_label(r: f64) -> String {
    if r < 10.0 {
        format!("{r:.2}")
    } else {
        format!("{r:.0}")
    }
}

/// Draws the map of `diag` on `root`.
pub(super) fn draw(diag: &Diagnosis, root: &Area) -> Drawn {
    let gap = &diag.gap;
    let channels = &diag.plot_data.channels;
    let windows: Vec<String> = gap
        .windows
        .iter()
        .map(|w| format!("{} ({:.2} to {:.2} s)", w.name, w.start_s, w.end_s))
        .collect();
    let rows: Vec<String> = channels
        .iter()
        .map(|c| match gap.channels.get(c) {
            Some(g) if g.significant => format!("{c} (gap)"),
            _ => c.clone(),
        })
        .collect();
    let ratio = |c: &str, w: &str| {
        gap.window_map
            .iter()
            .find(|x| x.channel == c && x.place == w)
            .map_or(f64::NAN, |x| x.ratio_to_floor)
    };
    let top = gap
        .window_map
        .iter()
        .map(|c| c.ratio_to_floor.log10())
        .filter(|v| v.is_finite())
        .fold(1.0f64, f64::max);
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 as i32 - 150);
    let (nw, nc) = (windows.len() as f64, rows.len() as f64);
    let mut chart = ChartBuilder::on(&left)
        .caption(
            format!(
                "Held-out residual energy / noise-floor energy: {} on {}",
                diag.model, diag.dataset
            ),
            font(20),
        )
        .margin(12)
        .x_label_area_size(55)
        .y_label_area_size(110)
        .build_cartesian_2d(-0.5..nw - 0.5, -0.5..nc - 0.5)?;
    let name = |names: &[String], v: f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(windows.len())
        .y_labels(rows.len())
        .x_label_formatter(&|v| name(&windows, *v))
        .y_label_formatter(&|v| name(&rows, *v))
        .x_desc("time window (s after the onset; mean bounds over subjects)")
        .y_desc("channel")
        .label_style(font(14))
        .axis_desc_style(font(15))
        .draw()?;
    for (j, ch) in channels.iter().enumerate() {
        for (i, w) in gap.windows.iter().enumerate() {
            let r = ratio(ch, &w.name);
            let (x, y) = (i as f64, j as f64);
            let (fill, a) = if r.is_finite() {
                heat(r.log10(), top)
            } else {
                (RGBColor(230, 230, 230), 0.0)
            };
            chart.draw_series([Rectangle::new(
                [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                fill.filled(),
            )])?;
            let text = if r.is_finite() {
                ratio_label(r)
            } else {
                "n/a".to_string()
            };
            let colour = if a > 0.6 { WHITE } else { BLACK };
            chart.draw_series([Text::new(
                text,
                (x, y),
                font(18)
                    .color(&colour)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )])?;
        }
    }
    colour_bar(&right, top)
}

/// The colour bar of [`heat`] on `area`: log10 of the ratio, from a tenth
/// to `10^top`.
fn colour_bar(area: &Area, top: f64) -> Drawn {
    let mut bar = ChartBuilder::on(area)
        .caption("colour scale", font(15))
        .margin_top(50)
        .margin_bottom(67)
        .margin_right(10)
        .y_label_area_size(75)
        .build_cartesian_2d(0.0..1.0, -1.0..top)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| ratio_label(10f64.powf(*v)))
        .y_desc("residual / floor energy (ratio)")
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()?;
    let steps = 60;
    bar.draw_series((0..steps).map(|k| {
        let lo = -1.0 + (top + 1.0) * k as f64 / steps as f64;
        let hi = -1.0 + (top + 1.0) * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, lo), (1.0, hi)],
            heat(0.5 * (lo + hi), top).0.filled(),
        )
    }))?;
    Ok(())
}
