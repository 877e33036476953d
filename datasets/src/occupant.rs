//! The occupant of each campaign: which `biodyn` model, its segment masses,
//! its parameter population, and how its response is read at the sensor sites.
//!
//! PROVISIONAL: until `biodyn::model` and `biodyn::sim` land on main this
//! module simulates the bump study's 2-DOF chain itself; it is replaced by the
//! library's model, effects and simulation then.

use crate::campaign::{CampaignKind, Spread, SubjectSpec};
use std::collections::BTreeMap;

/// An occupant error: unknown effect or parameter, or a simulation failure.
#[derive(Debug, thiserror::Error)]
pub enum OccupantError {
    /// An effect name outside the catalogue (EFFECTS.md).
    #[error("unknown effect `{0}` (known: trunk-flexibility, seat-nonlinearity, muscle-reflex, head-rotation, seat-separation, none)")]
    UnknownEffect(String),
    /// A parameter name the occupant model does not have.
    #[error("the {model} occupant has no parameter `{name}` (it has: {known})")]
    UnknownParam {
        /// Model name.
        model: String,
        /// The name asked for.
        name: String,
        /// The names it has.
        known: String,
    },
    /// Not available yet.
    #[error("{0}")]
    Unsupported(String),
}

/// Segment masses (Winter 2009, *Biomechanics and Motor Control of Human
/// Movement*, Table 4.1, as fractions of body mass): head and neck 0.081;
/// trunk 0.497 plus both arms 0.100 (the arms ride with the trunk) = 0.597.
pub fn segments_kg(subject: &SubjectSpec) -> BTreeMap<String, f64> {
    BTreeMap::from([
        ("head".to_string(), 0.081 * subject.mass_kg),
        ("trunk".to_string(), 0.597 * subject.mass_kg),
    ])
}

/// The parameter population of a campaign's base occupant.
///
/// Bump study (seed 000, Table 2, read as K1 = 48 ± 4 kN/m, B1 = 1482 ± 36
/// N·s/m, K2 = 23 ± 4 kN/m, B2 = 238 ± 7 N·s/m: the extraction lost the "k"
/// of the stiffness units). The table's SD is split into a between-subject
/// part and a 3 % (stiffness) / 1.2–1.5 % (damping) trial part so that the
/// total matches: √(3.5² + (0.03·48)²) ≈ 3.8, √(30² + (0.012·1482)²) ≈ 35,
/// √(3.8² + (0.03·23)²) ≈ 3.9, √(6² + (0.015·238)²) ≈ 7.0.
pub fn spreads(kind: CampaignKind) -> Vec<Spread> {
    let s = |name: &str, mean: f64, sd: f64, trial: f64| Spread {
        name: name.into(),
        mean: Some(mean),
        subject_rel_sd: sd / mean,
        trial_rel_sd: trial,
    };
    match kind {
        CampaignKind::Bump40 => vec![
            s("k1", 48_000.0, 3_500.0, 0.03),
            s("c1", 1_482.0, 30.0, 0.012),
            s("k2", 23_000.0, 3_800.0, 0.03),
            s("c2", 238.0, 6.0, 0.015),
        ],
        _ => Vec::new(),
    }
}

/// One parameter of the occupant population, resolved: the mean is the
/// campaign's value, the user's, or the model's default.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// Parameter name.
    pub name: String,
    /// Effect that added it (`None`: base model).
    pub effect: Option<String>,
    /// Population mean.
    pub mean: f64,
    /// Between-subject relative SD.
    pub subject_rel_sd: f64,
    /// Trial-to-trial relative SD.
    pub trial_rel_sd: f64,
}

/// The parameter population of campaign `kind` with `effects` on, means
/// overridden by `overrides` (name, value).
pub fn population(
    kind: CampaignKind,
    _subject: &SubjectSpec,
    effects: &[String],
    overrides: &[(String, f64)],
) -> Result<Vec<Param>, OccupantError> {
    if let Some(e) = effects.first() {
        return Err(OccupantError::UnknownEffect(e.clone()));
    }
    let mut pop: Vec<Param> = spreads(kind)
        .into_iter()
        .map(|s| Param {
            name: s.name,
            effect: None,
            mean: s.mean.unwrap_or(f64::NAN),
            subject_rel_sd: s.subject_rel_sd,
            trial_rel_sd: s.trial_rel_sd,
        })
        .collect();
    for (name, value) in overrides {
        match pop.iter_mut().find(|p| &p.name == name) {
            Some(p) => p.mean = *value,
            None => {
                return Err(OccupantError::UnknownParam {
                    model: kind.name().into(),
                    name: name.clone(),
                    known: pop.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", "),
                })
            }
        }
    }
    Ok(pop)
}

/// Builds the occupant with parameter values `params` and returns its
/// absolute accelerations at the campaign's channels after the seat.
pub fn respond(
    kind: CampaignKind,
    subject: &SubjectSpec,
    effects: &[String],
    params: &BTreeMap<String, f64>,
    fs_hz: f64,
    seat: &[f64],
) -> Result<Vec<Vec<f64>>, OccupantError> {
    if kind != CampaignKind::Bump40 || !effects.iter().all(|e| e == "none") {
        return Err(OccupantError::Unsupported("waiting for biodyn::model".into()));
    }
    let seg = segments_kg(subject);
    let (m1, m2) = (seg["trunk"], seg["head"]);
    let p = |n: &str| params[n];
    let (k1, c1, k2, c2) = (p("k1"), p("c1"), p("k2"), p("c2"));
    // Relative coordinates to the seat: u1 trunk, u2 head.
    let h = 1.0 / fs_hz;
    let f = |a0: f64, x: [f64; 4]| {
        let [u1, v1, u2, v2] = x;
        let f1 = -k1 * u1 - c1 * v1;
        let f2 = -k2 * (u2 - u1) - c2 * (v2 - v1);
        [v1, (f1 - f2) / m1 - a0, v2, f2 / m2 - a0]
    };
    let mut x = [0.0; 4];
    let (mut trunk, mut head) = (Vec::new(), Vec::new());
    for i in 0..seat.len() {
        let a0 = seat[i];
        let d = f(a0, x);
        trunk.push(d[1] + a0);
        head.push(d[3] + a0);
        let a1 = if i + 1 < seat.len() { seat[i + 1] } else { a0 };
        let am = 0.5 * (a0 + a1);
        let add = |x: [f64; 4], k: [f64; 4], s: f64| [x[0] + s * k[0], x[1] + s * k[1], x[2] + s * k[2], x[3] + s * k[3]];
        let k1_ = f(a0, x);
        let k2_ = f(am, add(x, k1_, 0.5 * h));
        let k3_ = f(am, add(x, k2_, 0.5 * h));
        let k4_ = f(a1, add(x, k3_, h));
        for j in 0..4 {
            x[j] += h / 6.0 * (k1_[j] + 2.0 * k2_[j] + 2.0 * k3_[j] + k4_[j]);
        }
    }
    Ok(vec![trunk, head])
}
