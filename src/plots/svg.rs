//! Drawing helpers every plot shares: an SVG canvas rendered to a string,
//! the colours and fonts, hand-drawn legends and the thinning of long
//! traces.

use super::{PlotError, Svg};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::error::Error as StdError;

/// What a drawing step returns (plotters' errors are boxed).
pub type Drawn = Result<(), Box<dyn StdError>>;
/// A drawing area of an SVG canvas.
pub type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// Draws `file` on a white canvas of `size` pixels and returns the SVG
/// document named `file`.
pub fn render(
    file: &'static str,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Drawn,
) -> Result<Svg, PlotError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(Box::from)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(Box::from))
            .map_err(|e| PlotError::Draw {
                file,
                msg: e.to_string(),
            })?;
    }
    Ok(Svg {
        name: file,
        text: buf,
    })
}

/// Colour of the model (the base model of a diagnosis, the fitted model).
pub const MODEL: RGBColor = RGBColor(31, 119, 180);
/// Colour of a second curve: the shown candidate, the residual.
pub const SECOND: RGBColor = RGBColor(214, 39, 40);
/// Colour of noise floors and reference levels.
pub const FLOOR: RGBColor = RGBColor(120, 120, 120);
/// Colour of the light grid lines.
pub const FAINT: RGBColor = RGBColor(245, 245, 245);

/// The axes of a time panel ([`time_panel`]).
pub struct TimeAxes<'s> {
    /// Caption above the chart.
    pub caption: Option<String>,
    /// Pixels under the chart for the time labels.
    pub x_label_area: u32,
    /// Time range, s.
    pub x: std::ops::Range<f64>,
    /// Value range.
    pub y: std::ops::Range<f64>,
    /// Description under the time axis, if any.
    pub x_desc: Option<&'s str>,
    /// Description beside the value axis.
    pub y_desc: &'s str,
}

/// A chart of a time series in `area` on `axes`, with the mesh every time
/// panel shares.
pub fn time_panel<'a, 'b>(
    area: &'a Area<'b>,
    axes: TimeAxes,
) -> Result<TimeChart<'a, 'b>, Box<dyn StdError>> {
    let TimeAxes {
        caption,
        x_label_area,
        x,
        y,
        x_desc,
        y_desc,
    } = axes;
    let mut builder = ChartBuilder::on(area);
    if let Some(caption) = caption {
        builder.caption(caption, font(14));
    }
    let mut chart = builder
        .margin(8)
        .x_label_area_size(x_label_area)
        .y_label_area_size(60)
        .build_cartesian_2d(x, y)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(FAINT)
        .y_desc(y_desc)
        .label_style(font(11))
        .axis_desc_style(font(12));
    if let Some(d) = x_desc {
        mesh.x_desc(d);
    }
    mesh.draw()?;
    Ok(chart)
}

/// The chart [`time_panel`] returns.
pub type TimeChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The sans-serif font at `size` pixels.
pub fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

/// A legend entry of a plotters series legend: a line of colour `c`.
pub fn legend_line(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
}

/// The series legend of chart `c`: a framed box in its upper right corner,
/// labels at `size` pixels.
pub fn series_legend<'a, 'b: 'a, CT: CoordTranslate>(
    c: &mut ChartContext<'a, SVGBackend<'b>, CT>,
    size: u32,
) -> Drawn {
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font(size))
        .draw()?;
    Ok(())
}

/// A legend entry drawn by hand: a line or a filled swatch.
pub enum Key {
    /// A line of this colour.
    Line(RGBColor),
    /// A swatch of this fill.
    Fill(ShapeStyle),
}

/// The legend of small multiples, in a strip of its own: three entries a
/// row.
pub fn legend_strip(area: &Area, entries: &[(String, Key)]) -> Drawn {
    let w = area.dim_in_pixel().0 as i32;
    let col = (w - 40) / 3;
    for (i, (label, key)) in entries.iter().enumerate() {
        let (x, y) = (20 + (i as i32 % 3) * col, 14 + (i as i32 / 3) * 22);
        match key {
            Key::Line(c) => {
                area.draw(&PathElement::new([(x, y), (x + 24, y)], c.stroke_width(2)))?
            }
            Key::Fill(style) => {
                area.draw(&Rectangle::new([(x, y - 6), (x + 24, y + 6)], *style))?
            }
        }
        area.draw(&Text::new(
            label.as_str(),
            (x + 32, y),
            font(13).pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
    }
    Ok(())
}

/// The extremes of `y` (in sample order) in each of about `buckets`
/// consecutive slices: the trace as drawn at that width, with fewer points.
pub fn thin(x: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let step = x.len().div_ceil(buckets.max(1)).max(1);
    let mut out = Vec::new();
    for (xs, ys) in x.chunks(step).zip(y.chunks(step)) {
        let (mut a, mut b) = (0, 0);
        for (i, v) in ys.iter().enumerate() {
            if *v < ys[a] {
                a = i;
            }
            if *v > ys[b] {
                b = i;
            }
        }
        out.push((xs[a.min(b)], ys[a.min(b)]));
        if a != b {
            out.push((xs[a.max(b)], ys[a.max(b)]));
        }
    }
    out
}

/// The outline of the band between `upper` and `lower` over `x`, each
/// [`thin`]ned to `buckets`: a polygon's points.
pub fn band(x: &[f64], upper: &[f64], lower: &[f64], buckets: usize) -> Vec<(f64, f64)> {
    let mut outline = thin(x, upper, buckets);
    outline.extend(thin(x, lower, buckets).into_iter().rev());
    outline
}

/// The extremes of the finite values of `ys` as a drawable range: padded
/// by 5 % either side, ±1 about a constant, (−1, 1) for none.
pub fn padded_range<'a>(ys: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = ys
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (-1.0, 1.0)
    };
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::thin;

    #[test]
    fn thinning_keeps_each_slice_extremes_in_order() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y = [0.0, 5.0, -1.0, 2.0, 2.0, 2.0, 9.0, 1.0, 3.0, -4.0];
        // Slices of 4: [0 5 -1 2] [2 2 9 1] [3 -4].
        assert_eq!(
            thin(&x, &y, 3),
            [
                (1.0, 5.0),
                (2.0, -1.0),
                (6.0, 9.0),
                (7.0, 1.0),
                (8.0, 3.0),
                (9.0, -4.0)
            ]
        );
        assert_eq!(thin(&x, &[1.0; 10], 2), [(0.0, 1.0), (5.0, 1.0)]);
    }
}
