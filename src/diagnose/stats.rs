//! Critical values of the diagnosis's tests, at a family-wise level of
//! [`ALPHA`] = 0.01. They are constants of the distributions, not of any
//! data set: computed once with scipy by `tests/fixtures/make_diagnose_stats.py`
//! (which prints exactly these numbers) because no pinned crate has quantile
//! functions. With them, the one linear solve both nulls use ([`solve_psd`]).
//!
//! Two families test the same null — the base model is right, there is no
//! gap: the gap test (each channel's held-out `Q` against its bootstrap
//! null) and the candidates' held-out likelihood-ratio tests (a significant
//! candidate is evidence against the base model, directed at one form and
//! so the more powerful where the form is right). A gap is shown when
//! either rejects (`verdict.rs`), so each family gets half of α
//! ([`GAP_ALPHA`], [`LR_ALPHA`]) and a correct base model is called
//! anything but `none` with probability at most α.

use nalgebra::{DMatrix, DVector};

/// Family-wise significance level of every test of the diagnosis.
pub const ALPHA: f64 = 0.01;

/// Level of the gap test over the channels (Bonferroni within it).
pub const GAP_ALPHA: f64 = ALPHA / 2.0;

/// Level of the candidates' likelihood-ratio tests (Bonferroni over the
/// five candidates of the catalogue within it).
pub const LR_ALPHA: f64 = ALPHA / 2.0;

/// `scipy.stats.chi2.ppf(1 - 0.005 / 5, k)` for k = 1..6: the
/// likelihood-ratio test of a candidate with k extra parameters at
/// [`LR_ALPHA`], Bonferroni over the five candidates of the catalogue.
const CHI2_LR: [f64; 6] = [
    10.827566170662733,
    13.815510557964274,
    16.26623619623813,
    18.46682695290317,
    20.515005652432873,
    22.457744484825323,
];

/// `scipy.stats.norm.ppf(1 - 0.01 / (2 m))` for m = 1..8: two-sided test of
/// a slope, Bonferroni over m parameters.
const Z_BONF: [f64; 8] = [
    2.5758293035489004,
    2.807033768343811,
    2.935199468866699,
    3.023341439739154,
    3.090232306167813,
    3.143980287069073,
    3.188815258638476,
    3.2272184259631627,
];

/// Share of the gap to a correct model's level an effect must close to be
/// named (the verdict rules, `transient/verdict.rs` and
/// `continuous/verdict.rs`; here so that the reports can state it without
/// importing the verdicts).
pub const NAME_MIN_CLOSED: f64 = 0.5;

/// Critical value of the held-out likelihood-ratio statistic of a candidate
/// with `k` extra parameters (clamped to 1..=6).
pub fn lr_critical(k: usize) -> f64 {
    CHI2_LR[k.clamp(1, CHI2_LR.len()) - 1]
}

/// Critical |t| of a drift slope tested for `m` parameters (clamped to 1..=8).
pub fn z_critical(m: usize) -> f64 {
    Z_BONF[m.clamp(1, Z_BONF.len()) - 1]
}

/// The `q` quantile (0..1) of `v` by linear interpolation between order
/// statistics (numpy's default); NaN for an empty slice.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < s.len() {
        s[i] + f * (s[i + 1] - s[i])
    } else {
        s[i]
    }
}

/// `A⁺ b` for a symmetric positive semi-definite `A`: directions the
/// fit half cannot resolve (eigenvalues below 1e-10 of the largest) do not move.
pub fn solve_psd(a: DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let eig = a.symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut x = DVector::zeros(b.len());
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        if l > 1e-10 * top {
            let v = eig.eigenvectors.column(i);
            x += v * (v.dot(b) / l);
        }
    }
    x
}

pub use crate::metrics::mean_sd;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_matches_numpy() {
        // numpy.quantile([3, 1, 2, 4], 0.9) = 3.7
        assert!((quantile(&[3.0, 1.0, 2.0, 4.0], 0.9) - 3.7).abs() < 1e-12);
        assert_eq!(quantile(&[5.0], 0.99), 5.0);
    }

    #[test]
    fn lr_critical_values_match_closed_forms() {
        // Independent of scipy: χ²₂'s upper p quantile is −2 ln p, and χ²₁'s
        // is the square of the normal's upper p/2 quantile
        // (scipy.stats.norm.ppf(1 − 0.0005), the value asserted below).
        let p = LR_ALPHA / 5.0;
        assert!((lr_critical(2) + 2.0 * p.ln()).abs() < 1e-9);
        assert!((lr_critical(1) - 3.2905267314919255f64.powi(2)).abs() < 1e-9);
        assert_eq!(GAP_ALPHA + LR_ALPHA, ALPHA);
    }

    #[test]
    fn critical_values_grow_with_freedom() {
        assert!((1..6).all(|k| lr_critical(k + 1) > lr_critical(k)));
        assert_eq!(lr_critical(0), lr_critical(1));
    }
}
