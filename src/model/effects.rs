//! The unmodelled effects of `shared/EFFECTS.md`, each an augmentation of a
//! base model built from the model library's elements: it keeps the base
//! parameters and adds its own (named below, with defaults).
//!
//! The base must have `trunk` and `head` sites read on single degrees of
//! freedom joined by a link (the bump study's chain, or any model with
//! those sites), and a link from the seat.

use super::{Coef, DelayedFeedback, DofKind, Model, ModelError, Node, RigidHead, Spring};
use std::fmt;
use std::str::FromStr;

/// Gravity, m/s² (for the static preload of the seat contact).
pub const G: f64 = 9.80665;

/// Reference deflection of the hardening seat spring, m: F = k·d·(1 + α·(d/d_ref)²).
/// 10 mm is the order of the dynamic cushion compression at a speed bump.
pub const SEAT_D_REF_M: f64 = 0.010;

/// Radius of gyration of the head in pitch about its centre of mass, m
/// (fixed: in the linearised head it trades off with the centre of mass
/// height, which the large-angle terms resolve). 0.07 m is the order of an
/// adult head's (a 6.5 kg head with about 0.03 kg·m² about its centre).
pub const HEAD_GYRATION_M: f64 = 0.07;

/// An effect of the catalogue, by canonical name.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Effect {
    /// Nothing missing.
    None,
    /// The trunk is two masses joined by a spine spring and damper.
    TrunkFlexibility,
    /// The seat–pelvis interface hardens with compression.
    SeatNonlinearity,
    /// Neck muscles push back on the head after a delay.
    MuscleReflex,
    /// The head pitches about the neck joint; the sensor sees the rotation.
    HeadRotation,
    /// The seat contact cannot pull: the occupant may lift off.
    SeatSeparation,
}

impl Effect {
    /// Every effect of the catalogue except `none`.
    pub const CANDIDATES: [Effect; 5] = [
        Effect::TrunkFlexibility,
        Effect::SeatNonlinearity,
        Effect::MuscleReflex,
        Effect::HeadRotation,
        Effect::SeatSeparation,
    ];

    /// The canonical name of `shared/EFFECTS.md`.
    pub fn name(self) -> &'static str {
        match self {
            Effect::None => "none",
            Effect::TrunkFlexibility => "trunk-flexibility",
            Effect::SeatNonlinearity => "seat-nonlinearity",
            Effect::MuscleReflex => "muscle-reflex",
            Effect::HeadRotation => "head-rotation",
            Effect::SeatSeparation => "seat-separation",
        }
    }

    /// Names of the parameters the effect adds, in the order they are added.
    pub fn param_names(self) -> &'static [&'static str] {
        match self {
            Effect::None => &[],
            Effect::TrunkFlexibility => &["k_spine", "c_spine", "trunk_split"],
            Effect::SeatNonlinearity => &["seat_alpha"],
            Effect::MuscleReflex => &["reflex_gain", "reflex_velocity_gain", "reflex_delay_s"],
            Effect::HeadRotation => &[
                "k_pitch",
                "c_pitch",
                "lever_arm_m",
                "head_com_forward_m",
                "head_com_up_m",
                "head_sensor_up_m",
            ],
            Effect::SeatSeparation => &["seat_preload_n"],
        }
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An effect name that the catalogue does not have.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown effect `{0}` (known: none, trunk-flexibility, seat-nonlinearity, muscle-reflex, head-rotation, seat-separation)")]
pub struct UnknownEffect(pub String);

impl FromStr for Effect {
    type Err = UnknownEffect;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        std::iter::once(Effect::None)
            .chain(Effect::CANDIDATES)
            .find(|e| e.name() == s)
            .ok_or_else(|| UnknownEffect(s.to_string()))
    }
}

/// Structure of the base model that the augmentations attach to.
struct Anchors {
    trunk: usize,
    head: usize,
    /// The link from the seat to the trunk side.
    seat_link: usize,
    /// The link joining trunk and head.
    neck_link: usize,
}

fn anchors(base: &Model, effect: Effect) -> Result<Anchors, ModelError> {
    let err = |why: String| ModelError::Augment {
        effect: effect.name(),
        model: base.name.clone(),
        why,
    };
    let single = |site: &str| -> Result<usize, ModelError> {
        let s = base.site_index(site).map_err(|e| err(e.to_string()))?;
        match base.sites[s].terms.as_slice() {
            [(d, Coef::Const(w))] if *w == 1.0 => Ok(*d),
            _ => Err(err(format!(
                "site `{site}` is not read on a single degree of freedom"
            ))),
        }
    };
    let trunk = single("trunk")?;
    let head = single("head")?;
    let neck_link = base
        .links
        .iter()
        .position(|l| {
            (l.a == Node::Dof(trunk) && l.b == head) || (l.a == Node::Dof(head) && l.b == trunk)
        })
        .ok_or_else(|| err("no link joins the trunk and head".into()))?;
    let seat_link = base
        .links
        .iter()
        .position(|l| l.a == Node::Seat && l.b == trunk)
        .or_else(|| base.links.iter().position(|l| l.a == Node::Seat))
        .ok_or_else(|| err("no link from the seat".into()))?;
    Ok(Anchors {
        trunk,
        head,
        seat_link,
        neck_link,
    })
}

/// Sum of the translational masses of the base (the weight the seat carries).
fn supported_mass(m: &Model) -> f64 {
    let v = m.values();
    m.dofs
        .iter()
        .filter(|d| d.kind == DofKind::Translation)
        .map(|d| d.inertia.eval(&v))
        .sum()
}

/// The base model with `effect` added; its new parameters (see
/// [`Effect::param_names`]) start at the defaults documented here and are
/// free unless noted.
///
/// - `trunk-flexibility`: the trunk dof becomes the lower torso (share
///   `trunk_split` of the trunk mass, default 0.6, free within [0.45, 0.75]
///   per EFFECTS.md) on the seat link; a new upper-torso dof (the rest)
///   carries the trunk sensor and the neck; spine `k_spine` = 60 kN/m,
///   `c_spine` = 700 N·s/m (a second trunk mode near 8 Hz).
/// - `seat-nonlinearity`: the seat spring becomes hardening foam about its
///   static compression ([`Spring::Hardening`]), `seat_alpha` = 1.0 with
///   d_ref = [`SEAT_D_REF_M`]; the seat link's `k` stays the tangent
///   stiffness at the operating point (so α changes the asymmetry, not the
///   small-amplitude response); the load `seat_load_n` (fixed) is the weight
///   of every translational mass of the base (the bump chain's trunk and
///   head: the whole upper body rests on the seat, as in the independent
///   generator's default `seat_load_share` = 1).
/// - `muscle-reflex`: a delayed force between head and trunk,
///   `reflex_gain` = 5 kN/m, `reflex_velocity_gain` = 150 N·s/m,
///   `reflex_delay_s` = 0.040 s.
/// - `head-rotation`: the head becomes a rigid body pitching on the neck
///   joint ([`RigidHead`], large-angle equations, `head_large_angle` = 1
///   fixed; 0 gives the form linearised about rest): pitch stiffness
///   linearised about rest `k_pitch` = 20 N·m/rad, `c_pitch` = 0.6
///   N·m·s/rad (a mode near 3 Hz), the centre of mass
///   `head_com_forward_m` = 0.05 m forward of and `head_com_up_m` = 0.05 m
///   above the joint (free: they differ between people), gyration
///   [`HEAD_GYRATION_M`] about it (fixed); the head sensor
///   `lever_arm_m` = 0.08 m forward of and `head_sensor_up_m` = 0.10 m
///   above the joint, reading specific force along its pitched axis.
/// - `seat-separation`: the seat link becomes a contact that cannot pull;
///   `seat_preload_n` (fixed) = body weight on the seat.
pub fn augment(base: &Model, effect: Effect) -> Result<Model, ModelError> {
    let mut m = base.clone();
    if effect == Effect::None {
        return Ok(m);
    }
    let a = anchors(base, effect)?;
    m.name = format!("{}+{}", base.name, effect.name());
    match effect {
        Effect::None => {}
        Effect::TrunkFlexibility => add_trunk_flexibility(&mut m, base, &a)?,
        Effect::SeatNonlinearity => {
            let alpha = m.add_param("seat_alpha", 1.0, "1", true);
            let preload = m.add_param("seat_load_n", supported_mass(base) * G, "N", false);
            m.links[a.seat_link].spring = Spring::Hardening {
                alpha,
                d_ref: SEAT_D_REF_M,
                preload,
            };
        }
        Effect::MuscleReflex => {
            let gain = m.add_param("reflex_gain", 5_000.0, "N/m", true);
            let velocity_gain = m.add_param("reflex_velocity_gain", 150.0, "N·s/m", true);
            let delay_s = m.add_param("reflex_delay_s", 0.040, "s", true);
            m.feedbacks.push(DelayedFeedback {
                on: a.head,
                reference: a.trunk,
                gain,
                velocity_gain,
                delay_s,
            });
        }
        Effect::HeadRotation => add_head_rotation(&mut m, base, &a)?,
        Effect::SeatSeparation => {
            let preload = m.add_param("seat_preload_n", supported_mass(base) * G, "N", false);
            m.links[a.seat_link].spring = Spring::Contact { preload };
        }
    }
    Ok(m)
}

/// `trunk-flexibility` on `m` (a copy of `base`): the trunk split in two.
fn add_trunk_flexibility(m: &mut Model, base: &Model, a: &Anchors) -> Result<(), ModelError> {
    let k = m.add_param("k_spine", 60_000.0, "N/m", true);
    let c = m.add_param("c_spine", 700.0, "N·s/m", true);
    let split = m.add_param("trunk_split", 0.6, "1", true);
    let (Coef::Param(total), Coef::Param(frac)) = (m.dofs[a.trunk].inertia, split) else {
        return Err(ModelError::Augment {
            effect: Effect::TrunkFlexibility.name(),
            model: base.name.clone(),
            why: "the trunk mass is not a parameter".into(),
        });
    };
    m.dofs[a.trunk].inertia = Coef::Share {
        of: total,
        fraction: frac,
        complement: false,
    };
    m.dofs[a.trunk].name = "lower_torso".into();
    let upper = m.add_dof(
        "upper_torso",
        DofKind::Translation,
        Coef::Share {
            of: total,
            fraction: frac,
            complement: true,
        },
    );
    m.add_link(Node::Dof(a.trunk), upper, k, c);
    let neck = &mut m.links[a.neck_link];
    if neck.a == Node::Dof(a.trunk) {
        neck.a = Node::Dof(upper);
    } else {
        neck.b = upper;
    }
    for s in &mut m.sites {
        if s.name == "trunk" {
            s.terms = vec![(upper, Coef::Const(1.0))];
        }
    }
    Ok(())
}

/// `head-rotation` on `m` (a copy of `base`): a pitching rigid head.
fn add_head_rotation(m: &mut Model, base: &Model, a: &Anchors) -> Result<(), ModelError> {
    let mass = m.dofs[a.head].inertia;
    let head_mass = mass.eval(&m.values());
    let k = m.add_param("k_pitch", 20.0, "N·m/rad", true);
    let c = m.add_param("c_pitch", 0.6, "N·m·s/rad", true);
    let lever = m.add_param("lever_arm_m", 0.08, "m", true);
    let com_forward = m.add_param("head_com_forward_m", 0.05, "m", true);
    let com_up = m.add_param("head_com_up_m", 0.05, "m", true);
    let sensor_up = m.add_param("head_sensor_up_m", 0.10, "m", true);
    let inertia = m.add_param(
        "head_inertia_cm_kgm2",
        head_mass * HEAD_GYRATION_M * HEAD_GYRATION_M,
        "kg·m²",
        false,
    );
    let large_angle = m.add_param("head_large_angle", 1.0, "1", false);
    let pitch = m.add_dof("head_pitch", DofKind::Rotation, inertia);
    m.add_link(Node::Seat, pitch, k, c);
    let site = base.site_index("head")?;
    m.sites[site].terms.push((pitch, lever));
    m.heads.push(RigidHead {
        joint: a.head,
        pitch,
        site,
        mass,
        com_forward,
        com_up,
        sensor_forward: lever,
        sensor_up,
        large_angle,
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::library::bump_2dof_for_mass;

    #[test]
    fn names_round_trip() {
        for e in std::iter::once(Effect::None).chain(Effect::CANDIDATES) {
            assert_eq!(e.name().parse::<Effect>().unwrap(), e);
            // serde (the work items' `effects`) uses the canonical name too.
            assert_eq!(
                serde_json::to_string(&e).unwrap(),
                format!("\"{}\"", e.name())
            );
        }
        assert!("trunk".parse::<Effect>().is_err());
    }

    #[test]
    fn every_effect_adds_its_parameters() {
        let base = bump_2dof_for_mass(80.0);
        for e in Effect::CANDIDATES {
            let m = augment(&base, e).unwrap();
            for name in e.param_names() {
                assert!(m.param(name).is_some(), "{e}: {name}");
            }
            assert_eq!(m.is_linear(), e == Effect::TrunkFlexibility);
        }
    }

    #[test]
    fn trunk_split_keeps_the_trunk_mass() {
        let base = bump_2dof_for_mass(80.0);
        let m = augment(&base, Effect::TrunkFlexibility).unwrap();
        let v = m.values();
        let total: f64 = m.dofs.iter().map(|d| d.inertia.eval(&v)).sum();
        let base_total: f64 = base
            .dofs
            .iter()
            .map(|d| d.inertia.eval(&base.values()))
            .sum();
        assert!((total - base_total).abs() < 1e-12);
    }

    #[test]
    fn a_model_without_a_head_site_is_refused() {
        let mut m = bump_2dof_for_mass(80.0);
        m.sites.retain(|s: &crate::model::Site| s.name != "head");
        assert!(matches!(
            augment(&m, Effect::MuscleReflex),
            Err(ModelError::Augment { .. })
        ));
    }
}
