//! ISO 2631-1:1997 clause 6 evaluation of a frequency-weighted acceleration
//! `a_w(t)`: the r.m.s. (6.1, eq. 1), the running r.m.s. with linear
//! integration over τ = 1 s and its maximum, the MTVV (6.3.1, eq. 2–3), the
//! fourth-power vibration dose value VDV (6.3.2, eq. 5, m/s^1.75) and the
//! crest factor (6.2.1: peak of `a_w` over its r.m.s.). Integrals are
//! rectangle sums at the sample rate.

use super::bands::{comfort_bands, ComfortBand};
use super::weighting::Weighting;
use super::ComfortError;
use serde::Serialize;

/// Integration time of the running r.m.s. (ISO 2631-1 6.3.1 recommends 1 s).
pub const RUNNING_RMS_TAU_S: f64 = 1.0;

/// The metrics of one weighted series (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ComfortMetrics {
    /// Weighted r.m.s. acceleration, m/s².
    pub a_w: f64,
    /// Vibration dose value, m/s^1.75.
    pub vdv: f64,
    /// Maximum transient vibration value (largest 1 s running r.m.s.), m/s².
    pub mtvv: f64,
    /// Peak |a_w(t)| over the r.m.s.; `None` for a series that is all zero.
    pub crest_factor: Option<f64>,
    /// Peak |a_w(t)|, m/s².
    pub peak: f64,
}

/// One series assessed: the weighting used, its metrics and the Annex C
/// comfort band(s) of `a_w`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Assessment {
    /// The frequency weighting applied.
    pub weighting: Weighting,
    /// The metrics of the weighted series.
    #[serde(flatten)]
    pub metrics: ComfortMetrics,
    /// ISO 2631-1 Annex C band(s) holding `a_w`, mildest first.
    pub comfort: Vec<ComfortBand>,
}

fn window_len(fs_hz: f64, tau_s: f64) -> usize {
    ((tau_s * fs_hz).round() as usize).max(1)
}

fn check(x: &[f64], fs_hz: f64) -> Result<usize, ComfortError> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(ComfortError::BadSampleRate(fs_hz));
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ComfortError::NonFinite { index, value });
    }
    let window = window_len(fs_hz, RUNNING_RMS_TAU_S);
    if x.len() < window {
        return Err(ComfortError::TooShort {
            len: x.len(),
            seconds: x.len() as f64 / fs_hz,
            window,
        });
    }
    Ok(window)
}

/// Running r.m.s. of `a_w` with linear integration over the past `tau_s`
/// (ISO 2631-1 eq. 2), one value per complete window: element `i` covers
/// samples `i .. i + N`, `N = round(tau_s fs)`. Empty when the series is
/// shorter than one window.
pub fn running_rms(a_w: &[f64], fs_hz: f64, tau_s: f64) -> Vec<f64> {
    let n = window_len(fs_hz, tau_s);
    if a_w.len() < n {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(a_w.len() - n + 1);
    let mut sum = 0.0;
    for (i, v) in a_w.iter().enumerate() {
        if i % n == 0 && i >= n {
            // Re-sum the current window every N steps so rounding from the
            // sliding update cannot accumulate over long records.
            sum = a_w[i - n..i].iter().map(|v| v * v).sum();
        }
        sum += v * v;
        if i >= n {
            sum -= a_w[i - n] * a_w[i - n];
        }
        if i + 1 >= n {
            out.push((sum.max(0.0) / n as f64).sqrt());
        }
    }
    out
}

/// The metrics of an already weighted series `a_w` (m/s²) at `fs_hz`; at
/// least one 1 s window of finite samples.
pub fn weighted_metrics(a_w: &[f64], fs_hz: f64) -> Result<ComfortMetrics, ComfortError> {
    check(a_w, fs_hz)?;
    let dt = 1.0 / fs_hz;
    let (sum2, sum4, peak) = a_w.iter().fold((0.0, 0.0, 0.0_f64), |(s2, s4, p), v| {
        let v2 = v * v;
        (s2 + v2, s4 + v2 * v2, p.max(v.abs()))
    });
    let rms = (sum2 / a_w.len() as f64).sqrt();
    let mtvv = running_rms(a_w, fs_hz, RUNNING_RMS_TAU_S)
        .into_iter()
        .fold(0.0, f64::max);
    Ok(ComfortMetrics {
        a_w: rms,
        vdv: (sum4 * dt).powf(0.25),
        mtvv,
        crest_factor: (rms > 0.0).then(|| peak / rms),
        peak,
    })
}

/// Weights acceleration `x` (m/s², any constant offset is removed by the
/// weighting's high-pass) at `fs_hz` with `weighting` and assesses it: the
/// library entry point for measured channels and model predictions alike.
pub fn assess(x: &[f64], fs_hz: f64, weighting: Weighting) -> Result<Assessment, ComfortError> {
    check(x, fs_hz)?;
    let a_w = weighting.design(fs_hz)?.apply(x);
    let metrics = weighted_metrics(&a_w, fs_hz)?;
    Ok(Assessment {
        weighting,
        comfort: comfort_bands(metrics.a_w),
        metrics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_metrics_are_the_closed_forms() {
        // a sin(wt) over whole periods: rms a/sqrt2, VDV (3 a^4 T / 8)^(1/4),
        // running rms over whole periods equals the rms, crest factor sqrt 2.
        let fs = 1000.0;
        let (amp, f, secs) = (2.0, 5.0, 4.0);
        let x: Vec<f64> = (0..(fs * secs) as usize)
            .map(|n| amp * (2.0 * std::f64::consts::PI * f * n as f64 / fs).sin())
            .collect();
        let m = weighted_metrics(&x, fs).unwrap();
        assert!((m.a_w - amp / 2f64.sqrt()).abs() < 1e-12);
        assert!((m.mtvv - amp / 2f64.sqrt()).abs() < 1e-12);
        assert!((m.vdv - (3.0 * amp.powi(4) * secs / 8.0).powf(0.25)).abs() < 1e-12);
        assert!((m.crest_factor.unwrap() - 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn mtvv_finds_a_one_second_burst_in_a_long_quiet_record() {
        let fs = 100.0;
        let mut x = vec![0.0; 1000];
        x[500..600].iter_mut().for_each(|v| *v = 3.0);
        let m = weighted_metrics(&x, fs).unwrap();
        assert!((m.mtvv - 3.0).abs() < 1e-12, "{}", m.mtvv);
        assert!((m.a_w - 3.0 * 0.1f64.sqrt()).abs() < 1e-12);
        let r = running_rms(&x, fs, 1.0);
        assert_eq!(r.len(), 901);
        assert!(r[399] == 0.0 && (r[500] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn short_or_non_finite_input_is_an_error() {
        assert!(matches!(
            weighted_metrics(&[0.0; 99], 100.0),
            Err(ComfortError::TooShort { window: 100, .. })
        ));
        let mut x = vec![0.0; 200];
        x[7] = f64::NAN;
        assert!(matches!(
            assess(&x, 500.0, Weighting::Wk),
            Err(ComfortError::NonFinite { index: 7, .. })
        ));
    }

    #[test]
    fn an_all_zero_series_has_no_crest_factor() {
        let m = weighted_metrics(&[0.0; 100], 100.0).unwrap();
        assert_eq!(m.crest_factor, None);
        assert_eq!(m.a_w, 0.0);
    }
}
