//! Transient or continuous excitation: how a dataset's trials are treated.
//!
//! A transient excitation (a speed bump, sticks, an impulse: one dominant
//! event) is aligned on its onset and averaged over trials, as the bump
//! study did (seed 000). A continuous one (a road ride, a sine, a sweep,
//! random vibration) has no event to align on, and its trials cannot be
//! averaged because each run has its own input (seed 002: three roads ×
//! three runs, each compared with the model driven by its own seat input):
//! every trial is kept whole, less the filter's edge transient.
//!
//! The mode is chosen from the manifest's `excitation.kind` and, for
//! `other`, from the data ([`single_dominant_event`]); `--align onset|none`
//! overrides the choice.

use super::align::median_inplace;
use serde::{Deserialize, Serialize};

/// What the user asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Align {
    /// Choose from the manifest and the data.
    #[default]
    Auto,
    /// Align on the event onset and average (an error when a trial has none).
    Onset,
    /// No alignment, no averaging: each trial's whole record.
    None,
}

impl std::str::FromStr for Align {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Align::Auto),
            "onset" => Ok(Align::Onset),
            "none" => Ok(Align::None),
            other => Err(format!("alignment `{other}`: expected onset, none or auto")),
        }
    }
}

/// How the trials were treated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Onset-aligned, cropped to a common window and averaged.
    #[default]
    Transient,
    /// Whole records, neither aligned nor averaged.
    Continuous,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Transient => "transient",
            Mode::Continuous => "continuous",
        })
    }
}

/// The mode and why it was chosen.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModeChoice {
    /// The mode.
    pub mode: Mode,
    /// Why, in words (for the report).
    pub reason: String,
}

/// Share of the peak that the largest excursion away from the peak may
/// reach for the peak to count as the single dominant event.
pub const DOMINANCE: f64 = 0.5;

/// Half-width of the window around the peak that belongs to the event, s
/// (a car's two axles cross a bump 0.23 s apart at 40 km/h and the body
/// rings for a few tenths of a second more).
pub const EVENT_HALF_WIDTH_S: f64 = 1.0;

/// Whether the (filtered) input record `x` holds one dominant event: its
/// largest excursion from the median is at least 1 / [`DOMINANCE`] times
/// every excursion farther than [`EVENT_HALF_WIDTH_S`] from it. A road ride
/// or random vibration peaks many times at similar levels; a bump rises
/// far above the cruising before and after it.
pub fn single_dominant_event(x: &[f64], fs_hz: f64) -> bool {
    if x.is_empty() {
        return false;
    }
    let med = median_inplace(&mut x.to_vec());
    let (ipeak, peak) = x
        .iter()
        .map(|v| (v - med).abs())
        .enumerate()
        .fold((0, 0.0f64), |b, (i, v)| if v > b.1 { (i, v) } else { b });
    if peak <= 0.0 {
        return false;
    }
    let half = (EVENT_HALF_WIDTH_S * fs_hz).round() as usize;
    let away = x
        .iter()
        .enumerate()
        .filter(|(i, _)| i.abs_diff(ipeak) > half)
        .fold(0.0f64, |m, (_, v)| m.max((v - med).abs()));
    away < DOMINANCE * peak
}

/// The mode for a dataset whose excitation is `kind`, asked `align`, with
/// `dominant` telling whether each trial's input has a single dominant
/// event (consulted only for kind `other` under [`Align::Auto`]).
pub fn choose(align: Align, kind: &str, dominant: impl FnOnce() -> bool) -> ModeChoice {
    let (mode, reason) = match align {
        Align::Onset => (
            Mode::Transient,
            "onset alignment asked (--align onset)".to_string(),
        ),
        Align::None => (
            Mode::Continuous,
            "no alignment asked (--align none)".to_string(),
        ),
        Align::Auto => match kind {
            "road" | "sine" | "sweep" => (
                Mode::Continuous,
                format!("excitation.kind `{kind}` is continuous"),
            ),
            "other" => {
                if dominant() {
                    (
                        Mode::Transient,
                        "excitation.kind `other` and every trial's input has a single dominant event"
                            .to_string(),
                    )
                } else {
                    (
                        Mode::Continuous,
                        "excitation.kind `other` without a single dominant event in every trial's input"
                            .to_string(),
                    )
                }
            }
            k => (
                Mode::Transient,
                format!("excitation.kind `{k}` is a transient event"),
            ),
        },
    };
    ModeChoice { mode, reason }
}

/// Whether the manifest alone (`align`, the excitation `kind`) makes the
/// trials continuous records, whatever their data: [`choose`] even with
/// every trial holding a single dominant event (the data's only way to
/// make them transient). Lets a reader skip what only transient trials need.
pub fn continuous_by_manifest(align: Align, kind: &str) -> bool {
    choose(align, kind, || true).mode == Mode::Continuous
}

#[cfg(test)]
mod tests {
    use super::*;

    const FS: f64 = 100.0;

    /// A deterministic pseudo-random record in [-1, 1].
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    #[test]
    fn a_bump_over_cruising_is_one_dominant_event() {
        let mut x: Vec<f64> = noise(1000, 1).iter().map(|v| 0.1 * v).collect();
        for (i, v) in x[300..330].iter_mut().enumerate() {
            *v += 3.0 * (std::f64::consts::PI * i as f64 / 30.0).sin();
        }
        assert!(single_dominant_event(&x, FS));
    }

    #[test]
    fn random_vibration_and_periodic_sticks_are_not() {
        assert!(!single_dominant_event(&noise(6000, 2), FS));
        let sticks: Vec<f64> = (0..800)
            .map(|i| if i % 20 == 5 { 1.0 } else { 0.0 })
            .collect();
        assert!(!single_dominant_event(&sticks, FS));
        assert!(!single_dominant_event(&[0.0; 50], FS));
    }

    #[test]
    fn the_manifest_kind_decides_unless_overridden() {
        let never = || panic!("the data need not be consulted");
        assert_eq!(choose(Align::Auto, "road", never).mode, Mode::Continuous);
        assert_eq!(choose(Align::Auto, "sweep", never).mode, Mode::Continuous);
        assert_eq!(
            choose(Align::Auto, "speed-bump", never).mode,
            Mode::Transient
        );
        assert_eq!(
            choose(Align::None, "speed-bump", never).mode,
            Mode::Continuous
        );
        assert_eq!(choose(Align::Onset, "road", never).mode, Mode::Transient);
        assert_eq!(choose(Align::Auto, "other", || true).mode, Mode::Transient);
        assert_eq!(
            choose(Align::Auto, "other", || false).mode,
            Mode::Continuous
        );
        assert_eq!("none".parse::<Align>(), Ok(Align::None));
        assert!("sideways".parse::<Align>().is_err());
    }

    #[test]
    fn only_the_data_can_leave_other_undecided() {
        assert!(continuous_by_manifest(Align::Auto, "road"));
        assert!(continuous_by_manifest(Align::None, "speed-bump"));
        assert!(!continuous_by_manifest(Align::Auto, "speed-bump"));
        assert!(!continuous_by_manifest(Align::Onset, "road"));
        // `other` may be continuous, but only its data tell.
        assert!(!continuous_by_manifest(Align::Auto, "other"));
    }
}
