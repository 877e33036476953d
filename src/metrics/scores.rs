//! PCC, normalised RMSD and correlation percent from running sums.
//!
//! With `m` the measured (experimental) and `s` the simulated history over
//! `n` samples:
//! - PCC `r = (n Σsm − Σs Σm) / sqrt((n Σs² − (Σs)²)(n Σm² − (Σm)²))`
//!   (seed 002, PCC).
//! - RMSD `= sqrt(Σ(m − s)² / Σm²)` (seed 002, eq. 1: "exp" is `m`, "the"
//!   is `s`). Σ(m − s)² is accumulated directly rather than expanded as
//!   `Σm² − 2Σsm + Σs²`: the expansion cancels to rounding noise exactly
//!   when a fit is good, and recovery tests need RMSD resolved far below 1e-8.
//! - Correlation percent `= 100 r`: the bump study (seed 000) reports head
//!   79.34–91.85 % and trunk 63.87–65.34 % "correlation" without a formula;
//!   we read it as 100 × PCC, the usual MATLAB `corrcoef` figure.
//!
//! The raw-moment PCC loses digits when a signal's mean is large against its
//! spread; the signals scored here are bias-removed accelerations (mean near
//! 0), where it is accurate to ~1e-15.

use super::MetricsError;

/// Sums of the measured history, computed once per target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetSums {
    /// Samples.
    pub n: usize,
    /// Σm.
    pub sum: f64,
    /// Σm².
    pub sum_sq: f64,
}

impl TargetSums {
    /// Sums of `measured`, in sample order.
    pub fn of(measured: &[f64]) -> Self {
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for &m in measured {
            sum += m;
            sum_sq += m * m;
        }
        TargetSums {
            n: measured.len(),
            sum,
            sum_sq,
        }
    }
}

/// Running sums of a simulated history against its target, fed one sample
/// at a time with [`push`](Self::push).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimSums {
    /// Samples pushed.
    pub n: usize,
    /// Σs.
    pub sum: f64,
    /// Σs².
    pub sum_sq: f64,
    /// Σs·m.
    pub sum_cross: f64,
    /// Σ(m − s)².
    pub sum_sq_err: f64,
}

impl SimSums {
    /// Adds simulated sample `s` with its measured sample `m`.
    ///
    /// Products are accumulated with fused multiply–add: the fitting
    /// kernel (`sim::batch`) does exactly this on FMA hardware, and
    /// `mul_add` is exactly rounded everywhere (in software where the CPU
    /// lacks FMA), so kernel and slice scores agree to the bit on any
    /// machine.
    #[inline(always)]
    pub fn push(&mut self, s: f64, m: f64) {
        let e = m - s;
        self.n += 1;
        self.sum += s;
        self.sum_sq = s.mul_add(s, self.sum_sq);
        self.sum_cross = s.mul_add(m, self.sum_cross);
        self.sum_sq_err = e.mul_add(e, self.sum_sq_err);
    }

    /// Sums of `simulated` against `measured` in sample order, over the
    /// shorter of the two (the slice functions check the lengths first).
    ///
    /// An FMA build of the loop is chosen at run time where the CPU has it
    /// (the same bits: `mul_add` is exactly rounded either way; without it
    /// every product is a call into the library's `fma`, 13 % of a
    /// diagnosis' time).
    pub fn of(simulated: &[f64], measured: &[f64]) -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports FMA, checked just above.
                return unsafe { Self::of_fma(simulated, measured) };
            }
        }
        Self::of_impl(simulated, measured)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    unsafe fn of_fma(simulated: &[f64], measured: &[f64]) -> Self {
        Self::of_impl(simulated, measured)
    }

    #[inline(always)]
    fn of_impl(simulated: &[f64], measured: &[f64]) -> Self {
        let mut acc = SimSums::default();
        for (&s, &m) in simulated.iter().zip(measured) {
            acc.push(s, m);
        }
        acc
    }
}

/// The scores of one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    /// Pearson correlation coefficient, in [-1, 1].
    pub pcc: f64,
    /// Normalised RMSD, seed 002 eq. 1 (0 = perfect).
    pub rmsd: f64,
}

impl Scores {
    /// Scores from the target's and the simulation's sums: the single
    /// implementation behind every function of this module.
    pub fn from_sums(target: &TargetSums, sim: &SimSums) -> Result<Scores, MetricsError> {
        let rmsd = rmsd_from_sums(target, sim)?;
        if target.n < 2 {
            return Err(MetricsError::TooShort(target.n));
        }
        let n = target.n as f64;
        let var_m = n * target.sum_sq - target.sum * target.sum;
        let var_s = n * sim.sum_sq - sim.sum * sim.sum;
        if var_m <= 0.0 {
            return Err(MetricsError::ZeroVariance("measured"));
        }
        if var_s <= 0.0 {
            return Err(MetricsError::ZeroVariance("simulated"));
        }
        let cov = n * sim.sum_cross - sim.sum * target.sum;
        let pcc = (cov / (var_s * var_m).sqrt()).clamp(-1.0, 1.0);
        Ok(Scores { pcc, rmsd })
    }

    /// The bump study's correlation percentage, `100 · pcc`.
    pub fn correlation_percent(&self) -> f64 {
        100.0 * self.pcc
    }
}

/// Normalised RMSD (seed 002 eq. 1) from sums; needs only a nonzero
/// measurement, so a constant simulation still scores.
pub fn rmsd_from_sums(target: &TargetSums, sim: &SimSums) -> Result<f64, MetricsError> {
    if target.n != sim.n {
        return Err(MetricsError::LengthMismatch {
            measured: target.n,
            simulated: sim.n,
        });
    }
    if target.sum_sq <= 0.0 {
        return Err(MetricsError::ZeroEnergy);
    }
    Ok((sim.sum_sq_err / target.sum_sq).sqrt())
}

/// Length check shared by the slice functions.
fn same_len(measured: &[f64], simulated: &[f64]) -> Result<(), MetricsError> {
    if measured.len() == simulated.len() {
        Ok(())
    } else {
        Err(MetricsError::LengthMismatch {
            measured: measured.len(),
            simulated: simulated.len(),
        })
    }
}

/// PCC and RMSD of `simulated` against `measured`.
pub fn scores(measured: &[f64], simulated: &[f64]) -> Result<Scores, MetricsError> {
    same_len(measured, simulated)?;
    Scores::from_sums(&TargetSums::of(measured), &SimSums::of(simulated, measured))
}

/// Pearson correlation coefficient of `simulated` against `measured`.
pub fn pcc(measured: &[f64], simulated: &[f64]) -> Result<f64, MetricsError> {
    scores(measured, simulated).map(|s| s.pcc)
}

/// Normalised RMSD, seed 002 eq. 1: `sqrt(Σ(m − s)² / Σm²)`. Needs only a
/// nonzero measurement (a constant simulation is fine).
pub fn rmsd(measured: &[f64], simulated: &[f64]) -> Result<f64, MetricsError> {
    same_len(measured, simulated)?;
    rmsd_from_sums(&TargetSums::of(measured), &SimSums::of(simulated, measured))
}

/// The bump study's correlation percentage, `100 · PCC`.
pub fn correlation_percent(measured: &[f64], simulated: &[f64]) -> Result<f64, MetricsError> {
    scores(measured, simulated).map(|s| s.correlation_percent())
}

/// Scores per channel (channel-major histories, same channel order).
pub fn channel_scores(
    measured: &[Vec<f64>],
    simulated: &[Vec<f64>],
) -> Result<Vec<Scores>, MetricsError> {
    if measured.len() != simulated.len() {
        return Err(MetricsError::ChannelCountMismatch {
            measured: measured.len(),
            simulated: simulated.len(),
        });
    }
    measured
        .iter()
        .zip(simulated)
        .enumerate()
        .map(|(channel, (m, s))| {
            scores(m, s).map_err(|e| MetricsError::Channel {
                channel,
                source: Box::new(e),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn hand_computed_example() {
        // m = 1,2,3,4; s = 1,3,2,5: centred cross sum 5.5, centred squares 5
        // and 8.75, so r = 5.5 / sqrt(43.75); Σ(m-s)² = 3, Σm² = 30.
        let (m, s) = ([1.0, 2.0, 3.0, 4.0], [1.0, 3.0, 2.0, 5.0]);
        let sc = scores(&m, &s).unwrap();
        assert!((sc.pcc - 5.5 / 43.75f64.sqrt()).abs() < 1e-15);
        assert!((sc.rmsd - 0.1f64.sqrt()).abs() < 1e-15);
        assert!((correlation_percent(&m, &s).unwrap() - 100.0 * sc.pcc).abs() < 1e-12);
    }

    #[test]
    fn analytic_limits() {
        let m: Vec<f64> = (0..50).map(|i| (i as f64 * 0.3).sin()).collect();
        let twice: Vec<f64> = m.iter().map(|v| 2.0 * v).collect();
        let neg: Vec<f64> = m.iter().map(|v| 3.0 - 0.5 * v).collect();
        assert_eq!(rmsd(&m, &m).unwrap(), 0.0);
        assert!((rmsd(&m, &twice).unwrap() - 1.0).abs() < 1e-15);
        assert!((rmsd(&m, &[0.0; 50]).unwrap() - 1.0).abs() < 1e-15);
        assert!((pcc(&m, &twice).unwrap() - 1.0).abs() < 1e-14);
        assert!((pcc(&m, &neg).unwrap() + 1.0).abs() < 1e-14);
    }

    #[test]
    fn undefined_scores_are_errors() {
        assert_eq!(
            pcc(&[1.0, 2.0], &[3.0, 3.0]),
            Err(MetricsError::ZeroVariance("simulated"))
        );
        assert_eq!(rmsd(&[0.0; 3], &[1.0; 3]), Err(MetricsError::ZeroEnergy));
        assert_eq!(
            scores(&[1.0, 2.0], &[1.0]),
            Err(MetricsError::LengthMismatch {
                measured: 2,
                simulated: 1
            })
        );
        assert!(matches!(
            channel_scores(
                &[vec![1.0, 2.0], vec![1.0, 1.0]],
                &[vec![1.0, 2.0], vec![1.0, 2.0]]
            ),
            Err(MetricsError::Channel { channel: 1, .. })
        ));
    }

    proptest! {
        #[test]
        fn streaming_is_bit_identical_and_matches_centred_formula(
            pairs in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 3..300),
        ) {
            let (m, s): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
            let target = TargetSums::of(&m);
            let mut acc = SimSums::default();
            for (&sv, &mv) in s.iter().zip(&m) {
                acc.push(sv, mv);
            }
            let streamed = Scores::from_sums(&target, &acc);
            let sliced = scores(&m, &s);
            prop_assert_eq!(streamed.clone(), sliced.clone());
            if let Ok(sc) = sliced {
                // Independent two-pass centred formula.
                let n = m.len() as f64;
                let (mm, ms) = (m.iter().sum::<f64>() / n, s.iter().sum::<f64>() / n);
                let cov: f64 = m.iter().zip(&s).map(|(a, b)| (a - mm) * (b - ms)).sum();
                let vm: f64 = m.iter().map(|a| (a - mm).powi(2)).sum();
                let vs: f64 = s.iter().map(|b| (b - ms).powi(2)).sum();
                prop_assert!((sc.pcc - cov / (vm * vs).sqrt()).abs() < 1e-10);
                let e: f64 = m.iter().zip(&s).map(|(a, b)| (a - b).powi(2)).sum();
                let em: f64 = m.iter().map(|a| a * a).sum();
                prop_assert!((sc.rmsd - (e / em).sqrt()).abs() < 1e-12);
            }
        }
    }
}
