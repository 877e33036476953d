//! Per-channel sensor bias: the mean of the at-rest / cruising part before
//! the event (shared/DATASET_FORMAT.md: "a raw recording may still carry a
//! constant sensor bias per channel ... the first part of a trial is the
//! vehicle at rest or cruising before the event"), and for continuous
//! records ([`Bias`]) the kept record's mean or a stated high-pass.

use std::fmt;
use std::str::FromStr;

/// Order of the stated high-pass (one pass; zero-phase filtering doubles it).
pub const HIGHPASS_ORDER: usize = 2;

/// How a continuous record's bias is removed (from the record's mean or
/// by a stated high-pass); written `mean` or
/// `highpass:F` with F the cut-off in Hz.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bias {
    /// Each channel's mean over the kept record is subtracted.
    Mean,
    /// A zero-phase Butterworth high-pass of order [`HIGHPASS_ORDER`]
    /// removes the bias and any drift slower than the cut-off.
    HighPass {
        /// -3 dB frequency of one pass, Hz.
        cutoff_hz: f64,
    },
}

impl fmt::Display for Bias {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Bias::Mean => write!(f, "mean"),
            Bias::HighPass { cutoff_hz } => write!(f, "highpass:{cutoff_hz}"),
        }
    }
}

impl FromStr for Bias {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let expected = "expected `mean` or `highpass:F` with F a cut-off in Hz > 0";
        match s.split_once(':') {
            None if s == "mean" => Ok(Bias::Mean),
            Some(("highpass", f)) => match f.parse::<f64>() {
                Ok(cutoff_hz) if cutoff_hz.is_finite() && cutoff_hz > 0.0 => {
                    Ok(Bias::HighPass { cutoff_hz })
                }
                _ => Err(format!("`{s}`: {expected}")),
            },
            _ => Err(format!("`{s}`: {expected}")),
        }
    }
}

/// Mean of `x[..end]`, the pre-event window; `None` if it is empty or
/// longer than `x`.
pub fn pre_event_mean(x: &[f64], end: usize) -> Option<f64> {
    if end == 0 || end > x.len() {
        return None;
    }
    Some(x[..end].iter().sum::<f64>() / end as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bias_is_parsed_and_written_back() {
        assert_eq!("mean".parse(), Ok(Bias::Mean));
        let hp: Bias = "highpass:0.2".parse().unwrap();
        assert_eq!(hp, Bias::HighPass { cutoff_hz: 0.2 });
        assert_eq!(hp.to_string(), "highpass:0.2");
        for bad in [
            "",
            "median",
            "highpass",
            "highpass:",
            "highpass:0",
            "highpass:-1",
            "highpass:x",
            "highpass:inf",
            "mean:1",
        ] {
            let e = bad.parse::<Bias>().unwrap_err();
            assert!(e.contains("expected `mean` or `highpass:F`"), "{bad}: {e}");
        }
    }

    #[test]
    fn mean_of_the_pre_event_window_only() {
        let x = vec![1.0, 3.0, 2.0, 10.0, 12.0];
        assert_eq!(pre_event_mean(&x, 3), Some(2.0));
        assert_eq!(pre_event_mean(&x, 0), None);
        assert_eq!(pre_event_mean(&x, 6), None);
    }
}
