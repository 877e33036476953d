//! The occupant models of the source documents, with their published
//! parameters.
//!
//! Values come from the seed documents; where a table lost digits in
//! extraction the value used is stated beside it with the reason.

use super::{DofKind, Model, ModelError, Node};
use crate::dataset::Subject;
use serde::Serialize;

/// Names accepted by [`by_name`].
pub const NAMES: [&str; 7] = [
    "bump-2dof",
    "coermann-1dof",
    "wei-griffin-2dof",
    "suggs-3dof",
    "wan-schimmels-4dof",
    "boileau-rakheja-4dof",
    "qassem-11dof",
];

/// A name of [`NAMES`], checked when parsed: a model of the library.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ModelName(&'static str);

impl ModelName {
    /// The name.
    pub fn as_str(&self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for ModelName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::str::FromStr for ModelName {
    type Err = ModelError;

    /// One of [`NAMES`], else [`ModelError::UnknownModel`].
    fn from_str(s: &str) -> Result<Self, ModelError> {
        NAMES
            .iter()
            .find(|n| **n == s)
            .map(|n| ModelName(n))
            .ok_or_else(|| ModelError::UnknownModel(s.to_string()))
    }
}

/// Body mass of the subject the published masses of model `name` belong
/// to, kg: 55 kg for the three models of seed 002 (its Tables A.1–A.3 are
/// scaled to its 55 kg subject); `None` for the bump study's model (built
/// from Winter's table for any body mass) and for the seed-003 models,
/// whose sources give no reference subject.
pub fn reference_mass_kg(name: &str) -> Option<f64> {
    match name {
        "wan-schimmels-4dof" | "boileau-rakheja-4dof" | "qassem-11dof" => Some(55.0),
        _ => None,
    }
}

/// Where the value of one of a model's masses came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MassSource {
    /// The source's own value (no reference subject to scale from, or no
    /// subject given).
    Published,
    /// The published value scaled by body mass / the source's reference mass.
    Scaled {
        /// The source subject's body mass, kg.
        reference_kg: f64,
        /// This subject's body mass, kg.
        body_kg: f64,
        /// What the scaling alone would give, kg.
        scaled_kg: f64,
    },
    /// Winter's anthropometric table: this share of body mass.
    Winter {
        /// Share of body mass.
        fraction: f64,
    },
    /// The manifest's `segments_kg` entry of this name.
    Segment {
        /// The entry's name (after `--sites`).
        name: String,
        /// What the model's own rule (scaling, Winter's table) would give, kg.
        rule_kg: f64,
    },
}

/// One mass of a model as built for a subject.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MassUse {
    /// The degree of freedom it belongs to.
    pub mass: String,
    /// Its value, kg.
    pub kg: f64,
    /// Where the value came from.
    pub source: MassSource,
}

/// The share of a subject's body mass the masses of model `name` carry
/// (a seated model has no legs): the published masses over the reference
/// subject's body mass, Winter's head, trunk and arms for `bump-2dof`;
/// `None` for the models without a reference subject.
pub fn carried_share(name: &str) -> Option<f64> {
    if name == "bump-2dof" {
        let w = super::anthropometry::winter_segments(1.0);
        return Some(w["head"] + w["trunk"]);
    }
    let reference = reference_mass_kg(name)?;
    let published = by_name(name, None).ok()?;
    Some(masses_of(&published).iter().map(|(_, kg)| kg).sum::<f64>() / reference)
}

/// Every mass of `model` held in a parameter of its own: (dof name, kg).
pub fn masses_of(model: &Model) -> Vec<(String, f64)> {
    model
        .dofs
        .iter()
        .filter_map(|d| match d.inertia {
            super::Coef::Param(p) => Some((d.name.clone(), model.params[p].value)),
            _ => None,
        })
        .collect()
}

/// The model called `name`, with its masses for `subject` when given —
/// the one rule the fit and the generator share:
/// - `bump-2dof`: the subject's segment masses, Winter's table for those
///   the manifest does not give;
/// - models with a [`reference_mass_kg`]: every mass scaled by body mass /
///   reference mass, then the manifest's `segments_kg` for each degree of
///   freedom it names (by the dof's name, e.g. `head`, `upper_torso`);
/// - the others keep their published masses.
///
/// Without a subject every model has its published masses.
pub fn by_name(name: &str, subject: Option<&Subject>) -> Result<Model, ModelError> {
    by_name_with_masses(name, subject).map(|(m, _)| m)
}

/// [`by_name`], with where each of the model's masses came from.
pub fn by_name_with_masses(
    name: &str,
    subject: Option<&Subject>,
) -> Result<(Model, Vec<MassUse>), ModelError> {
    let given = subject
        .and_then(|s| s.segments_kg.clone())
        .unwrap_or_default();
    let mut model = match name {
        "bump-2dof" => {
            let Some(s) = subject else {
                let m = bump_2dof_for_mass(80.2);
                let uses = published_uses(&m);
                return Ok((m, uses));
            };
            let winter = super::anthropometry::winter_segments(s.mass_kg);
            let seg = super::anthropometry::segments_for(s);
            let m = bump_2dof(seg["head"], seg["trunk"]);
            let uses = masses_of(&m)
                .into_iter()
                .map(|(dof, kg)| {
                    let source = match given.get(&dof) {
                        Some(_) => MassSource::Segment {
                            name: dof.clone(),
                            rule_kg: winter[&dof],
                        },
                        None => MassSource::Winter {
                            fraction: winter[&dof] / s.mass_kg,
                        },
                    };
                    MassUse {
                        mass: dof,
                        kg,
                        source,
                    }
                })
                .collect();
            return Ok((m, uses));
        }
        "coermann-1dof" => coermann_1dof(),
        "wei-griffin-2dof" => wei_griffin_2dof(),
        "suggs-3dof" => suggs_3dof(),
        "wan-schimmels-4dof" => wan_schimmels_4dof(),
        "boileau-rakheja-4dof" => boileau_rakheja_4dof(),
        "qassem-11dof" => qassem_11dof(),
        other => return Err(ModelError::UnknownModel(other.to_string())),
    };
    let (Some(s), Some(reference)) = (subject, reference_mass_kg(name)) else {
        let uses = published_uses(&model);
        return Ok((model, uses));
    };
    let scale = s.mass_kg / reference;
    let mut uses = Vec::new();
    // The library's published models hold each mass in its own parameter.
    for d in 0..model.dofs.len() {
        if let super::Coef::Param(p) = model.dofs[d].inertia {
            let dof = model.dofs[d].name.clone();
            let scaled_kg = model.params[p].value * scale;
            let (kg, source) = match given.get(&dof) {
                Some(&kg) => (
                    kg,
                    MassSource::Segment {
                        name: dof.clone(),
                        rule_kg: scaled_kg,
                    },
                ),
                None => (
                    scaled_kg,
                    MassSource::Scaled {
                        reference_kg: reference,
                        body_kg: s.mass_kg,
                        scaled_kg,
                    },
                ),
            };
            model.params[p].value = kg;
            uses.push(MassUse {
                mass: dof,
                kg,
                source,
            });
        }
    }
    Ok((model, uses))
}

/// Every mass of `model` as published.
fn published_uses(model: &Model) -> Vec<MassUse> {
    masses_of(model)
        .into_iter()
        .map(|(mass, kg)| MassUse {
            mass,
            kg,
            source: MassSource::Published,
        })
        .collect()
}

/// A chain of masses on the seat: `masses[i]` is joined to `masses[i-1]`
/// (the first to the seat) by `links[i] = (k, c)`. Returns the model and
/// the dof indices. Parameter names: `m_<dof>`, `k<i+1>`, `c<i+1>`.
fn chain(
    model: &mut Model,
    masses: &[(&str, f64)],
    links: &[(f64, f64)],
    free: bool,
) -> Vec<usize> {
    let mut dofs = Vec::new();
    for (i, (&(name, m), &(k, c))) in masses.iter().zip(links).enumerate() {
        let mc = model.add_param(&format!("m_{name}"), m, "kg", false);
        let d = model.add_dof(name, DofKind::Translation, mc);
        let kc = model.add_param(&format!("k{}", i + 1), k, "N/m", free);
        let cc = model.add_param(&format!("c{}", i + 1), c, "N·s/m", free);
        let a = if i == 0 {
            Node::Seat
        } else {
            Node::Dof(dofs[i - 1])
        };
        model.add_link(a, d, kc, cc);
        dofs.push(d);
    }
    dofs
}

/// The bump study's 2-DOF head–trunk model (seed 000, Fig. 4): seat →
/// trunk (k1, c1) → head (k2, c2), segment masses fixed, k and c free.
///
/// Seed 000 Table 2 lost digits in extraction ("Stiffness K1 [N/m] 48",
/// "Damping B1 [N/ms] 1482"). Read as K1 = 48 kN/m, B1 = 1482 N·s/m
/// (seat–trunk), K2 = 23 kN/m, B2 = 238 N·s/m (trunk–head): with Winter's
/// masses of the 80 kg mean subject these give a trunk mode near 5 Hz with
/// ζ ≈ 0.5 and a neck mode near 10 Hz with ζ ≈ 0.3, in the range of the
/// studies it cites, whereas 48 N/m would put the trunk mode at 0.2 Hz.
pub fn bump_2dof(head_kg: f64, trunk_kg: f64) -> Model {
    let mut m = Model::new(
        "bump-2dof",
        "Seat-comfort 2-DOF head–trunk model optimised on speed-bump measurements (seed 000, Fig. 4, Table 2)",
    );
    let d = chain(
        &mut m,
        &[("trunk", trunk_kg), ("head", head_kg)],
        &[(48_000.0, 1482.0), (23_000.0, 238.0)],
        true,
    );
    m.add_site("trunk", d[0]);
    m.add_site("head", d[1]);
    m
}

/// [`bump_2dof`] with Winter's segment masses for a body of `mass_kg`.
pub fn bump_2dof_for_mass(mass_kg: f64) -> Model {
    let seg = super::anthropometry::winter_segments(mass_kg);
    bump_2dof(seg["head"], seg["trunk"])
}

/// Coermann's 1-DOF model (1962; seed 003 Table 1): one 56.8 kg mass on the
/// seat. c1 = 3840 N·s/m as printed. k1 was lost in extraction: 56 100 N/m
/// is used, which puts the undamped natural frequency at 5.0 Hz, the
/// whole-body resonance Coermann reported.
pub fn coermann_1dof() -> Model {
    let mut m = Model::new(
        "coermann-1dof",
        "Coermann (1962), 1-DOF, as tabulated in seed 003 Table 1 (k1 reconstructed for a 5.0 Hz resonance)",
    );
    let d = chain(&mut m, &[("body", 56.8)], &[(56_100.0, 3840.0)], true);
    m.add_site("head", d[0]);
    m.add_site("trunk", d[0]);
    m
}

/// Wei & Griffin's 2-DOF model (1998; seed 003 Table 2, Eq. 4): two masses
/// on the seat in parallel. m1 = 43.4 kg and c1 = 1485 N·s/m as printed;
/// m2 = 7.8 kg from the printed total of 51.2 kg. k1, k2 and c2 were lost in
/// extraction: k1 = 42 800 N/m and k2 = 19 700 N/m put the two modes at
/// 5.0 and 8.0 Hz (the apparent-mass peaks of that study), c2 = 200 N·s/m
/// gives ζ ≈ 0.25.
pub fn wei_griffin_2dof() -> Model {
    let mut m = Model::new(
        "wei-griffin-2dof",
        "Wei & Griffin (1998), 2-DOF, seed 003 Table 2 (k1, k2, c2 reconstructed)",
    );
    let m1 = m.add_param("m_body", 43.4, "kg", false);
    let m2 = m.add_param("m_upper", 7.8, "kg", false);
    let k1 = m.add_param("k1", 42_800.0, "N/m", true);
    let c1 = m.add_param("c1", 1485.0, "N·s/m", true);
    let k2 = m.add_param("k2", 19_700.0, "N/m", true);
    let c2 = m.add_param("c2", 200.0, "N·s/m", true);
    let d1 = m.add_dof("body", DofKind::Translation, m1);
    let d2 = m.add_dof("upper", DofKind::Translation, m2);
    m.add_link(Node::Seat, d1, k1, c1);
    m.add_link(Node::Seat, d2, k2, c2);
    m.add_site("trunk", d1);
    m.add_site("head", d2);
    m
}

/// Suggs' 3-DOF model (1969; seed 003 Table 3, Eq. 6): m1 on the seat, m2
/// and m3 on m1. m1 = 15.3 kg, c1 = 2806 N·s/m, m2 = 36.0 kg, c2 = 10⁴ N·s/m,
/// k2 = 10⁶ N/m, m3 = 5.5 kg, c3 = 318 N·s/m as printed. k1 and k3 were lost:
/// k1 = 50 600 N/m puts the whole-body mode (m1 + m2 on k1, m2 nearly rigid)
/// at 5.0 Hz, k3 = 21 700 N/m the head mode at 10 Hz.
pub fn suggs_3dof() -> Model {
    let mut m = Model::new(
        "suggs-3dof",
        "Suggs et al. (1969), 3-DOF, seed 003 Table 3 (k1, k3 reconstructed)",
    );
    let d = chain(&mut m, &[("pelvis", 15.3)], &[(50_600.0, 2806.0)], true);
    let m2 = m.add_param("m_torso", 36.0, "kg", false);
    let m3 = m.add_param("m_head", 5.5, "kg", false);
    let k2 = m.add_param("k2", 1.0e6, "N/m", true);
    let c2 = m.add_param("c2", 1.0e4, "N·s/m", true);
    let k3 = m.add_param("k3", 21_700.0, "N/m", true);
    let c3 = m.add_param("c3", 318.0, "N·s/m", true);
    let torso = m.add_dof("torso", DofKind::Translation, m2);
    let head = m.add_dof("head", DofKind::Translation, m3);
    m.add_link(Node::Dof(d[0]), torso, k2, c2);
    m.add_link(Node::Dof(d[0]), head, k3, c3);
    m.add_site("pelvis", d[0]);
    m.add_site("trunk", torso);
    m.add_site("head", head);
    m
}

/// Wan & Schimmels' 4-DOF model (1995) with the masses scaled to the 55 kg
/// subject of seed 002 (Model 1, Eq. A.1–A.4, Table A.1): pelvis/lower torso
/// on the seat, viscera and upper torso coupled to it, head on the upper
/// torso. (Seed 003 Table 4 gives the unscaled masses 36, 5.5, 15 and
/// 4.17 kg.)
pub fn wan_schimmels_4dof() -> Model {
    let mut m = Model::new(
        "wan-schimmels-4dof",
        "Wan & Schimmels (1995), 4-DOF, seed 002 Model 1, Table A.1",
    );
    let d = chain(
        &mut m,
        &[
            ("lower_torso", 32.635),
            ("viscera", 4.985),
            ("upper_torso", 13.598),
            ("head", 3.780),
        ],
        &[
            (49_340.0, 2475.0),
            (20_000.0, 330.0),
            (10_000.0, 200.0),
            (134_400.0, 250.0),
        ],
        true,
    );
    // Table A.1 numbers the links k1, k2, k3, k31, k4; the chain helper
    // named the upper-torso–head link `k4`, matching the table.
    let k31 = m.add_param("k31", 192_000.0, "N/m", true);
    let c31 = m.add_param("c31", 909.1, "N·s/m", true);
    m.add_link(Node::Dof(d[0]), d[2], k31, c31);
    for (site, dof) in [
        ("lower_torso", 0),
        ("viscera", 1),
        ("upper_torso", 2),
        ("head", 3),
    ] {
        m.add_site(site, d[dof]);
    }
    m
}

/// Boileau & Rakheja's 4-DOF chain (1998) scaled to the 55 kg subject of
/// seed 002 (Model 2, Eq. A.5–A.8, Table A.2): thighs–pelvis, lower torso,
/// upper torso, head.
pub fn boileau_rakheja_4dof() -> Model {
    let mut m = Model::new(
        "boileau-rakheja-4dof",
        "Boileau & Rakheja (1998), 4-DOF, seed 002 Model 2, Table A.2",
    );
    let d = chain(
        &mut m,
        &[
            ("pelvis", 12.733),
            ("lower_torso", 8.588),
            ("upper_torso", 28.386),
            ("head", 5.290),
        ],
        &[
            (90_000.0, 2064.0),
            (162_800.0, 4548.0),
            (183_000.0, 4750.0),
            (310_000.0, 400.0),
        ],
        true,
    );
    for (site, dof) in [
        ("pelvis", 0),
        ("lower_torso", 1),
        ("upper_torso", 2),
        ("head", 3),
    ] {
        m.add_site(site, d[dof]);
    }
    m
}

/// Qassem et al.'s 11-DOF model (1994) scaled to the 55 kg subject of
/// seed 002 (Model 3, Eq. A.9–A.18, Table A.3). Sites: `pelvis` = z1,
/// `head` = z11 (as the seed's assignment names them); the seed does not
/// say which masses carry its upper- and lower-torso sensors: `upper_torso`
/// is read on z6 (the 19.6 kg torso mass) and `lower_torso` on z3.
pub fn qassem_11dof() -> Model {
    let mut m = Model::new(
        "qassem-11dof",
        "Qassem et al. (1994), 11-DOF, seed 002 Model 3, Table A.3",
    );
    let masses = [
        16.332, 3.542, 1.200, 0.272, 0.816, 19.611, 2.882, 3.280, 3.177, 0.650, 3.265,
    ];
    let dofs: Vec<usize> = masses
        .iter()
        .enumerate()
        .map(|(i, &mass)| {
            let p = m.add_param(&format!("m{}", i + 1), mass, "kg", false);
            m.add_dof(&format!("z{}", i + 1), DofKind::Translation, p)
        })
        .collect();
    // (name, from z (0 = seat), to z, k, c) straight from Eq. A.9–A.18.
    let links: [(&str, usize, usize, f64, f64); 12] = [
        ("1", 0, 1, 25_016.0, 370.8),
        ("2", 1, 2, 877.0, 292.3),
        ("3", 1, 3, 52_621.0, 3581.6),
        ("4", 2, 4, 877.0, 292.3),
        ("5", 4, 5, 877.0, 292.3),
        ("6", 5, 6, 52_621.0, 3581.6),
        ("67", 6, 7, 877.0, 292.3),
        ("7", 3, 7, 52_621.0, 3581.6),
        ("8", 6, 8, 67_542.0, 3581.6),
        ("9", 8, 9, 67_542.0, 3581.6),
        ("10", 7, 10, 52_621.0, 3581.6),
        ("11", 10, 11, 52_621.0, 3581.6),
    ];
    for (name, from, to, k, c) in links {
        let kc = m.add_param(&format!("k{name}"), k, "N/m", true);
        let cc = m.add_param(&format!("c{name}"), c, "N·s/m", true);
        let a = if from == 0 {
            Node::Seat
        } else {
            Node::Dof(dofs[from - 1])
        };
        m.add_link(a, dofs[to - 1], kc, cc);
    }
    for (site, z) in [
        ("pelvis", 1),
        ("lower_torso", 3),
        ("upper_torso", 6),
        ("head", 11),
    ] {
        m.add_site(site, dofs[z - 1]);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject(mass_kg: f64, segments: &[(&str, f64)]) -> Subject {
        Subject {
            id: "S".into(),
            mass_kg,
            height_cm: None,
            age_years: None,
            segments_kg: (!segments.is_empty())
                .then(|| segments.iter().map(|(k, v)| (k.to_string(), *v)).collect()),
        }
    }

    fn mass(m: &Model, dof: &str) -> f64 {
        m.dofs[m.dof_index(dof).unwrap()].inertia.eval(&m.values())
    }

    #[test]
    fn published_masses_scale_to_the_subject_and_manifest_segments_win() {
        // Seed 002 Table A.2 is for 55 kg: a 66 kg subject has 1.2 times each mass.
        let m = by_name("boileau-rakheja-4dof", Some(&subject(66.0, &[]))).unwrap();
        assert!((mass(&m, "pelvis") - 1.2 * 12.733).abs() < 1e-12);
        assert!((mass(&m, "head") - 1.2 * 5.290).abs() < 1e-12);
        let m = by_name("wan-schimmels-4dof", Some(&subject(66.0, &[("head", 4.0)]))).unwrap();
        assert_eq!(mass(&m, "head"), 4.0);
        assert!((mass(&m, "viscera") - 1.2 * 4.985).abs() < 1e-12);
        let q = by_name("qassem-11dof", Some(&subject(110.0, &[]))).unwrap();
        assert!((mass(&q, "z6") - 2.0 * 19.611).abs() < 1e-12);
        // Without a subject, and for models without a reference subject: as published.
        let m = by_name("boileau-rakheja-4dof", None).unwrap();
        assert_eq!(mass(&m, "upper_torso"), 28.386);
        let c = by_name("coermann-1dof", Some(&subject(90.0, &[]))).unwrap();
        assert_eq!(mass(&c, "body"), 56.8);
    }
}
