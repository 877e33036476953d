//! The report pieces both pipelines share: a fitted value across
//! subjects, the held-out gap of one channel, the verdict and what a candidate adds to the base model, each
//! written in the JSON by its name.

use crate::model::effects::Effect;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// A fitted value across subjects (the folds of the design).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Uncertain {
    /// Mean over subjects.
    pub mean: f64,
    /// Sample standard deviation over subjects.
    pub sd: f64,
    /// Standard error of the mean, `sd / sqrt(subjects)`.
    pub se: f64,
}

/// The gap on one channel (held out, pooled over subjects, or over the
/// test runs on continuous records).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelGap {
    /// Mean over subjects of the PCC of model and measured test average.
    pub pcc: f64,
    /// Normalised RMSD, `sqrt(Σ residual² / Σ measured²)` over subjects.
    pub rmsd: f64,
    /// The same with the noise floor in place of the residual.
    pub noise_floor_rmsd: f64,
    /// Share of the residual energy above the floor, `max(0, 1 − floor/residual)`.
    pub above_floor_fraction: f64,
    /// The gap statistic `Q = Σ residual² / Σ se²`.
    pub q: f64,
    /// Its critical value (the bootstrap null of the held-out procedure, α / channels).
    pub q_critical: f64,
    /// `q > q_critical`: a gap above the floor.
    pub significant: bool,
    /// Σ residual² over subjects and samples, (m/s²)².
    #[serde(skip)]
    pub energy: f64,
    /// Σ se² over subjects and samples, (m/s²)².
    #[serde(skip)]
    pub floor_energy: f64,
    /// Σ residual² per subject, (m/s²)² (summing to `energy`).
    #[serde(skip)]
    pub subject_energy: Vec<f64>,
}

/// What the diagnosis concludes; in the JSON its name: `none`,
/// `unexplained`, the effect's canonical name, or `a+b` for two effects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// No channel's held-out residual exceeds its noise floor.
    None,
    /// A gap above the floor that no candidate explains.
    Unexplained,
    /// The candidate effect that explains the gap (never [`Effect::None`]).
    Effect(Effect),
    /// Two effects that together explain a gap no single one does.
    Pair(Effect, Effect),
}

impl Verdict {
    /// The named effect, if a single one.
    pub fn effect(self) -> Option<Effect> {
        match self {
            Verdict::Effect(e) => Some(e),
            _ => None,
        }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Verdict::None => f.write_str("none"),
            Verdict::Unexplained => f.write_str("unexplained"),
            Verdict::Effect(e) => f.write_str(e.name()),
            Verdict::Pair(a, b) => write!(f, "{}+{}", a.name(), b.name()),
        }
    }
}

/// A verdict name that is neither `none`, `unexplained`, a candidate nor a
/// pair of candidates `a+b`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown verdict `{0}` (known: none, unexplained, trunk-flexibility, seat-nonlinearity, muscle-reflex, head-rotation, seat-separation, or two of them joined by `+`)")]
pub struct UnknownVerdict(pub String);

impl FromStr for Verdict {
    type Err = UnknownVerdict;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let unknown = || UnknownVerdict(s.to_string());
        let effect = |e: &str| match e.parse() {
            Ok(Effect::None) | Err(_) => Err(unknown()),
            Ok(e) => Ok(e),
        };
        match s {
            "none" => Ok(Verdict::None),
            "unexplained" => Ok(Verdict::Unexplained),
            _ => match s.split_once('+') {
                Some((a, b)) => Ok(Verdict::Pair(effect(a)?, effect(b)?)),
                None => effect(s).map(Verdict::Effect),
            },
        }
    }
}

impl Serialize for Verdict {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Verdict {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// What a scored candidate adds to the base model; in the JSON its name:
/// the effect's canonical name, or `a+b` for a pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CandidateEffect {
    /// One effect of the catalogue.
    Single(Effect),
    /// Two effects fitted together.
    Pair(Effect, Effect),
}

impl CandidateEffect {
    /// The effect of a single candidate, `None` for a pair.
    pub fn single(self) -> Option<Effect> {
        match self {
            CandidateEffect::Single(e) => Some(e),
            CandidateEffect::Pair(..) => None,
        }
    }
}

impl From<Effect> for CandidateEffect {
    fn from(e: Effect) -> Self {
        CandidateEffect::Single(e)
    }
}

impl fmt::Display for CandidateEffect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // `pad`: the table sets a width.
        match self {
            CandidateEffect::Single(e) => f.pad(e.name()),
            CandidateEffect::Pair(a, b) => f.pad(&format!("{}+{}", a.name(), b.name())),
        }
    }
}

impl Serialize for CandidateEffect {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::{CandidateEffect, Verdict};
    use crate::model::effects::Effect;

    #[test]
    fn verdict_names_are_the_json_strings_of_the_string_field() {
        for (v, name) in [
            (Verdict::None, "none"),
            (Verdict::Unexplained, "unexplained"),
            (
                Verdict::Effect(Effect::SeatNonlinearity),
                "seat-nonlinearity",
            ),
            (
                Verdict::Effect(Effect::TrunkFlexibility),
                "trunk-flexibility",
            ),
        ] {
            assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{name}\""));
            assert_eq!(name.parse::<Verdict>().unwrap(), v);
            assert_eq!(
                serde_json::from_str::<Verdict>(&format!("\"{name}\"")).unwrap(),
                v
            );
        }
        let err = "seat".parse::<Verdict>().unwrap_err();
        assert!(err.to_string().contains("unknown verdict `seat`"), "{err}");
    }

    #[test]
    fn candidate_effects_are_written_by_name() {
        let single = CandidateEffect::from(Effect::HeadRotation);
        let pair = CandidateEffect::Pair(Effect::TrunkFlexibility, Effect::SeatSeparation);
        assert_eq!(serde_json::to_string(&single).unwrap(), "\"head-rotation\"");
        assert_eq!(
            serde_json::to_string(&pair).unwrap(),
            "\"trunk-flexibility+seat-separation\""
        );
        assert_eq!(format!("{single:<15}|"), "head-rotation  |");
        assert_eq!(single.single(), Some(Effect::HeadRotation));
        assert_eq!(pair.single(), None);
    }
}
