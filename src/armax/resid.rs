//! Residual analysis as MATLAB `resid` (seed 003 Fig. 12): whiteness of the prediction errors and
//! their independence from past and future inputs, over lags −25…25 with 99 % bounds.
//!
//! Correlations are sums inside each trial (never across a trial boundary) divided by the total
//! number of prediction errors; like `resid`, no means are removed (inputs are expected detrended).

use serde::{Deserialize, Serialize};

/// Largest lag of the residual analysis, as MATLAB `resid`'s default.
pub const RESID_MAX_LAG: usize = 25;

/// Two-sided 99 % normal quantile, Φ⁻¹(0.995).
const Z_99: f64 = 2.575_829_303_548_900_4;

/// Residual auto- and input–residual cross-correlation with 99 % confidence bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualAnalysis {
    /// Lags in samples, `-RESID_MAX_LAG..=RESID_MAX_LAG`.
    pub lags: Vec<i64>,
    /// `R_e(τ) / R_e(0)` at each lag (symmetric; 1 at lag 0).
    pub autocorrelation: Vec<f64>,
    /// 99 % bound for white residuals: `2.576 / sqrt(N)`.
    pub autocorrelation_bound: f64,
    /// `R_eu(τ) / sqrt(R_e(0) R_u(0))` with `R_eu(τ) = (1/N) Σ e(t + τ) u(t)`: positive lags pair
    /// the residual with earlier inputs. All zero when the input is identically zero.
    pub cross_correlation: Vec<f64>,
    /// 99 % bound for residuals independent of the input (Ljung 1999, eq. 16.68):
    /// `2.576 sqrt(Σ_k R_e(k) R_u(k) / N) / sqrt(R_e(0) R_u(0))`, `k` over the lags.
    pub cross_correlation_bound: f64,
}

impl ResidualAnalysis {
    /// Number of nonzero lags whose autocorrelation lies outside its bound (each of the 50 lags
    /// of a white residual is outside with probability 1 %).
    pub fn autocorrelation_exceedances(&self) -> usize {
        self.lags
            .iter()
            .zip(&self.autocorrelation)
            .filter(|(&l, r)| l != 0 && r.abs() > self.autocorrelation_bound)
            .count()
    }

    /// Number of lags whose input–residual cross-correlation lies outside its bound.
    pub fn cross_correlation_exceedances(&self) -> usize {
        self.cross_correlation
            .iter()
            .filter(|r| r.abs() > self.cross_correlation_bound)
            .count()
    }
}

/// One trial's (residual, input) pair.
type Segment<'a> = (&'a [f64], &'a [f64]);

/// Analyses `(e, u)` segments, one per trial, of equal length within each pair.
pub(crate) fn analyse<'a>(segments: &[(&'a [f64], &'a [f64])]) -> ResidualAnalysis {
    let m = RESID_MAX_LAG as i64;
    let n: usize = segments.iter().map(|(e, _)| e.len()).sum();
    let lags: Vec<i64> = (-m..=m).collect();
    // (1/N) Σ x(t + lag) z(t), pairs inside one trial only; `pick` chooses x and z of a trial.
    let corr = |pick: fn(&Segment<'a>) -> Segment<'a>, lag: i64| -> f64 {
        segments
            .iter()
            .map(|s| {
                let (x, z) = pick(s);
                let len = x.len() as i64;
                (0.max(-lag)..len.min(len - lag))
                    .map(|t| x[(t + lag) as usize] * z[t as usize])
                    .sum::<f64>()
            })
            .sum::<f64>()
            / n as f64
    };
    let ee = |s: &(&'a [f64], &'a [f64])| (s.0, s.0);
    let uu = |s: &(&'a [f64], &'a [f64])| (s.1, s.1);
    let eu = |s: &(&'a [f64], &'a [f64])| (s.0, s.1);
    let r_e: Vec<f64> = lags.iter().map(|&l| corr(ee, l)).collect();
    let r_u: Vec<f64> = lags.iter().map(|&l| corr(uu, l)).collect();
    let zero = RESID_MAX_LAG;
    let autocorrelation = r_e.iter().map(|r| r / r_e[zero]).collect();
    let autocorrelation_bound = Z_99 / (n as f64).sqrt();
    let scale = (r_e[zero] * r_u[zero]).sqrt();
    let (cross_correlation, cross_correlation_bound) = if r_u[zero] > 0.0 {
        let p: f64 = r_e.iter().zip(&r_u).map(|(a, b)| a * b).sum();
        (
            lags.iter().map(|&l| corr(eu, l) / scale).collect(),
            Z_99 * (p.max(0.0) / n as f64).sqrt() / scale,
        )
    } else {
        (vec![0.0; lags.len()], autocorrelation_bound)
    };
    ResidualAnalysis {
        lags,
        autocorrelation,
        autocorrelation_bound,
        cross_correlation,
        cross_correlation_bound,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlations_by_hand() {
        // e = u delayed by one sample: R_eu peaks at lag +1; trials are not stitched.
        let u1 = [1.0, -1.0, 2.0, 0.0];
        let e1 = [0.0, 1.0, -1.0, 2.0];
        let u2 = [3.0, 1.0];
        let e2 = [0.0, 3.0];
        let a = analyse(&[(&e1, &u1), (&e2, &u2)]);
        let at = |l: i64| (l + RESID_MAX_LAG as i64) as usize;
        // R_e(0) = (1 + 1 + 4 + 9)/6, R_e(1) = (0 - 1 - 2 + 0)/6 ; R_u(0) = (1+1+4+9+1)/6.
        assert!((a.autocorrelation[at(1)] - (-3.0 / 15.0)).abs() < 1e-15);
        assert!((a.autocorrelation[at(-1)] - a.autocorrelation[at(1)]).abs() < 1e-15);
        // R_eu(1) = (1*1 + -1*-1 + 2*2 + 3*3)/6 = 15/6.
        let expect = (15.0 / 6.0) / ((15.0f64 / 6.0) * (16.0 / 6.0)).sqrt();
        assert!((a.cross_correlation[at(1)] - expect).abs() < 1e-15);
        assert!((a.autocorrelation_bound - Z_99 / 6f64.sqrt()).abs() < 1e-15);
    }
}
