//! Critical values of the diagnosis's tests, at a family-wise level of
//! [`ALPHA`] = 0.01. They are constants of the distributions, not of any
//! data set: computed once with scipy by `tests/fixtures/make_diagnose_stats.py`
//! (which prints exactly these numbers) because no pinned crate has quantile
//! functions.

/// Family-wise significance level of every test of the diagnosis.
pub const ALPHA: f64 = 0.01;

/// `scipy.stats.chi2.ppf(1 - 0.01 / 5, k)` for k = 1..6: the likelihood-ratio
/// test of a candidate with k extra parameters, Bonferroni over the five
/// candidates of the catalogue.
const CHI2_BONF5: [f64; 6] = [
    9.549535706083237,
    12.429216196844381,
    14.795517054552388,
    16.923758195804652,
    18.907377379861238,
    20.79116771723075,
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

/// Share of the above-floor gap an effect must close to be named (the
/// verdict rule, `verdict.rs`; here so that the report can state it without
/// importing the verdict).
pub const NAME_MIN_CLOSED: f64 = 0.5;

/// Critical value of the held-out likelihood-ratio statistic of a candidate
/// with `k` extra parameters (clamped to 1..=6).
pub fn lr_critical(k: usize) -> f64 {
    CHI2_BONF5[k.clamp(1, CHI2_BONF5.len()) - 1]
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
    fn critical_values_grow_with_freedom() {
        assert!((1..6).all(|k| lr_critical(k + 1) > lr_critical(k)));
        assert_eq!(lr_critical(0), lr_critical(1));
    }
}
