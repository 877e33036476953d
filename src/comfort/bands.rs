//! The comfort bands of ISO 2631-1:1997 Annex C (C.2.3): "approximate
//! indications of likely reactions to various magnitudes of overall vibration
//! total values in public transport". The bands overlap; a value in an
//! overlap belongs to both.

use serde::{Serialize, Serializer};

/// One band of ISO 2631-1 Annex C.2.3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ComfortBand {
    /// Less than 0.315 m/s².
    NotUncomfortable,
    /// 0.315 m/s² to 0.63 m/s².
    ALittleUncomfortable,
    /// 0.5 m/s² to 1 m/s².
    FairlyUncomfortable,
    /// 0.8 m/s² to 1.6 m/s².
    Uncomfortable,
    /// 1.25 m/s² to 2.5 m/s².
    VeryUncomfortable,
    /// Greater than 2 m/s².
    ExtremelyUncomfortable,
}

impl ComfortBand {
    /// Every band, mildest first.
    pub const ALL: [ComfortBand; 6] = [
        ComfortBand::NotUncomfortable,
        ComfortBand::ALittleUncomfortable,
        ComfortBand::FairlyUncomfortable,
        ComfortBand::Uncomfortable,
        ComfortBand::VeryUncomfortable,
        ComfortBand::ExtremelyUncomfortable,
    ];

    /// The standard's wording.
    pub fn label(self) -> &'static str {
        match self {
            ComfortBand::NotUncomfortable => "not uncomfortable",
            ComfortBand::ALittleUncomfortable => "a little uncomfortable",
            ComfortBand::FairlyUncomfortable => "fairly uncomfortable",
            ComfortBand::Uncomfortable => "uncomfortable",
            ComfortBand::VeryUncomfortable => "very uncomfortable",
            ComfortBand::ExtremelyUncomfortable => "extremely uncomfortable",
        }
    }

    /// Whether `a_w` (m/s²) lies in the band: "less than" and "greater
    /// than" are strict, "x to y" includes both ends.
    pub fn contains(self, a_w: f64) -> bool {
        match self {
            ComfortBand::NotUncomfortable => a_w < 0.315,
            ComfortBand::ALittleUncomfortable => (0.315..=0.63).contains(&a_w),
            ComfortBand::FairlyUncomfortable => (0.5..=1.0).contains(&a_w),
            ComfortBand::Uncomfortable => (0.8..=1.6).contains(&a_w),
            ComfortBand::VeryUncomfortable => (1.25..=2.5).contains(&a_w),
            ComfortBand::ExtremelyUncomfortable => a_w > 2.0,
        }
    }
}

impl std::fmt::Display for ComfortBand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

impl Serialize for ComfortBand {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.label())
    }
}

/// The band(s) holding `a_w` (m/s²), mildest first: one or two for any finite
/// value ≥ 0, none for NaN.
pub fn comfort_bands(a_w: f64) -> Vec<ComfortBand> {
    ComfortBand::ALL
        .into_iter()
        .filter(|b| b.contains(a_w))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ComfortBand::*;

    #[test]
    fn band_edges_and_overlaps_follow_annex_c() {
        assert_eq!(comfort_bands(0.0), [NotUncomfortable]);
        assert_eq!(comfort_bands(0.3149), [NotUncomfortable]);
        assert_eq!(comfort_bands(0.315), [ALittleUncomfortable]);
        assert_eq!(
            comfort_bands(0.55),
            [ALittleUncomfortable, FairlyUncomfortable]
        );
        assert_eq!(comfort_bands(0.7), [FairlyUncomfortable]);
        assert_eq!(comfort_bands(0.9), [FairlyUncomfortable, Uncomfortable]);
        assert_eq!(comfort_bands(1.3), [Uncomfortable, VeryUncomfortable]);
        assert_eq!(comfort_bands(2.0), [VeryUncomfortable]);
        assert_eq!(
            comfort_bands(2.2),
            [VeryUncomfortable, ExtremelyUncomfortable]
        );
        assert_eq!(comfort_bands(3.0), [ExtremelyUncomfortable]);
    }

    #[test]
    fn every_non_negative_value_has_a_band() {
        for i in 0..4000 {
            let a = i as f64 * 1e-3;
            let n = comfort_bands(a).len();
            assert!((1..=2).contains(&n), "{a}: {n} bands");
        }
    }
}
