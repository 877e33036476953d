//! Segment masses from body mass by Winter's anthropometric table
//! (D. A. Winter, *Biomechanics and Motor Control of Human Movement*,
//! Table 4.1), as the bump study (seed 000) did.
//!
//! A seated occupant's "trunk" in the lumped models carries the arms, so
//! `trunk` here is Winter's trunk plus both arms (upper arm, forearm, hand):
//! 0.497 + 2·(0.028 + 0.016 + 0.006) = 0.597 of body mass. This reproduces the
//! example of `DATASET_FORMAT.md` (76 kg → head 6.16 kg, trunk 45.4 kg).

use crate::dataset::Subject;
use std::collections::BTreeMap;

/// Winter's head-and-neck fraction of body mass.
pub const HEAD_NECK: f64 = 0.081;
/// Winter's trunk fraction of body mass (thorax, abdomen, pelvis).
pub const TRUNK: f64 = 0.497;
/// Winter's fraction of one upper arm.
pub const UPPER_ARM: f64 = 0.028;
/// Winter's fraction of one forearm.
pub const FOREARM: f64 = 0.016;
/// Winter's fraction of one hand.
pub const HAND: f64 = 0.006;
/// Winter's fraction of one thigh.
pub const THIGH: f64 = 0.100;

/// Segment masses (kg) by site name for a body of `mass_kg`: `head`,
/// `trunk` (with arms), `thighs`.
pub fn winter_segments(mass_kg: f64) -> BTreeMap<String, f64> {
    let arms = 2.0 * (UPPER_ARM + FOREARM + HAND);
    BTreeMap::from([
        ("head".to_string(), HEAD_NECK * mass_kg),
        ("trunk".to_string(), (TRUNK + arms) * mass_kg),
        ("thighs".to_string(), 2.0 * THIGH * mass_kg),
    ])
}

/// A subject's segment masses: the manifest's `segments_kg` where given,
/// Winter's table for the rest.
pub fn segments_for(subject: &Subject) -> BTreeMap<String, f64> {
    let mut seg = winter_segments(subject.mass_kg);
    if let Some(given) = &subject.segments_kg {
        for (k, v) in given {
            seg.insert(k.clone(), *v);
        }
    }
    seg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_the_format_example() {
        let s = winter_segments(76.0);
        assert!((s["head"] - 6.16).abs() < 0.005);
        assert!((s["trunk"] - 45.4).abs() < 0.05);
    }
}
