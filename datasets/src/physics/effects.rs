//! The effect switches of the independent physics, by their canonical
//! names of `shared/EFFECTS.md`. Kept apart from the library's own
//! catalogue on purpose: this generator must not be built from the code it
//! checks; the names are the shared contract.

use std::fmt;
use std::str::FromStr;

/// An effect of EFFECTS.md (`none` is the empty set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Effect {
    /// Two trunk masses joined by a spine spring and damper.
    TrunkFlexibility,
    /// Foam law hardening in the total compression.
    SeatNonlinearity,
    /// Delayed neck-muscle force between head and trunk.
    MuscleReflex,
    /// Head pitching about the neck joint under gravity.
    HeadRotation,
    /// Seat contact that cannot pull.
    SeatSeparation,
}

impl Effect {
    /// Every effect, in catalogue order.
    pub const ALL: [Effect; 5] = [
        Effect::TrunkFlexibility,
        Effect::SeatNonlinearity,
        Effect::MuscleReflex,
        Effect::HeadRotation,
        Effect::SeatSeparation,
    ];

    /// The canonical name.
    pub fn name(self) -> &'static str {
        match self {
            Effect::TrunkFlexibility => "trunk-flexibility",
            Effect::SeatNonlinearity => "seat-nonlinearity",
            Effect::MuscleReflex => "muscle-reflex",
            Effect::HeadRotation => "head-rotation",
            Effect::SeatSeparation => "seat-separation",
        }
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name outside the catalogue.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown effect `{0}` (known: none, trunk-flexibility, seat-nonlinearity, muscle-reflex, head-rotation, seat-separation)")]
pub struct UnknownEffect(pub String);

impl FromStr for Effect {
    type Err = UnknownEffect;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Effect::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| UnknownEffect(s.to_string()))
    }
}

/// The effects switched on by a list of names: `none` adds nothing, repeats
/// count once; sorted in catalogue order.
pub fn parse(names: &[String]) -> Result<Vec<Effect>, UnknownEffect> {
    let mut out = Vec::new();
    for n in names.iter().filter(|n| n.as_str() != "none") {
        let e: Effect = n.parse()?;
        if !out.contains(&e) {
            out.push(e);
        }
    }
    out.sort();
    Ok(out)
}
