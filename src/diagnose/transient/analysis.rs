//! Where a model's held-out residual lies against the noise floor: per
//! channel, in time windows relative to the event, in frequency bands, and
//! (for the base model) its coherence with the input and the drift of the
//! fitted parameters with excitation strength.

use super::design::Design;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::ChannelGap;
use crate::diagnose::stats;
use crate::dsp::spectrum::{Complex, Welch};
use crate::metrics;
use serde::Serialize;
use std::collections::BTreeMap;

/// Names of the time windows, in order.
pub const WINDOWS: [&str; 4] = ["pre-event", "impact", "first-rebound", "free-decay"];

/// One cell of the channel × window map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// Channel.
    pub channel: String,
    /// Window or band name.
    pub place: String,
    /// Share of the channel's residual energy here.
    pub residual_share: f64,
    /// Share of the channel's above-floor energy here (residual − floor, ≥ 0).
    pub above_floor_share: f64,
    /// Residual energy over floor energy here.
    pub ratio_to_floor: f64,
}

/// A time window (mean bounds over subjects).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Window {
    /// Name.
    pub name: String,
    /// Start, s after the onset.
    pub start_s: f64,
    /// End, s after the onset.
    pub end_s: f64,
}

/// Input–residual coherence in one band (base model, trial residuals).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BandCoherence {
    /// Band.
    pub band: String,
    /// Power-weighted mean magnitude-squared coherence of input and
    /// residual over whole records within subjects (bias-corrected).
    pub coherence: f64,
    /// Share of the residual power that repeats from trial to trial (the
    /// gap without the scatter) that is coherent with the input: near 1
    /// for unmodelled linear dynamics, lower for nonlinear ones whose
    /// residual changes with the trial's amplitude.
    pub coherent_fraction: f64,
    /// Coherence significance level for one subject's trials (α = 0.01).
    pub coherence_critical: f64,
}

/// Drift of one fitted parameter with the trial's peak input.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamDrift {
    /// Parameter.
    pub name: String,
    /// Within-subject slope of ln(parameter) on ln(peak input).
    pub slope: f64,
    /// Its standard error.
    pub se: f64,
    /// `|slope / se|` against the critical value.
    pub t: f64,
    /// Whether `t` exceeds the Bonferroni critical value.
    pub significant: bool,
}

/// Whether the base model's best parameters drift with excitation strength.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AmplitudeDrift {
    /// Per base parameter.
    pub params: Vec<ParamDrift>,
    /// Smallest and largest trial peak input, m/s².
    pub peak_input_range: [f64; 2],
    /// Critical |t|.
    pub t_critical: f64,
    /// Any parameter drifts.
    pub significant: bool,
}

/// Where a residual lies.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gap {
    /// Per channel.
    pub channels: BTreeMap<String, ChannelGap>,
    /// The windows (mean bounds).
    pub windows: Vec<Window>,
    /// The channel × window map.
    pub window_map: Vec<Cell>,
    /// The channel × band map.
    pub band_map: Vec<Cell>,
    /// Cells of the window map holding most of the above-floor energy, largest first.
    pub top_windows: Vec<Cell>,
    /// The same for the bands.
    pub top_bands: Vec<Cell>,
}

/// Octave bands from the first bin above 0 up to Nyquist: `[0, f1)`, `[f1, 2 f1)`, …
pub fn bands(freq_hz: &[f64]) -> Vec<(f64, f64)> {
    let nyq = freq_hz.last().copied().unwrap_or(0.0);
    let mut lo = 1.0;
    let mut out = vec![(0.0, lo)];
    while lo < nyq {
        out.push((lo, (2.0 * lo).min(nyq + 1e-9)));
        lo *= 2.0;
    }
    out
}

fn band_name(b: (f64, f64)) -> String {
    format!("{:.0}-{:.0} Hz", b.0, b.1)
}

/// Window bounds of one subject, as sample ranges: before the onset; then
/// up to 50 % of the input energy after the onset (the impact), up to
/// 95 % (the first rebound), and the rest (free decay). Energy quantiles,
/// not times, so that any excitation's own duration sets them.
fn window_ranges(input: &[f64], onset: usize) -> [(usize, usize); 4] {
    let total: f64 = input[onset..].iter().map(|v| v * v).sum();
    let (mut i50, mut i95) = (input.len(), input.len());
    let mut acc = 0.0;
    for (k, v) in input.iter().enumerate().skip(onset) {
        acc += v * v;
        if acc >= 0.5 * total && i50 == input.len() {
            i50 = k + 1;
        }
        if acc >= 0.95 * total {
            i95 = k + 1;
            break;
        }
    }
    [
        (0, onset),
        (onset, i50),
        (i50, i95.max(i50)),
        (i95.max(i50), input.len()),
    ]
}

/// Cells from per-place residual and floor energies of one channel.
fn cells(channel: &str, places: &[String], res: &[f64], floor: &[f64]) -> Vec<Cell> {
    let total: f64 = res.iter().sum();
    let above: Vec<f64> = res
        .iter()
        .zip(floor)
        .map(|(r, f)| (r - f).max(0.0))
        .collect();
    let total_above: f64 = above.iter().sum();
    places
        .iter()
        .enumerate()
        .map(|(i, p)| Cell {
            channel: channel.to_string(),
            place: p.clone(),
            residual_share: if total > 0.0 { res[i] / total } else { 0.0 },
            above_floor_share: if total_above > 0.0 {
                above[i] / total_above
            } else {
                0.0
            },
            ratio_to_floor: if floor[i] > 0.0 {
                res[i] / floor[i]
            } else {
                f64::NAN
            },
        })
        .collect()
}

/// The cells holding most (≥ 80 %) of the above-floor energy, at most
/// three, of channels whose gap is significant; largest first.
fn top(cells: &[Cell], significant: &BTreeMap<String, bool>) -> Vec<Cell> {
    let mut out = Vec::new();
    for (ch, sig) in significant {
        if !sig {
            continue;
        }
        let mut c: Vec<&Cell> = cells.iter().filter(|c| &c.channel == ch).collect();
        c.sort_by(|a, b| b.above_floor_share.total_cmp(&a.above_floor_share));
        let mut acc = 0.0;
        for cell in c.into_iter().take(3) {
            if acc >= 0.8 {
                break;
            }
            acc += cell.above_floor_share;
            out.push(cell.clone());
        }
    }
    out.sort_by(|a, b| b.above_floor_share.total_cmp(&a.above_floor_share));
    out
}

/// Analyses held-out residuals `residual[s][c][t]` of the test halves
/// (`measured[s][c][t]` the test averages, `model[s][c][t]` the predictions).
///
/// `scored[k]` is the design channel of the k-th channel of `measured` and
/// `model`.
pub fn gap(
    d: &Design,
    scored: &[usize],
    measured: &[Vec<&[f64]>],
    model: &[Vec<Vec<f64>>],
    inputs: &[&[f64]],
) -> Result<Gap, DiagnoseError> {
    let onset = d.time_s.iter().position(|&t| t >= 0.0).unwrap_or(0);
    let band_edges = bands(&d.freq_hz);
    let band_names: Vec<String> = band_edges.iter().map(|&b| band_name(b)).collect();
    let window_names: Vec<String> = WINDOWS.iter().map(|s| s.to_string()).collect();
    let mut w = Welch::new(d.fs_hz, &d.welch)?;
    let mut psd = vec![0.0; w.n_freqs()];
    let df = d.freq_hz.get(1).copied().unwrap_or(1.0);
    let mut channels = BTreeMap::new();
    let mut window_map = Vec::new();
    let mut band_map = Vec::new();
    let mut bounds = [[0.0f64; 2]; 4];
    for (k, &c) in scored.iter().enumerate() {
        let (mut e, mut f, mut m2) = (0.0, 0.0, 0.0);
        let mut subject_energy = Vec::with_capacity(d.subjects.len());
        let mut pcc = Vec::new();
        let mut we = [0.0; 4];
        let mut wf = [0.0; 4];
        let mut be = vec![0.0; band_edges.len()];
        let mut bf = vec![0.0; band_edges.len()];
        for (s, sub) in d.subjects.iter().enumerate() {
            let meas = measured[s][k];
            let pred = &model[s][k];
            let res: Vec<f64> = meas.iter().zip(pred).map(|(m, p)| m - p).collect();
            subject_energy.push(res.iter().map(|r| r * r).sum::<f64>());
            e += subject_energy[s];
            f += sub.floor_se2[k].iter().sum::<f64>();
            m2 += meas.iter().map(|v| v * v).sum::<f64>();
            pcc.push(metrics::pcc(meas, pred).unwrap_or(0.0));
            let ranges = window_ranges(inputs[s], onset);
            let last = d.time_s.len() - 1;
            let ns = d.subjects.len() as f64;
            for (i, &(a, b)) in ranges.iter().enumerate() {
                we[i] += res[a..b].iter().map(|r| r * r).sum::<f64>();
                wf[i] += sub.floor_se2[k][a..b].iter().sum::<f64>();
                if k == 0 {
                    bounds[i][0] += d.time_s[a.min(last)] / ns;
                    bounds[i][1] += d.time_s[b.saturating_sub(1).min(last)] / ns;
                }
            }
            w.psd_into(&res, &mut psd)?;
            for (&fr, (&p, &pf)) in d.freq_hz.iter().zip(psd.iter().zip(&sub.floor_psd[k])) {
                if let Some(b) = band_edges.iter().position(|&(lo, hi)| fr >= lo && fr < hi) {
                    be[b] += p * df;
                    bf[b] += pf * df;
                }
            }
        }
        let q = e / f;
        let crit = d.null[k].critical;
        channels.insert(
            d.channels[c].clone(),
            ChannelGap {
                pcc: stats::mean_sd(&pcc).0,
                rmsd: (e / m2).sqrt(),
                noise_floor_rmsd: (f / m2).sqrt(),
                above_floor_fraction: (1.0 - f / e).max(0.0),
                q,
                q_critical: crit,
                significant: q > crit,
                energy: e,
                floor_energy: f,
                subject_energy,
            },
        );
        window_map.extend(cells(&d.channels[c], &window_names, &we, &wf));
        band_map.extend(cells(&d.channels[c], &band_names, &be, &bf));
    }
    let significant: BTreeMap<String, bool> = channels
        .iter()
        .map(|(k, v): (&String, &ChannelGap)| (k.clone(), v.significant))
        .collect();
    Ok(Gap {
        top_windows: top(&window_map, &significant),
        top_bands: top(&band_map, &significant),
        channels,
        windows: WINDOWS
            .iter()
            .zip(bounds)
            .map(|(n, b)| Window {
                name: n.to_string(),
                start_s: b[0],
                end_s: b[1],
            })
            .collect(),
        window_map,
        band_map,
    })
}

/// Input–residual coherence per channel and band, within each subject
/// (`inputs[s][i]`, `residuals[s][i][k]`: subject `s`, trial `i`, design
/// channel `scored[k]`), then pooled as power.
///
/// - One periodogram per trial over the whole record (rectangular
///   window), the trials of a subject as the averages: the residual of a
///   transient lives in the free decay long after the input that caused
///   it, and Welch segments shorter than that memory would pair the decay
///   with a quiet input and read it as incoherent.
/// - Within a subject: the unmodelled dynamics are one system; pooling the
///   cross-spectra of different subjects would cancel their differing
///   residual responses.
/// - Each subject's coherence is corrected for the bias of averaging `n`
///   trials (`(nγ² − 1)/(n − 1)`), and its coherent power `γ²·S` (`S` the
///   mean trial periodogram) is set against the power that repeats from
///   trial to trial, `(n·P(r̄) − S)/(n − 1)` (`P(r̄)` the periodogram of the
///   subject's mean residual): the unbiased `|E R|²`, the gap without the
///   scatter, on the same grid.
pub fn coherence(
    d: &Design,
    scored: &[usize],
    inputs: &[Vec<&[f64]>],
    residuals: &[Vec<Vec<Vec<f64>>>],
) -> Result<BTreeMap<String, Vec<BandCoherence>>, DiagnoseError> {
    let len = d.time_s.len();
    let mut w = Welch::periodogram(d.fs_hz, len)?;
    let nf = w.n_freqs();
    let freq = w.freqs();
    let band_edges = bands(&d.freq_hz);
    let fewest = inputs.iter().map(Vec::len).min().unwrap_or(0);
    // Coherence exceeded by chance with probability α over `fewest` averages.
    let critical = 1.0 - stats::ALPHA.powf(1.0 / (fewest.max(2) - 1) as f64);
    let mut out = BTreeMap::new();
    for (c, name) in scored.iter().map(|&c| &d.channels[c]).enumerate() {
        // Per bin, summed over subjects: mean trial power, coherent power,
        // repeating power.
        let (mut total, mut coherent, mut repeating) =
            (vec![0.0; nf], vec![0.0; nf], vec![0.0; nf]);
        let (mut pxx, mut pyy) = (vec![0.0; nf], vec![0.0; nf]);
        let mut pxy = vec![Complex::new(0.0, 0.0); nf];
        for (us, rs) in inputs.iter().zip(residuals) {
            if us.len() < 2 {
                continue;
            }
            let n = us.len() as f64;
            let (mut sxx, mut syy) = (vec![0.0; nf], vec![0.0; nf]);
            let mut sxy = vec![Complex::new(0.0, 0.0); nf];
            let mut mean = vec![0.0; len];
            for (u, r) in us.iter().zip(rs) {
                w.cross_into(u, &r[c], &mut pxx, &mut pyy, &mut pxy)?;
                for k in 0..nf {
                    sxx[k] += pxx[k];
                    syy[k] += pyy[k];
                    sxy[k] += pxy[k];
                }
                mean.iter_mut().zip(&r[c]).for_each(|(m, v)| *m += v / n);
            }
            w.psd_into(&mean, &mut pyy)?;
            for k in 0..nf {
                let s = syy[k] / n;
                repeating[k] += ((n * pyy[k] - s) / (n - 1.0)).max(0.0);
                total[k] += s;
                if sxx[k] > 0.0 && syy[k] > 0.0 {
                    let g = sxy[k].norm_sqr() / (sxx[k] * syy[k]);
                    coherent[k] += ((n * g - 1.0) / (n - 1.0)).clamp(0.0, 1.0) * s;
                }
            }
        }
        let bandsc = band_edges
            .iter()
            .map(|&(lo, hi)| {
                let (mut coh, mut tot, mut rep) = (0.0, 0.0, 0.0);
                for k in (0..nf).filter(|&k| freq[k] >= lo && freq[k] < hi) {
                    coh += coherent[k];
                    tot += total[k];
                    rep += repeating[k];
                }
                BandCoherence {
                    band: band_name((lo, hi)),
                    coherence: if tot > 0.0 { coh / tot } else { f64::NAN },
                    coherent_fraction: if rep > 0.0 {
                        (coh / rep).min(1.0)
                    } else {
                        f64::NAN
                    },
                    coherence_critical: critical,
                }
            })
            .collect();
        out.insert(name.clone(), bandsc);
    }
    Ok(out)
}

/// Within-subject regression of ln(fitted parameter) on ln(peak input)
/// over trials: `values[s][i][p]` of subject `s`, trial `i`.
pub fn drift(names: &[String], peaks: &[Vec<f64>], values: &[Vec<Vec<f64>>]) -> AmplitudeDrift {
    let t_critical = stats::z_critical(names.len());
    let all: Vec<f64> = peaks.iter().flatten().copied().collect();
    let range = [
        all.iter().copied().fold(f64::INFINITY, f64::min),
        all.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ];
    let params: Vec<ParamDrift> = (0..names.len())
        .map(|p| {
            let (mut sxx, mut sxy, mut n) = (0.0, 0.0, 0usize);
            let mut pairs = Vec::new();
            for (pk, vals) in peaks.iter().zip(values) {
                let x: Vec<f64> = pk.iter().map(|v| v.max(1e-300).ln()).collect();
                let y: Vec<f64> = vals.iter().map(|v| v[p].max(1e-300).ln()).collect();
                let mx = x.iter().sum::<f64>() / x.len() as f64;
                let my = y.iter().sum::<f64>() / y.len() as f64;
                for (a, b) in x.iter().zip(&y) {
                    sxx += (a - mx) * (a - mx);
                    sxy += (a - mx) * (b - my);
                    pairs.push((a - mx, b - my));
                    n += 1;
                }
            }
            let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
            let dof = n.saturating_sub(peaks.len() + 1).max(1) as f64;
            let s2 = pairs
                .iter()
                .map(|(a, b)| (b - slope * a).powi(2))
                .sum::<f64>()
                / dof;
            let se = if sxx > 0.0 {
                (s2 / sxx).sqrt()
            } else {
                f64::INFINITY
            };
            let t = if se > 0.0 { (slope / se).abs() } else { 0.0 };
            ParamDrift {
                name: names[p].clone(),
                slope,
                se,
                t,
                significant: t > t_critical,
            }
        })
        .collect();
    AmplitudeDrift {
        significant: params.iter().any(|p| p.significant),
        params,
        peak_input_range: range,
        t_critical,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drift_recovers_a_power_law_and_ignores_subject_offsets() {
        // Parameter 0 ∝ peak^0.5 with a different constant per subject;
        // parameter 1 does not depend on the peak.
        let peaks: Vec<Vec<f64>> = vec![vec![1.0, 1.5, 2.0, 3.0], vec![2.0, 2.5, 4.0, 5.0]];
        let values: Vec<Vec<Vec<f64>>> = peaks
            .iter()
            .enumerate()
            .map(|(s, pk)| {
                pk.iter()
                    .enumerate()
                    .map(|(i, &p): (usize, &f64)| {
                        let wiggle = if i % 2 == 0 { 1.01 } else { 0.99 };
                        vec![(3.0 + s as f64) * p.sqrt() * wiggle, 7.0 * wiggle]
                    })
                    .collect()
            })
            .collect();
        let d = drift(&["a".into(), "b".into()], &peaks, &values);
        assert!((d.params[0].slope - 0.5).abs() < 0.02, "{:?}", d.params[0]);
        assert!(d.params[0].significant);
        assert!(d.params[1].slope.abs() < 0.02 && !d.params[1].significant);
        assert_eq!(d.peak_input_range, [1.0, 5.0]);
    }

    #[test]
    fn windows_split_the_input_energy() {
        // Energy 1 at samples 10 and 20, 18 at 30: 50 % is reached at 30.
        let mut u = vec![0.0; 50];
        u[10] = 1.0;
        u[20] = 1.0;
        u[30] = 18f64.sqrt();
        let w = window_ranges(&u, 5);
        assert_eq!(w, [(0, 5), (5, 31), (31, 31), (31, 50)]);
    }

    #[test]
    fn octave_bands_cover_up_to_nyquist() {
        let f: Vec<f64> = (0..=64).map(|k| k as f64 * 500.0 / 64.0).collect();
        let b = bands(&f);
        assert_eq!(b[0], (0.0, 1.0));
        assert_eq!(b[1], (1.0, 2.0));
        assert!(b.last().unwrap().1 >= 500.0);
    }
}
