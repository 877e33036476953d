//! What the preprocessing is asked to do ([`PreprocessOptions`]).

use super::align::OnsetOptions;
use super::bias::Bias;
use super::mode::Align;
use crate::dsp::ButterworthSpec;

/// What [`super::preprocess`] does.
#[derive(Clone, Debug, PartialEq)]
pub struct PreprocessOptions {
    /// Subtract each channel's pre-event mean.
    pub remove_bias: bool,
    /// Zero-phase low-pass; `None` = no filtering. Ignored (not applied)
    /// when the manifest's `filtered` is not null.
    pub filter: Option<ButterworthSpec>,
    /// Threshold onset detector.
    pub onset: OnsetOptions,
    /// Samples excluded from the bias window just before the onset, seconds
    /// (the zero-phase filter moves the detected onset earlier than the raw
    /// event starts).
    pub bias_guard_s: f64,
    /// Window before the onset, seconds; `None` = the longest every trial
    /// allows.
    pub pre_s: Option<f64>,
    /// Window after the onset, seconds; `None` = the longest every trial
    /// allows.
    pub post_s: Option<f64>,
    /// Refine each onset by cross-correlation with the input channel's
    /// average within this many seconds either way; `None` = the threshold
    /// onset only. Default 20 ms: on real floor noise (tests/
    /// preprocess_real_noise.rs) threshold onsets scatter over ~10 samples
    /// at 500 Hz, refined ones over ~3.
    pub xcorr_max_lag_s: Option<f64>,
    /// Onset alignment and averaging, whole records, or chosen from the
    /// manifest and the data (the default).
    pub align: Align,
    /// Continuous records: bias from the kept record's mean (the default)
    /// or a stated high-pass (refused for transient excitation, whose bias
    /// is the pre-event mean). Ignored without `remove_bias`.
    pub bias: Bias,
}

impl Default for PreprocessOptions {
    /// Bias removal, the bump study's 2nd-order 15 Hz filter, threshold
    /// onsets refined by cross-correlation within 20 ms, 20 ms bias guard,
    /// the longest common window.
    fn default() -> Self {
        PreprocessOptions {
            remove_bias: true,
            filter: Some(ButterworthSpec::default()),
            onset: OnsetOptions::default(),
            bias_guard_s: 0.02,
            pre_s: None,
            post_s: None,
            xcorr_max_lag_s: Some(0.02),
            align: Align::Auto,
            bias: Bias::Mean,
        }
    }
}
