//! The floor of every test run: the output not coherent with the seat
//! input, `N Σ_f (1 − γ²(f)) S_yy(f) Δf` (Welch coherence,
//! [`crate::dsp::spectrum::cross_spectra`], estimated on the base model's
//! residual, which has the same incoherent part: [`incoherent_energy`]):
//! the energy no time-invariant linear model of the seat input can predict
//! (sensor noise, and what is not a response to the seat). Chosen over the
//! run-to-run scatter of the residual because runs have different inputs:
//! their residuals cannot be averaged sample by sample as the transient
//! floor's are, and each run's floor comes from that run alone.

use super::design::ContinuousDesign;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::dsp::spectrum::{cross_spectra, WelchOptions};

/// Welch segment of the floor: 2 s rounded up to a power of two (0.5 Hz
/// bins, below the body modes), at most an eighth of the run.
fn floor_welch(fs_hz: f64, len: usize) -> WelchOptions {
    let mut n = (2.0 * fs_hz).ceil().max(16.0) as usize;
    n = n.next_power_of_two();
    while n > 16 && n * 8 > len {
        n /= 2;
    }
    WelchOptions {
        nperseg: n,
        noverlap: None,
    }
}

/// Energy of the part of `y` not coherent with `x`, `N Σ_f (1 − γ²) S_yy Δf`
/// (Welch, `welch`), corrected for the estimator's bias: with `n`
/// averaged segments `E[Ŝ_yy (1 − γ̂²)] = S_yy (1 − γ²)(1 − 1/n)`; `n` is
/// taken as the non-overlapping segments (fewer than Welch's half-overlapped
/// ones: the larger correction). `S_yy (1 − γ²) = S_yy − |S_xy|²/S_xx` does
/// not change when any linear filtering of `x` is subtracted from `y`, so
/// the output's and the base residual's incoherent parts are the same
/// quantity; the residual's estimate is the better one: the output's
/// sharp body resonances bias a Welch coherence low (resolution bias,
/// measured 5× on a 64-s ride with 2-s segments), the residual's smooth
/// remainder hardly.
fn incoherent_energy(
    x: &[f64],
    y: &[f64],
    fs: f64,
    welch: &WelchOptions,
) -> Result<f64, DiagnoseError> {
    let cs = cross_spectra(x, y, fs, welch)?;
    let df = cs.freq_hz.get(1).copied().unwrap_or(0.0);
    let incoherent: f64 = cs
        .coherence()
        .iter()
        .zip(&cs.pyy)
        .map(|(g, p)| if g.is_finite() { (1.0 - g) * p } else { *p })
        .sum();
    let n = (y.len() / welch.nperseg).max(2) as f64;
    Ok(incoherent * df * y.len() as f64 * n / (n - 1.0))
}

/// The floor `[subject][test run][k]` of every test run.
pub(super) type Floors = Vec<Vec<Vec<f64>>>;

/// The floor `[subject][test run][k]` of every test run (after the first
/// `skip` samples) on the base model's residual at `base_opt`, with the
/// Welch segmenting used.
pub(super) fn floors(
    cx: &Context,
    d: &ContinuousDesign,
    base_opt: &[Vec<f64>],
    skip: usize,
) -> Result<(WelchOptions, Floors), DiagnoseError> {
    let fs = cx.view.index.fs_hz;
    let welch = floor_welch(fs, cx.view.input(d.subjects[0].runs[0])?.len() - skip);
    let mut floor = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(base_opt) {
        let mut mine = Vec::new();
        for &t in &sub.targets(true) {
            let x = &cx.view.input(t)?[skip..];
            let pred = cx.predict(&cx.spec, t, &cx.free, opt)?;
            let mut per = Vec::new();
            for (m, p) in cx.measured(t)?.into_iter().zip(&pred) {
                let r: Vec<f64> = m[skip..]
                    .iter()
                    .zip(&p[skip..])
                    .map(|(m, p)| m - p)
                    .collect();
                per.push(incoherent_energy(x, &r, fs, &welch)?);
            }
            mine.push(per);
        }
        floor.push(mine);
    }
    Ok((welch, floor))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_segments_are_two_seconds_at_most_an_eighth_of_the_run() {
        assert_eq!(floor_welch(512.0, 32_256).nperseg, 1024);
        assert_eq!(floor_welch(512.0, 4096).nperseg, 512);
        assert_eq!(floor_welch(62.5, 3750).nperseg, 128);
    }
}
