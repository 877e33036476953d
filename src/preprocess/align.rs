//! Event-onset detection on the input (seat) channel and alignment of
//! trials to a common window around it. Trials start at different times
//! relative to the event (trigger jitter, shared/DATASET_FORMAT.md), and the
//! bump study averaged 120 of them (seed 000), so they must be aligned first.
//!
//! Onsets come from a robust threshold: on the filtered input, the
//! onset is the first sample whose distance from the baseline median exceeds
//! `max(k · 1.4826 · MAD(baseline), min_fraction · peak)`, where the baseline
//! is the first `baseline_s` of the record and `peak` the largest distance
//! from the median over the whole record. Median and MAD make it independent
//! of the sensor bias and of the odd outlier; the `min_fraction` floor keeps
//! it meaningful on noise-free (synthetic) records. A refinement
//! ([`refine_by_xcorr`], on by default in the preprocessing pipeline) then
//! shifts each trial to the lag of maximum normalised cross-correlation
//! with the trials' average: with in-band real floor noise the threshold
//! crossing alone scatters by ~20 ms, the refined onset by ~6 ms.

use crate::dsp::ButterworthSpec;

/// Settings of the threshold detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnsetOptions {
    /// Length of the initial stretch taken as event-free, seconds.
    pub baseline_s: f64,
    /// Threshold in robust noise standard deviations.
    pub k_noise: f64,
    /// Threshold floor as a fraction of the record's peak excursion.
    pub min_fraction: f64,
}

impl Default for OnsetOptions {
    /// 0.2 s baseline, 5 sigma, 20 % of the peak. The floor is a fifth of
    /// the event rather than a twentieth: cruising before a bump wanders at
    /// low frequency (±0.5 m/s² against a 7 m/s² event in the bundled
    /// session, and more on rough roads), and a slow swing inside the
    /// baseline window must not count as the event; the cross-correlation
    /// refinement then places every onset against the average.
    fn default() -> Self {
        OnsetOptions {
            baseline_s: 0.2,
            k_noise: 5.0,
            min_fraction: 0.2,
        }
    }
}

/// Onset sample of the event in a raw input record sampled at `fs_hz`:
/// filters with the bump study's 2nd-order 15 Hz zero-phase low-pass, then
/// applies [`detect_onset_filtered`] with default options. `None` if no
/// sample exceeds the threshold, or the record is too short to filter or
/// shorter than the baseline, or `fs_hz` is too low for a 15 Hz filter.
pub fn detect_onset(input: &[f64], fs_hz: f64) -> Option<usize> {
    let filtered = ButterworthSpec::default()
        .design(fs_hz)
        .ok()?
        .filtfilt(input)
        .ok()?;
    detect_onset_filtered(&filtered, fs_hz, &OnsetOptions::default())
}

/// Onset sample of the event in an already filtered input record, by the
/// robust threshold of the module doc. `None` if the baseline is empty or
/// longer than the record, or no sample exceeds the threshold (which is at
/// least 1e-9 of the record's largest magnitude).
pub fn detect_onset_filtered(x: &[f64], fs_hz: f64, opts: &OnsetOptions) -> Option<usize> {
    let n_base = (opts.baseline_s * fs_hz).round();
    if !(n_base >= 1.0 && n_base < x.len() as f64) {
        return None;
    }
    let mut base = x[..n_base as usize].to_vec();
    let med = median_inplace(&mut base);
    base.iter_mut().for_each(|v| *v = (*v - med).abs());
    let sigma = 1.4826 * median_inplace(&mut base);
    let peak = x.iter().fold(0.0f64, |m, v| m.max((v - med).abs()));
    // Excursions below 1e-9 of the record's level are the filter's rounding
    // noise (a constant record filtered is constant only to ~1e-16).
    let level = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let threshold = (opts.k_noise * sigma)
        .max(opts.min_fraction * peak)
        .max(1e-9 * level);
    if threshold.is_nan() || threshold <= 0.0 {
        return None;
    }
    x.iter().position(|v| (v - med).abs() > threshold)
}

/// Median of `v` (mean of the middle two for even length); reorders `v`.
/// `v` must not be empty.
///
/// A selection, not a sort (sorting every trial's record was ≈ 0.4 % of a
/// 150-subject dataset's CPU): under the total order of `f64::total_cmp`
/// the middle elements are those of the sorted `v`, bit for bit.
pub(super) fn median_inplace(v: &mut [f64]) -> f64 {
    let n = v.len();
    let (lower, &mut mid, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        mid
    } else {
        let below = lower.iter().copied().max_by(f64::total_cmp).unwrap_or(mid);
        0.5 * (below + mid)
    }
}

/// The window `x[onset - pre ..= onset + post]` (`pre + post + 1` samples,
/// the onset at index `pre`), or `None` if it does not fit.
pub fn crop(x: &[f64], onset: usize, pre: usize, post: usize) -> Option<&[f64]> {
    let start = onset.checked_sub(pre)?;
    let end = onset.checked_add(post)?;
    x.get(start..=end)
}

/// Onset shifted by the lag in `-max_lag ..= max_lag` that maximises the
/// normalised cross-correlation `Σ t·w / sqrt(Σ w²)` between `template`
/// (the average, onset at index `pre`) and the window `w` of `x` at that
/// lag. Lags whose window leaves `x` are skipped; ties keep the smallest
/// |lag| (then the earlier). `None` if no lag fits or every window is zero.
pub fn refine_by_xcorr(
    x: &[f64],
    onset: usize,
    template: &[f64],
    pre: usize,
    max_lag: usize,
) -> Option<usize> {
    let post = template.len().checked_sub(pre + 1)?;
    let mut best: Option<(f64, usize)> = None;
    // Order lags 0, -1, +1, -2, +2, ... so a strict `>` keeps the smallest |lag|.
    for step in 0..=2 * max_lag {
        let lag = if step % 2 == 0 {
            (step / 2) as isize
        } else {
            -(step.div_ceil(2) as isize)
        };
        let Some(cand) = onset.checked_add_signed(lag) else {
            continue;
        };
        let Some(w) = crop(x, cand, pre, post) else {
            continue;
        };
        let energy: f64 = w.iter().map(|v| v * v).sum();
        if energy <= 0.0 {
            continue;
        }
        let score = template.iter().zip(w).map(|(t, v)| t * v).sum::<f64>() / energy.sqrt();
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, cand));
        }
    }
    best.map(|(_, cand)| cand)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The selection gives the sorted median's bits: odd and even lengths,
    /// repeats, signed zeros and both signs (the onsets, biases and
    /// dominance verdicts stay those of the sort it replaced).
    #[test]
    fn median_inplace_matches_the_sorted_median() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for n in 1..200 {
            let v: Vec<f64> = (0..n)
                .map(|_| match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => -0.0,
                    2 => rng.random_range(-3..3) as f64,
                    _ => rng.random_range(-1.0..1.0),
                })
                .collect();
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            let want = if n % 2 == 1 {
                sorted[n / 2]
            } else {
                0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
            };
            let got = median_inplace(&mut v.clone());
            assert_eq!(got.to_bits(), want.to_bits(), "{v:?}");
        }
    }

    /// Seeded Gaussian noise by Box–Muller (rand_distr is not a dev-dependency).
    fn gaussian(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A 3 s record at 1 kHz: bias, noise, and a 100 ms half-sine bump at `at`.
    fn record(at: usize, bias: f64, noise: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..3000)
            .map(|n| {
                let bump = if n >= at && n < at + 100 {
                    (std::f64::consts::PI * (n - at) as f64 / 100.0).sin()
                } else {
                    0.0
                };
                bias + bump + noise * gaussian(&mut rng)
            })
            .collect()
    }

    #[test]
    fn onset_is_found_near_the_event_whatever_the_bias() {
        for (at, seed) in [(700, 1), (1234, 2), (1500, 3)] {
            let a = detect_onset(&record(at, 0.3, 0.01, seed), 1000.0).unwrap();
            let b = detect_onset(&record(at, -4.0, 0.01, seed), 1000.0).unwrap();
            // The zero-phase filter spreads the bump ~10 ms either way.
            assert!(a + 15 >= at && a <= at + 10, "event at {at}, onset {a}");
            assert!(a.abs_diff(b) <= 1, "bias changed the onset: {a} vs {b}");
        }
        // Noise-free record: the 5 %-of-peak floor sets the threshold.
        let clean = record(900, 0.0, 0.0, 0);
        let o = detect_onset(&clean, 1000.0).unwrap();
        assert!(o + 15 >= 900 && o <= 910, "{o}");
    }

    #[test]
    fn no_event_or_short_record_gives_none() {
        assert_eq!(detect_onset(&[0.5; 3000], 1000.0), None);
        assert_eq!(detect_onset(&[0.5; 5], 1000.0), None);
        assert_eq!(detect_onset(&record(900, 0.0, 0.01, 4), 20.0), None);
    }

    #[test]
    fn crop_is_inclusive_and_checked() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(crop(&x, 4, 2, 3), Some(&x[2..=7]));
        assert_eq!(crop(&x, 1, 2, 3), None);
        assert_eq!(crop(&x, 8, 2, 3), None);
    }

    #[test]
    fn xcorr_recovers_an_integer_shift() {
        let template_rec = record(1000, 0.0, 0.0, 0);
        let template = crop(&template_rec, 1000, 200, 500).unwrap();
        let shifted = record(1017, 0.0, 0.02, 9);
        assert_eq!(
            refine_by_xcorr(&shifted, 1000, template, 200, 30),
            Some(1017)
        );
        // Out of reach: the best lag within +-5 is the edge.
        assert_eq!(
            refine_by_xcorr(&shifted, 1000, template, 200, 5),
            Some(1005)
        );
    }
}
