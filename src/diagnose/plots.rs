//! SVG plots of a diagnosis (`coordinator diagnose --plots DIR`): the
//! residual map, the residual spectra with the input–residual coherence,
//! and the held-out time series.
//!
//! The SVGs carry their text as `<text>` elements (no font backend is
//! linked, so nothing needs fontconfig); label widths are estimated.

use super::analysis::bands;
use super::design::Design;
use super::{DiagnoseError, Diagnosis};
use crate::dsp::spectrum::{Welch, WelchOptions};
use crate::fit::TargetView;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::BTreeMap;
use std::error::Error as StdError;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The files written, in order: residual map, spectra, time series.
pub const FILES: [&str; 3] = ["residual_map.svg", "spectra.svg", "timeseries.svg"];

/// What the plots need beyond the report: the held-out series, with
/// indices `[subject][channel][sample or bin]`.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotData {
    /// Scored channels (the model's sites).
    pub channels: Vec<String>,
    /// Subject ids.
    pub subjects: Vec<String>,
    /// Time of each sample relative to the event onset, s.
    pub time_s: Vec<f64>,
    /// Sample rate, Hz.
    pub fs_hz: f64,
    /// Welch segmenting of the spectra.
    pub welch: WelchOptions,
    /// Bin frequencies of the spectra, Hz.
    pub freq_hz: Vec<f64>,
    /// Measured test-half averages, m/s².
    pub measured: Vec<Vec<Vec<f64>>>,
    /// Noise floor `se²` of the test-half averages, (m/s²)².
    pub floor_se2: Vec<Vec<Vec<f64>>>,
    /// Noise floor PSD of the test-half averages, (m/s²)²/Hz.
    pub floor_psd: Vec<Vec<Vec<f64>>>,
    /// The base model's held-out predictions, m/s².
    pub base: Vec<Vec<Vec<f64>>>,
    /// Each candidate's held-out predictions, by effect name, m/s².
    pub candidates: BTreeMap<String, Vec<Vec<Vec<f64>>>>,
}

impl PlotData {
    /// Collects the test halves of design `d` (channels `scored`, design
    /// indices) with the predictions `base[s][k][t]` and `candidates`.
    pub(super) fn new(
        d: &Design,
        view: &TargetView,
        scored: &[usize],
        base: Vec<Vec<Vec<f64>>>,
        candidates: BTreeMap<String, Vec<Vec<Vec<f64>>>>,
    ) -> Result<Self, DiagnoseError> {
        let measured = d
            .subjects
            .iter()
            .map(|s| {
                scored
                    .iter()
                    .map(|&c| view.output(s.test, c).map(<[f64]>::to_vec))
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(PlotData {
            channels: scored.iter().map(|&c| d.channels[c].clone()).collect(),
            subjects: d.subjects.iter().map(|s| s.id.clone()).collect(),
            time_s: d.time_s.clone(),
            fs_hz: d.fs_hz,
            welch: d.welch,
            freq_hz: d.freq_hz.clone(),
            measured,
            floor_se2: d.subjects.iter().map(|s| s.floor_se2.clone()).collect(),
            floor_psd: d.subjects.iter().map(|s| s.floor_psd.clone()).collect(),
            base,
            candidates,
        })
    }

    /// Checks that every series has the subjects, channels and lengths
    /// of the axes.
    fn check(&self) -> Result<(), PlotError> {
        let (ns, nc, nt, nf) = (
            self.subjects.len(),
            self.channels.len(),
            self.time_s.len(),
            self.freq_hz.len(),
        );
        if ns == 0 || nc == 0 || nt < 2 || nf < 2 {
            return Err(PlotError::Data("no subjects, channels or samples".into()));
        }
        let bins = Welch::new(self.fs_hz, &self.welch)
            .map_err(|e| PlotError::Data(e.to_string()))?
            .n_freqs();
        if bins != nf {
            return Err(PlotError::Data(format!(
                "{nf} frequencies, but the Welch segmenting gives {bins}"
            )));
        }
        let mut series = vec![
            ("measured", &self.measured, nt),
            ("floor se²", &self.floor_se2, nt),
            ("floor PSD", &self.floor_psd, nf),
            ("base", &self.base, nt),
        ];
        series.extend(self.candidates.iter().map(|(n, v)| (n.as_str(), v, nt)));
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
}

/// Errors of the plots.
#[derive(Debug, Error)]
pub enum PlotError {
    /// A file to be written exists and overwriting was not allowed.
    #[error("{0} exists")]
    Exists(PathBuf),
    /// The directory or a file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Drawing failed.
    #[error("cannot draw {file}: {msg}")]
    Draw {
        /// The plot.
        file: &'static str,
        /// Why.
        msg: String,
    },
    /// The plot data are inconsistent.
    #[error("plot data: {0}")]
    Data(String),
}

/// Fails with [`PlotError::Exists`] if one of [`FILES`] exists in `dir`
/// and `force` is not set.
pub fn check(dir: &Path, force: bool) -> Result<(), PlotError> {
    if !force {
        if let Some(p) = FILES.iter().map(|f| dir.join(f)).find(|p| p.exists()) {
            return Err(PlotError::Exists(p));
        }
    }
    Ok(())
}

/// Renders the plots of `diag` and writes them as [`FILES`] into `dir`
/// (created if missing); without `force` no existing file is touched.
/// Returns the paths written.
pub fn write(diag: &Diagnosis, dir: &Path, force: bool) -> Result<Vec<PathBuf>, PlotError> {
    check(dir, force)?;
    let svgs = render(diag)?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    for (name, svg) in FILES.iter().zip(svgs) {
        let path = dir.join(name);
        let file = if force {
            std::fs::File::create(&path)
        } else {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
        };
        let res = file.and_then(|mut f| f.write_all(svg.as_bytes()));
        match res {
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                return Err(PlotError::Exists(path))
            }
            Err(source) => return Err(PlotError::Io { path, source }),
            Ok(()) => written.push(path),
        }
    }
    Ok(written)
}

/// The SVG texts of [`FILES`], in order.
pub fn render(diag: &Diagnosis) -> Result<[String; 3], PlotError> {
    let data = &diag.plot_data;
    data.check()?;
    let shown = shown_candidate(diag);
    let nc = data.channels.len() as u32;
    let ns = data.subjects.len() as u32;
    Ok([
        svg(FILES[0], (1000, 180 + 110 * nc), |a| residual_map(diag, a))?,
        svg(FILES[1], (560 * nc, 720), |a| {
            spectra(diag, shown.as_ref(), a)
        })?,
        svg(FILES[2], (560 * nc, 90 + 230 * ns), |a| {
            time_series(diag, shown.as_ref(), a)
        })?,
    ])
}

type Drawn = Result<(), Box<dyn StdError>>;
type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn svg(
    file: &'static str,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Drawn,
) -> Result<String, PlotError> {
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
    Ok(buf)
}

/// The candidate shown next to the base model: the verdict's, else the
/// best-ranked; with its legend label.
fn shown_candidate(diag: &Diagnosis) -> Option<(&str, String)> {
    let c = diag
        .candidates
        .iter()
        .find(|c| c.effect == diag.verdict)
        .or_else(|| diag.candidates.first())?;
    diag.plot_data.candidates.get(&c.effect)?;
    let why = if c.effect == diag.verdict {
        "verdict"
    } else if c.significant {
        "best ranked"
    } else {
        "best ranked, n.s."
    };
    Some((c.effect.as_str(), format!("base + {} ({why})", c.effect)))
}

const BASE: RGBColor = RGBColor(31, 119, 180);
const CAND: RGBColor = RGBColor(214, 39, 40);
const FLOOR: RGBColor = RGBColor(120, 120, 120);
const FAINT: RGBColor = RGBColor(245, 245, 245);

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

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

fn residual_map(diag: &Diagnosis, root: &Area) -> Drawn {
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
    // Colour bar: log10 of the ratio, from a tenth to the largest.
    let mut bar = ChartBuilder::on(&right)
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

fn legend_line(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
}

fn spectra(diag: &Diagnosis, shown: Option<&(&str, String)>, root: &Area) -> Drawn {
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
    let band_edges = bands(freq);
    for (k, (col, ch)) in root
        .split_evenly((1, data.channels.len()))
        .iter()
        .zip(&data.channels)
        .enumerate()
    {
        let mut lines = vec![
            (
                "residual, base model".to_string(),
                BASE,
                residual_psd(data, &data.base, k)?,
            ),
            (
                "noise floor".to_string(),
                FLOOR,
                (0..nf)
                    .map(|f| {
                        data.floor_psd.iter().map(|s| s[k][f]).sum::<f64>()
                            / data.subjects.len() as f64
                    })
                    .collect(),
            ),
        ];
        if let Some((effect, label)) = shown {
            let label = format!("residual, {label}");
            lines.push((
                label,
                CAND,
                residual_psd(data, &data.candidates[*effect], k)?,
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
        let (top, bottom) = col.split_vertically(col.dim_in_pixel().1 as i32 * 62 / 100);
        let mut c = ChartBuilder::on(&top)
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
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font(12))
            .draw()?;

        let mut c = ChartBuilder::on(&bottom)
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
                BASE,
                steps(&|b| per_band[b].coherence),
            ),
            (
                "coherent share of the trial-to-trial repeating power",
                CAND,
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
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font(12))
            .draw()?;
    }
    Ok(())
}

/// A legend entry drawn by hand: a line or a filled swatch.
enum Key {
    Line(RGBColor),
    Fill(ShapeStyle),
}

/// The legend of the small multiples, in a strip of its own: three
/// entries a row.
fn legend_strip(area: &Area, entries: &[(String, Key)]) -> Drawn {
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
fn thin(x: &[f64], y: &[f64], buckets: usize) -> Vec<(f64, f64)> {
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

fn time_series(diag: &Diagnosis, shown: Option<&(&str, String)>, root: &Area) -> Drawn {
    let data = &diag.plot_data;
    let root = root.titled(
        &format!(
            "Held-out test-half averages: measured vs {} vs {} ({})",
            diag.model,
            shown.map_or("no candidate", |s| s.0),
            diag.dataset
        ),
        font(18),
    )?;
    let band_style = FLOOR.mix(0.35).filled();
    let bounds = RGBColor(44, 160, 44);
    let mut keys = vec![
        ("measured (test-half average)".to_string(), Key::Line(BLACK)),
        (format!("base model {}", diag.model), Key::Line(BASE)),
    ];
    if let Some((_, label)) = shown {
        keys.push((label.clone(), Key::Line(CAND)));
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
            let mut lines = vec![(BLACK, meas), (BASE, &data.base[s][k])];
            if let Some((e, _)) = shown {
                lines.push((CAND, &data.candidates[*e][s][k]));
            }
            let (lo, hi) = upper
                .iter()
                .chain(&lower)
                .chain(lines.iter().flat_map(|l| l.1.iter()))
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
            let mut c = ChartBuilder::on(area)
                .caption(format!("{subject}, {ch}"), font(14))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(t0..t1, lo - pad..hi + pad)?;
            c.configure_mesh()
                .light_line_style(FAINT)
                .x_desc("time after onset (s)")
                .y_desc("acceleration (m/s²)")
                .label_style(font(11))
                .axis_desc_style(font(12))
                .draw()?;
            let mut band = thin(t, &upper, px);
            band.extend(thin(t, &lower, px).into_iter().rev());
            c.draw_series([Polygon::new(band, band_style)])?;
            for (colour, y) in lines {
                c.draw_series(LineSeries::new(thin(t, y, px), colour.stroke_width(1)))?;
            }
            for w in diag.gap.windows.iter().skip(1) {
                c.draw_series(LineSeries::new(
                    [(w.start_s, lo - pad), (w.start_s, hi + pad)],
                    bounds,
                ))?;
            }
        }
    }
    Ok(())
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
