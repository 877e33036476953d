//! Spread of a set of values: the mean and sample SD that every report
//! (fit, trial fits, seed 002's assessment, diagnosis) summarises with.

/// Mean and sample standard deviation (SD 0 for one value, both NaN for none).
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, sd)
}
