//! Ensemble averages of aligned trials with their scatter: the fit targets
//! (the bump study fitted "the statistical averages of the acceleration
//! characteristics for all 120 measurements", seed 000) and their noise
//! floor (the standard error of the mean).

use super::PreprocessError;

/// Per-sample statistics of one channel over a set of trials.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelStats {
    /// Mean over trials.
    pub mean: Vec<f64>,
    /// Sample standard deviation over trials (n − 1 divisor); NaN for one trial.
    pub sd: Vec<f64>,
    /// Standard error of the mean, `sd / sqrt(n)`; NaN for one trial.
    pub se: Vec<f64>,
}

/// Statistics of every channel over `n_trials` aligned trials.
#[derive(Clone, Debug, PartialEq)]
pub struct Average {
    /// Trials averaged.
    pub n_trials: usize,
    /// One entry per channel, in channel order.
    pub channels: Vec<ChannelStats>,
}

/// Averages channel-major trials of identical shape (two passes over the
/// trials in the given order: mean, then squared deviations).
pub fn average<'a, I>(trials: I) -> Result<Average, PreprocessError>
where
    I: IntoIterator<Item = &'a [Vec<f64>]>,
{
    let trials: Vec<&[Vec<f64>]> = trials.into_iter().collect();
    let first = trials.first().ok_or(PreprocessError::EmptyAverage)?;
    let shape = |t: &[Vec<f64>]| (t.len(), t.first().map_or(0, Vec::len));
    let expected = shape(first);
    for (index, t) in trials.iter().enumerate() {
        if t.len() != expected.0 || t.iter().any(|c| c.len() != expected.1) {
            // Report the first channel length that differs, if any does.
            let len = t.iter().map(Vec::len).find(|&l| l != expected.1);
            let found = (t.len(), len.unwrap_or(expected.1));
            return Err(PreprocessError::ShapeMismatch {
                index,
                expected,
                found,
            });
        }
    }
    let n = trials.len() as f64;
    let channels = (0..expected.0)
        .map(|c| {
            let mut mean = vec![0.0; expected.1];
            for t in &trials {
                mean.iter_mut().zip(&t[c]).for_each(|(m, v)| *m += v);
            }
            mean.iter_mut().for_each(|m| *m /= n);
            let mut sd = vec![0.0; expected.1];
            for t in &trials {
                for ((s, v), m) in sd.iter_mut().zip(&t[c]).zip(&mean) {
                    *s += (v - m) * (v - m);
                }
            }
            sd.iter_mut().for_each(|s| *s = (*s / (n - 1.0)).sqrt());
            let se = sd.iter().map(|s| s / n.sqrt()).collect();
            ChannelStats { mean, sd, se }
        })
        .collect();
    Ok(Average {
        n_trials: trials.len(),
        channels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_sd_and_se_by_hand() {
        let a = vec![vec![1.0, 2.0, 3.0], vec![0.0, 0.0, 0.0]];
        let b = vec![vec![3.0, 4.0, 5.0], vec![0.0, 1.0, 0.0]];
        let c = vec![vec![2.0, 3.0, 4.0], vec![0.0, 2.0, 0.0]];
        let avg = average([a.as_slice(), b.as_slice(), c.as_slice()]).unwrap();
        assert_eq!(avg.n_trials, 3);
        assert_eq!(avg.channels[0].mean, vec![2.0, 3.0, 4.0]);
        assert_eq!(avg.channels[0].sd, vec![1.0, 1.0, 1.0]);
        assert_eq!(avg.channels[1].sd, vec![0.0, 1.0, 0.0]);
        assert!((avg.channels[0].se[1] - 1.0 / 3f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn one_trial_has_undefined_scatter_and_shapes_must_match() {
        let a = vec![vec![1.0, 2.0]];
        let avg = average([a.as_slice()]).unwrap();
        assert_eq!(avg.channels[0].mean, vec![1.0, 2.0]);
        assert!(avg.channels[0].sd[0].is_nan());
        let b = vec![vec![1.0, 2.0, 3.0]];
        assert_eq!(
            average([a.as_slice(), b.as_slice()]),
            Err(PreprocessError::ShapeMismatch {
                index: 1,
                expected: (1, 2),
                found: (1, 3)
            })
        );
        assert_eq!(
            average(Vec::<&[Vec<f64>]>::new()),
            Err(PreprocessError::EmptyAverage)
        );
    }
}
