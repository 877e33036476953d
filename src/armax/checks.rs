//! Checks of an identified model against what its noise model assumes: `C(z)` invertible
//! (the one-step predictor `1 − A/C` is stable only then) and white prediction errors that are
//! independent of the input. Every failed check is a [`Warning`] naming the likely cause and
//! the fix: a low-pass applied before the estimation colours the innovations, so the noise
//! model fits the filter instead of the noise; otherwise the orders are too few.
//!
//! The whiteness rules are binomial, from the 99 % bounds of [`ResidualAnalysis`]: each lag of
//! white residuals lies outside its bound with probability 1 %.
//! - Autocorrelation: its 50 nonzero lags are the 25 lags `1…25` counted twice
//!   (`R_e(−τ) = R_e(τ)`), so white residuals give `2Y` exceedances, `Y ~ Binomial(25, 0.01)`.
//!   More than [`MAX_AUTOCORRELATION_EXCEEDANCES`] = 4 (`Y ≥ 3`) has `P ≈ 0.0020`.
//! - Input–residual cross-correlation: 51 lags `−25…25`, `X ~ Binomial(51, 0.01)` for residuals
//!   independent of a white input; more than [`MAX_CROSS_CORRELATION_EXCEEDANCES`] = 3 has
//!   `P ≈ 0.0017`. Under a coloured input neighbouring lags are correlated and exceedances come in
//!   clusters, so the rule is then approximate (false alarms somewhat more frequent).

use super::{ArmaxFit, ResidualAnalysis};
use nalgebra::{Complex, DMatrix, Schur};
use serde::Serialize;

/// A root of `C(z)` with a larger modulus than this makes `C` (nearly) not invertible.
pub const C_ROOT_LIMIT: f64 = 0.98;

/// Autocorrelation exceedances (of the 50 nonzero lags) that white residuals exceed with
/// `P ≈ 0.0020` (module docs).
pub const MAX_AUTOCORRELATION_EXCEEDANCES: usize = 4;

/// Cross-correlation exceedances (of the 51 lags) that residuals independent of the input
/// exceed with `P ≈ 0.0017` (module docs).
pub const MAX_CROSS_CORRELATION_EXCEEDANCES: usize = 3;

/// Roots of `z^n + p1 z^(n−1) + … + p_n` for `p = [p1, …, p_n]` (so of `1 + p1 z^-1 + …`), the
/// eigenvalues of its companion matrix from its Schur form. `None` when they cannot be computed:
/// a coefficient that is not finite, or a Schur iteration that does not converge. Empty for `n = 0`.
pub fn monic_roots(p: &[f64]) -> Option<Vec<Complex<f64>>> {
    let n = p.len();
    if n == 0 {
        return Some(Vec::new());
    }
    if p.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let companion = DMatrix::from_fn(n, n, |i, j| {
        if i == 0 {
            -p[j]
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    // `try_new` with an iteration cap: `complex_eigenvalues` on the matrix would panic instead.
    let schur = Schur::try_new(companion, f64::EPSILON, 10_000)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// The moduli of the roots of `1 + c1 z^-1 + … + c_nc z^-nc`, largest first (`None` as
/// [`monic_roots`]).
pub fn root_moduli(c: &[f64]) -> Option<Vec<f64>> {
    let mut m: Vec<f64> = monic_roots(c)?.iter().map(|r| r.norm()).collect();
    m.sort_by(|a, b| b.total_cmp(a));
    Some(m)
}

/// How the records were filtered before the estimation (the likely cause of a coloured noise).
#[derive(Clone, Debug, PartialEq)]
pub enum Prefilter {
    /// Raw records.
    None,
    /// A low-pass at this cut-off (Hz) applied to input and output before the estimation.
    LowPass(f64),
    /// The data came filtered: the manifest's `filtered`, as JSON text.
    Manifest(String),
}

/// Which check failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Check {
    /// A root of `C(z)` with modulus above [`C_ROOT_LIMIT`].
    CNotInvertible,
    /// More autocorrelation exceedances than white residuals give.
    ResidualsNotWhite,
    /// More input–residual cross-correlation exceedances than independent residuals give.
    ResidualsCorrelatedWithInput,
}

/// One failed check, in words: what, the likely cause and the fix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Warning {
    /// The check.
    pub check: Check,
    /// What was found, the likely cause and the fix.
    pub message: String,
}

/// The likely cause and fix of a failed check, `orders` naming the orders to widen when the
/// records were not filtered.
fn cause(prefilter: &Prefilter, orders: &str) -> String {
    match prefilter {
        Prefilter::LowPass(hz) => format!(
            "likely cause: the {hz} Hz low-pass applied to input and output before the \
            estimation; pre-filtering colours the innovations: rerun with `--lowpass-hz none`"
        ),
        Prefilter::Manifest(how) => format!(
            "likely cause: the data came filtered (manifest `filtered`: {how}) and the noise \
            model sees the filter; identify on unfiltered records, or widen `--orders` \
            (e.g. {orders}) to model the coloured noise"
        ),
        Prefilter::None => {
            format!("likely cause: too few orders: widen `--orders` (e.g. {orders})")
        }
    }
}

/// The warnings of the residual checks alone (the whiteness rules of the module docs).
pub fn residual_warnings(r: &ResidualAnalysis, prefilter: &Prefilter) -> Vec<Warning> {
    let mut out = Vec::new();
    let auto = r.autocorrelation_exceedances();
    if auto > MAX_AUTOCORRELATION_EXCEEDANCES {
        out.push(Warning {
            check: Check::ResidualsNotWhite,
            message: format!(
                "residuals not white: {auto} of the 50 nonzero autocorrelation lags lie outside \
                the 99 % bound (white residuals exceed {MAX_AUTOCORRELATION_EXCEEDANCES} with \
                P ≈ 0.002); {}",
                cause(prefilter, "nc")
            ),
        });
    }
    let cross = r.cross_correlation_exceedances();
    if cross > MAX_CROSS_CORRELATION_EXCEEDANCES {
        out.push(Warning {
            check: Check::ResidualsCorrelatedWithInput,
            message: format!(
                "residuals correlated with the input: {cross} of the {} input–residual \
                cross-correlation lags lie outside the 99 % bound (independent residuals exceed \
                {MAX_CROSS_CORRELATION_EXCEEDANCES} with P ≈ 0.002); {}",
                r.cross_correlation.len(),
                cause(prefilter, "na, nb or nk")
            ),
        });
    }
    out
}

/// The warning of the `C(z)` root check for `c = [c1, …, c_nc]`, if any.
pub fn c_root_warning(c: &[f64], prefilter: &Prefilter) -> Option<Warning> {
    let Some(moduli) = root_moduli(c) else {
        return Some(Warning {
            check: Check::CNotInvertible,
            message: format!(
                "the roots of C(z) could not be computed (C = {c:?}); {}",
                cause(prefilter, "nc")
            ),
        });
    };
    if moduli.first().is_some_and(|&m| m > C_ROOT_LIMIT) {
        let list: Vec<String> = moduli.iter().map(|m| format!("{m:.4}")).collect();
        return Some(Warning {
            check: Check::CNotInvertible,
            message: format!(
                "C(z) not invertible or nearly so: root moduli {} (above {C_ROOT_LIMIT}); {}",
                list.join(", "),
                cause(prefilter, "nc")
            ),
        });
    }
    None
}

/// Every check of `fit`: the `C(z)` roots, then the residuals' whiteness and input independence.
pub fn check_fit(fit: &ArmaxFit, prefilter: &Prefilter) -> Vec<Warning> {
    c_root_warning(&fit.model.c, prefilter)
        .into_iter()
        .chain(residual_warnings(&fit.residuals, prefilter))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::armax::RESID_MAX_LAG;

    /// `C(z)` with roots `r`: coefficients of `Π (1 − r z^-1)` after the leading 1.
    fn with_roots(r: &[f64]) -> Vec<f64> {
        let mut p = vec![1.0];
        for &x in r {
            p.push(0.0);
            for k in (1..p.len()).rev() {
                p[k] -= x * p[k - 1];
            }
        }
        p[1..].to_vec()
    }

    #[test]
    fn a_root_near_the_unit_circle_warns_and_roots_at_one_half_do_not() {
        let bad = with_roots(&[-0.99, 0.3]);
        let w = c_root_warning(&bad, &Prefilter::LowPass(15.0)).expect("a warning");
        assert_eq!(w.check, Check::CNotInvertible);
        assert!(w.message.contains("0.9900, 0.3000"), "{}", w.message);
        assert!(w.message.contains("`--lowpass-hz none`"), "{}", w.message);
        let m = root_moduli(&bad).unwrap();
        assert!((m[0] - 0.99).abs() < 1e-12 && (m[1] - 0.3).abs() < 1e-12);
        assert_eq!(
            c_root_warning(&with_roots(&[0.5, 0.5]), &Prefilter::None),
            None
        );
        assert_eq!(c_root_warning(&[], &Prefilter::None), None);
        // A complex pair of modulus 0.99 warns too; without a filter the fix is more orders.
        let phi: f64 = 1.1;
        let pair = [-2.0 * 0.99 * phi.cos(), 0.99 * 0.99];
        let w = c_root_warning(&pair, &Prefilter::None).expect("a warning");
        assert!(
            w.message.contains("widen `--orders` (e.g. nc)"),
            "{}",
            w.message
        );
        // Bad input: a warning, no panic.
        assert!(c_root_warning(&[f64::NAN], &Prefilter::None).is_some());
        assert_eq!(root_moduli(&[f64::INFINITY]), None);
    }

    /// A residual analysis with `auto` autocorrelation lags (counted on both sides) and
    /// `cross` cross-correlation lags outside their bounds.
    fn analysis(auto: usize, cross: usize) -> ResidualAnalysis {
        let m = RESID_MAX_LAG as i64;
        let lags: Vec<i64> = (-m..=m).collect();
        let autocorrelation = lags
            .iter()
            .map(|&l| match l.unsigned_abs() as usize {
                0 => 1.0,
                k if k <= auto => 0.5,
                _ => 0.0,
            })
            .collect();
        let cross_correlation = (0..lags.len())
            .map(|i| if i < cross { 0.5 } else { 0.0 })
            .collect();
        ResidualAnalysis {
            lags,
            autocorrelation,
            autocorrelation_bound: 0.1,
            cross_correlation,
            cross_correlation_bound: 0.1,
        }
    }

    /// `P(X > k)` for `X ~ Binomial(n, p)`.
    fn binomial_tail(n: u64, p: f64, k: u64) -> f64 {
        let mut c = 1.0;
        let mut below = 0.0;
        for i in 0..=k {
            if i > 0 {
                c *= (n - i + 1) as f64 / i as f64;
            }
            below += c * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32);
        }
        1.0 - below
    }

    #[test]
    fn the_whiteness_rule_is_binomial_at_p_two_per_mille() {
        // Autocorrelation: 2 Y exceedances, Y ~ Bin(25, 0.01); warn when Y >= 3.
        let auto = binomial_tail(25, 0.01, (MAX_AUTOCORRELATION_EXCEEDANCES / 2) as u64);
        assert!((auto - 0.0020).abs() < 0.0001, "{auto}");
        // One distinct lag fewer would warn every 40th white residual.
        assert!(binomial_tail(25, 0.01, 1) > 0.02);
        let cross = binomial_tail(51, 0.01, MAX_CROSS_CORRELATION_EXCEEDANCES as u64);
        assert!((cross - 0.0017).abs() < 0.0001, "{cross}");

        let none = Prefilter::None;
        assert_eq!(analysis(2, 3).autocorrelation_exceedances(), 4);
        assert!(residual_warnings(&analysis(2, 3), &none).is_empty());
        let w = residual_warnings(&analysis(3, 0), &none);
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].check, Check::ResidualsNotWhite);
        assert!(
            w[0].message.starts_with("residuals not white: 6 of the 50"),
            "{}",
            w[0].message
        );
        let w = residual_warnings(&analysis(0, 4), &Prefilter::Manifest("{}".into()));
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].check, Check::ResidualsCorrelatedWithInput);
        assert!(
            w[0].message.contains("the data came filtered"),
            "{}",
            w[0].message
        );
    }
}
