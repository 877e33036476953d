//! One experiment (trial) of input–output data, checked once on construction.

use super::ArmaxError;

/// One trial: seat acceleration `u` (input) and head acceleration `y` (output) sampled together.
///
/// Trials are separate experiments: estimation never stitches one trial's end to the next
/// one's start. The samples are finite and `u.len() == y.len() >= 1` (checked by
/// [`ArmaxData::from_channels`], so every other function may rely on it).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmaxData {
    u: Vec<f64>,
    y: Vec<f64>,
}

impl ArmaxData {
    /// Builds a trial from its input and output channels.
    ///
    /// Errors: different lengths, no samples, or a non-finite sample (named by channel and index).
    pub fn from_channels(u: Vec<f64>, y: Vec<f64>) -> Result<Self, ArmaxError> {
        if u.len() != y.len() {
            return Err(ArmaxError::LengthMismatch {
                u_len: u.len(),
                y_len: y.len(),
            });
        }
        if u.is_empty() {
            return Err(ArmaxError::EmptyTrial);
        }
        check_finite("u", &u)?;
        check_finite("y", &y)?;
        Ok(Self { u, y })
    }

    /// Input samples.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Output samples.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Always `false`: a trial has at least one sample.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}

/// Errors on the first non-finite sample of `x`.
pub(crate) fn check_finite(channel: &'static str, x: &[f64]) -> Result<(), ArmaxError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ArmaxError::NonFinite {
            channel,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_mismatch_empty_and_nan() {
        assert_eq!(
            ArmaxData::from_channels(vec![0.0; 3], vec![0.0; 2]),
            Err(ArmaxError::LengthMismatch { u_len: 3, y_len: 2 })
        );
        assert_eq!(
            ArmaxData::from_channels(vec![], vec![]),
            Err(ArmaxError::EmptyTrial)
        );
        let err = ArmaxData::from_channels(vec![0.0, 1.0], vec![0.0, f64::NAN]).unwrap_err();
        assert!(matches!(
            err,
            ArmaxError::NonFinite {
                channel: "y",
                index: 1,
                ..
            }
        ));
        assert_eq!(
            err.to_string(),
            "y[1] = NaN is not finite: expected finite samples"
        );
    }
}
