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
/// trials in the given order: mean, then squared deviations; the passes are
/// [`Sums`] and [`Deviations`], which a streamed population uses alone).
pub fn average<'a, I>(trials: I) -> Result<Average, PreprocessError>
where
    I: IntoIterator<Item = &'a [Vec<f64>]>,
{
    let trials: Vec<&[Vec<f64>]> = trials.into_iter().collect();
    let first = trials.first().ok_or(PreprocessError::EmptyAverage)?;
    let mut sums = Sums::new(first);
    for t in &trials {
        sums.add(t)?;
    }
    let mut dev = sums.finish()?;
    for t in &trials {
        dev.add(t)?;
    }
    Ok(dev.finish())
}

/// The shape `(channels, samples)` of a channel-major trial.
fn shape(t: &[Vec<f64>]) -> (usize, usize) {
    (t.len(), t.first().map_or(0, Vec::len))
}

/// Checks trial `index` against the expected shape.
fn check_shape(
    t: &[Vec<f64>],
    expected: (usize, usize),
    index: usize,
) -> Result<(), PreprocessError> {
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
    Ok(())
}

/// First pass of an average: per-sample sums of the trials, added in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Sums {
    n: usize,
    shape: (usize, usize),
    sums: Vec<Vec<f64>>,
}

impl Sums {
    /// No trial yet; trials must have the shape of `like`.
    pub fn new(like: &[Vec<f64>]) -> Self {
        let shape = shape(like);
        Sums {
            n: 0,
            shape,
            sums: vec![vec![0.0; shape.1]; shape.0],
        }
    }

    /// Adds the next trial.
    pub fn add(&mut self, t: &[Vec<f64>]) -> Result<(), PreprocessError> {
        check_shape(t, self.shape, self.n)?;
        for (sum, ch) in self.sums.iter_mut().zip(t) {
            sum.iter_mut().zip(ch).for_each(|(m, v)| *m += v);
        }
        self.n += 1;
        Ok(())
    }

    /// The means; the second pass starts.
    pub fn finish(mut self) -> Result<Deviations, PreprocessError> {
        if self.n == 0 {
            return Err(PreprocessError::EmptyAverage);
        }
        let n = self.n as f64;
        self.sums.iter_mut().flatten().for_each(|m| *m /= n);
        Ok(Deviations {
            n: self.n,
            seen: 0,
            shape: self.shape,
            sq: vec![vec![0.0; self.shape.1]; self.shape.0],
            mean: self.sums,
        })
    }
}

/// Second pass of an average: squared deviations from the means, added in
/// the order of the first pass.
#[derive(Clone, Debug, PartialEq)]
pub struct Deviations {
    n: usize,
    seen: usize,
    shape: (usize, usize),
    mean: Vec<Vec<f64>>,
    sq: Vec<Vec<f64>>,
}

impl Deviations {
    /// The means of the first pass, per channel.
    pub fn mean(&self) -> &[Vec<f64>] {
        &self.mean
    }

    /// Adds the next trial.
    pub fn add(&mut self, t: &[Vec<f64>]) -> Result<(), PreprocessError> {
        check_shape(t, self.shape, self.seen)?;
        for ((sq, ch), mean) in self.sq.iter_mut().zip(t).zip(&self.mean) {
            for ((s, v), m) in sq.iter_mut().zip(ch).zip(mean) {
                *s += (v - m) * (v - m);
            }
        }
        self.seen += 1;
        Ok(())
    }

    /// The statistics (of the first pass's trials).
    pub fn finish(self) -> Average {
        let n = self.n as f64;
        let channels = self
            .mean
            .into_iter()
            .zip(self.sq)
            .map(|(mean, mut sd)| {
                sd.iter_mut().for_each(|s| *s = (*s / (n - 1.0)).sqrt());
                let se = sd.iter().map(|s| s / n.sqrt()).collect();
                ChannelStats { mean, sd, se }
            })
            .collect();
        Average {
            n_trials: self.n,
            channels,
        }
    }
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
