//! How much of the gap a candidate closes, measured against what a correct
//! model can reach.
//!
//! A correct model does not reach the noise floor on held-out data: its
//! fit half absorbs that half's scatter into the fitted parameters, so its
//! held-out residual carries both halves' scatter (the null's mean `Q` is
//! ≈ 2–3, not 1). Measured against the floor, the true form itself closes
//! only part of the gap. Here the reference level is the residual energy a
//! correct model is expected to leave after the whole held-out procedure
//! (the null's mean, per subject): the shrink is
//! `Σ (E_base − E_with) / Σ (E_base − E_correct)` over the subjects and the
//! channels whose base residual lies above that level, so that the true
//! form reads 1 within its sampling error, with a percentile bootstrap
//! interval over subjects (the subjects are the independent units).
//!
//! The pipelines estimate the level (`transient/null.rs`,
//! `continuous/gap.rs`); this module only measures against it. The
//! transient level is that of the base model's parameter count; a
//! candidate with `k` more parameters is expected to leave slightly more
//! (≈ `k / n_eff` of it), so a true form with many extra parameters may
//! read a few percent under 1.

use crate::diagnose::stats;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Bootstrap replicates of the interval.
const REPLICATES: usize = 2000;

/// Coverage of the interval.
const COVERAGE: f64 = 0.95;

/// One channel's held-out residual energies per subject, (m/s²)².
#[derive(Clone, Copy, Debug)]
pub struct Levels<'a> {
    /// The base model's.
    pub base: &'a [f64],
    /// The candidate's.
    pub with: &'a [f64],
    /// What a correct model is expected to leave.
    pub correct: &'a [f64],
}

/// The share of the gap closed, with its interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shrink {
    /// `Σ (E_base − E_with) / Σ (E_base − E_correct)` (NaN when no channel's
    /// base residual lies above the correct-model level).
    pub fraction: f64,
    /// 95 % percentile bootstrap interval over subjects (NaN with fewer
    /// than two subjects).
    pub interval: [f64; 2],
}

/// The shrink of `channels` pooled (one entry per channel; every channel
/// has the same subjects).
pub fn shrink(channels: &[Levels]) -> Shrink {
    let subjects = channels.first().map_or(0, |c| c.base.len());
    let fraction = weighted(channels, &vec![1.0; subjects]);
    if subjects < 2 {
        return Shrink {
            fraction,
            interval: [f64::NAN; 2],
        };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x7368_7269_6e6b);
    let mut weights = vec![0.0; subjects];
    let mut replicates = Vec::with_capacity(REPLICATES);
    for _ in 0..REPLICATES {
        weights.iter_mut().for_each(|w| *w = 0.0);
        for _ in 0..subjects {
            weights[rng.random_range(0..subjects)] += 1.0;
        }
        let f = weighted(channels, &weights);
        if f.is_finite() {
            replicates.push(f);
        }
    }
    let tail = (1.0 - COVERAGE) / 2.0;
    let interval = if replicates.is_empty() {
        [f64::NAN; 2]
    } else {
        [
            stats::quantile(&replicates, tail),
            stats::quantile(&replicates, 1.0 - tail),
        ]
    };
    Shrink { fraction, interval }
}

/// The shrink with subject `s` counted `w[s]` times.
fn weighted(channels: &[Levels], w: &[f64]) -> f64 {
    let (mut closed, mut gap) = (0.0, 0.0);
    for c in channels {
        let sum = |a: &[f64], b: &[f64]| -> f64 {
            a.iter().zip(b).zip(w).map(|((a, b), w)| w * (a - b)).sum()
        };
        let g = sum(c.base, c.correct);
        if g > 0.0 {
            gap += g;
            closed += sum(c.base, c.with);
        }
    }
    if gap > 0.0 {
        closed / gap
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correct_level_reads_one_and_the_base_zero() {
        let base = [10.0, 12.0, 9.0, 11.0];
        let correct = [4.0, 5.0, 3.0, 4.5];
        let half: Vec<f64> = base
            .iter()
            .zip(&correct)
            .map(|(b, c)| (b + c) / 2.0)
            .collect();
        let at = |with: &[f64]| {
            shrink(&[Levels {
                base: &base,
                with,
                correct: &correct,
            }])
        };
        assert_eq!(at(&correct).fraction, 1.0);
        assert_eq!(at(&base).fraction, 0.0);
        let h = at(&half);
        assert!((h.fraction - 0.5).abs() < 1e-12);
        // Every subject closes exactly half: no spread to sample.
        assert!((h.interval[0] - 0.5).abs() < 1e-12 && (h.interval[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn channels_without_a_gap_are_left_out_and_the_interval_holds_the_scatter() {
        // Channel 2's base is at the correct level: it adds nothing.
        let (b1, c1) = ([10.0, 10.0, 10.0], [4.0, 4.0, 4.0]);
        let w1 = [4.0, 7.0, 5.5];
        let (b2, c2, w2) = ([3.0, 3.0, 3.0], [3.0, 3.0, 3.0], [9.0, 9.0, 9.0]);
        let s = shrink(&[
            Levels {
                base: &b1,
                with: &w1,
                correct: &c1,
            },
            Levels {
                base: &b2,
                with: &w2,
                correct: &c2,
            },
        ]);
        // (6 + 3 + 4.5) / 18.
        assert!((s.fraction - 0.75).abs() < 1e-12);
        // The subjects close 1, 0.5 and 0.75: the interval lies within.
        assert!(s.interval[0] >= 0.5 - 1e-12 && s.interval[1] <= 1.0 + 1e-12);
        assert!(s.interval[0] < 0.75 && s.interval[1] > 0.75);
        let one = shrink(&[Levels {
            base: &b1[..1],
            with: &w1[..1],
            correct: &c1[..1],
        }]);
        assert!(one.interval[0].is_nan());
    }
}
