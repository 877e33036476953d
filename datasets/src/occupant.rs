//! The occupant of each session: which `biodyn` model, its segment masses,
//! its parameter population, and which model site feeds which channel.
//!
//! - `bump40`: the bump study's 2-DOF chain (`biodyn::model::library::bump_2dof`)
//!   with Winter's segment masses per subject and seed 000's Table 2 as the
//!   population of k1, c1, k2, c2 (see [`population`]).
//! - `road30`: Boileau & Rakheja's 4-DOF chain with its published values for
//!   the 55 kg subject of seed 002.
//! - `sth62`: Wan & Schimmels' 4-DOF model, masses scaled from 55 to 66 kg
//!   (seed 002 scaled segment masses to the subject the same way).
//!
//! Effects (`biodyn::model::effects`) attach to a model's `trunk` and `head`
//! sites. The 4-DOF models have no `trunk` site; the generator adds one on
//! the upper torso (the mass the neck joins), and reads the `upper_torso`
//! channel from it, so that `trunk-flexibility` splits the upper torso and
//! the channel follows the sensor onto its upper part.

use crate::session::{Session, SubjectSpec, DEFAULT_SUBJECT_REL_SD, DEFAULT_TRIAL_REL_SD};
use biodyn::dataset::Subject;
use biodyn::model::anthropometry::winter_segments;
use biodyn::model::effects::{augment, Effect};
use biodyn::model::library::{bump_2dof, by_name};
use biodyn::model::{Model, ModelError};
use biodyn::sim::{nonlinear, simulate, SimError};
use std::collections::BTreeMap;

/// An occupant error: unknown effect or parameter, or a simulation failure.
#[derive(Debug, thiserror::Error)]
pub enum OccupantError {
    /// An effect name outside the catalogue.
    #[error(transparent)]
    UnknownEffect(#[from] biodyn::model::effects::UnknownEffect),
    /// The model refused an effect or a parameter.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// One parameter of the occupant population: the mean is the session's
/// value, the user's (`--effect-param`), or the model's default.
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
    /// Range every drawn value is clamped to.
    pub bounds: (f64, f64),
}

/// Segment masses of a subject for the manifest and the model, kg.
pub fn segments_kg(kind: Session, subject: &SubjectSpec) -> BTreeMap<String, f64> {
    match kind {
        // Winter's table (biodyn::model::anthropometry), as seed 000 did.
        Session::Bump40 => bump_segments(subject),
        // The published models' own masses, scaled to the subject.
        Session::Road30 | Session::Sth62 => {
            let m = base_model(kind, subject);
            let v = m.values();
            m.dofs
                .iter()
                .map(|d| (d.name.clone(), d.inertia.eval(&v)))
                .collect()
        }
    }
}

/// Winter's head and trunk masses rounded to grams, so the manifest states
/// exactly the masses the data were simulated with.
fn bump_segments(subject: &SubjectSpec) -> BTreeMap<String, f64> {
    let mut s = winter_segments(subject.mass_kg);
    s.retain(|k, _| k == "head" || k == "trunk");
    s.values_mut()
        .for_each(|v| *v = (*v * 1000.0).round() / 1000.0);
    s
}

/// The base model of a session for a subject, before effects.
fn base_model(kind: Session, subject: &SubjectSpec) -> Model {
    match kind {
        Session::Bump40 => {
            let s = bump_segments(subject);
            bump_2dof(s["head"], s["trunk"])
        }
        Session::Road30 | Session::Sth62 => {
            let name = if kind == Session::Road30 {
                "boileau-rakheja-4dof"
            } else {
                "wan-schimmels-4dof"
            };
            // The fit's own rule: published masses scaled to the body mass.
            let body = Subject {
                id: String::new(),
                mass_kg: subject.mass_kg,
                height_cm: None,
                age_years: None,
                segments_kg: None,
            };
            let mut m = by_name(name, Some(&body)).expect("a library model");
            if let Some(upper) = m.dof_index("upper_torso") {
                m.add_site("trunk", upper);
            }
            m
        }
    }
}

/// The occupant model of `kind` for `subject` with `effects` added and the
/// parameters of `overrides` (name, value) set.
pub fn model(
    kind: Session,
    subject: &SubjectSpec,
    effects: &[Effect],
    overrides: &[(String, f64)],
) -> Result<Model, OccupantError> {
    let mut m = base_model(kind, subject);
    for e in effects {
        m = augment(&m, *e)?;
    }
    for (name, value) in overrides {
        m.set_param(name, *value)?;
    }
    Ok(m)
}

/// The parameter population of session `kind` with `effects` on, means
/// overridden by `overrides` (name, value). Only the model's free parameters
/// vary; fixed ones (masses, preload, pitch inertia) stay as built.
///
/// Bump study (seed 000, Table 2, read as K1 = 48 ± 4 kN/m, B1 = 1482 ± 36
/// N·s/m, K2 = 23 ± 4 kN/m, B2 = 238 ± 7 N·s/m: the extraction lost the "k"
/// of the stiffness units; the library's `bump_2dof` defaults are these
/// means). The table's SD is split into a between-subject part and a trial
/// part so that the totals match: √(3.5² + (0.03·48)²) ≈ 3.8 kN/m,
/// √(30² + (0.012·1482)²) ≈ 35 N·s/m, √(3.8² + (0.03·23)²) ≈ 3.9 kN/m,
/// √(6² + (0.015·238)²) ≈ 7.0 N·s/m. Everything else: 10 % between subjects,
/// 3 % between trials ([`DEFAULT_SUBJECT_REL_SD`], [`DEFAULT_TRIAL_REL_SD`]).
pub fn population(
    kind: Session,
    subject: &SubjectSpec,
    effects: &[Effect],
    overrides: &[(String, f64)],
) -> Result<Vec<Param>, OccupantError> {
    let m = model(kind, subject, effects, overrides)?;
    let bump_sd: BTreeMap<&str, (f64, f64)> = match kind {
        Session::Bump40 => BTreeMap::from([
            ("k1", (3_500.0 / 48_000.0, 0.03)),
            ("c1", (30.0 / 1_482.0, 0.012)),
            ("k2", (3_800.0 / 23_000.0, 0.03)),
            ("c2", (6.0 / 238.0, 0.015)),
        ]),
        _ => BTreeMap::new(),
    };
    let added: BTreeMap<&str, &str> = effects
        .iter()
        .flat_map(|e| e.param_names().iter().map(move |p| (*p, e.name())))
        .collect();
    Ok(m.params
        .iter()
        .filter(|p| p.free)
        .map(|p| {
            let (s, t) = bump_sd
                .get(p.name.as_str())
                .copied()
                .unwrap_or((DEFAULT_SUBJECT_REL_SD, DEFAULT_TRIAL_REL_SD));
            Param {
                name: p.name.clone(),
                effect: added.get(p.name.as_str()).map(|e| e.to_string()),
                mean: p.value,
                subject_rel_sd: s,
                trial_rel_sd: t,
                // EFFECTS.md: the lower/upper split lies between 45/55 and 75/25.
                bounds: if p.name == "trunk_split" {
                    (0.45, 0.75)
                } else {
                    (0.0, f64::INFINITY)
                },
            }
        })
        .collect())
}

/// Simulates the occupant with parameter values `params` on the seat
/// acceleration `seat` (at `fs_hz`, from rest) and returns the absolute
/// accelerations of the model sites `sites` (the session's channels after
/// the seat, each at the site it is placed on), in order.
pub fn respond(
    sites: &[&str],
    model: &Model,
    params: &BTreeMap<String, f64>,
    fs_hz: f64,
    seat: &[f64],
) -> Result<Vec<Vec<f64>>, OccupantError> {
    let mut m = model.clone();
    for (name, value) in params {
        m.set_param(name, *value)?;
    }
    let accel = if m.is_linear() {
        simulate(&m, fs_hz, seat)?.accel
    } else {
        // The generator's rate (≈ 4 kHz) is already far above every mode of
        // the occupant, so no further oversampling (the library's default of
        // 8 is meant for measured rates).
        let a = nonlinear::simulate(&m, &m.values(), fs_hz, seat, 1)?;
        if let Some(sample) = a
            .iter()
            .filter_map(|ch| ch.iter().position(|v| !v.is_finite()))
            .min()
        {
            return Err(SimError::Diverged {
                model: m.name.clone(),
                sample,
            }
            .into());
        }
        a
    };
    sites
        .iter()
        .map(|ch| {
            let site = if *ch == "upper_torso" { "trunk" } else { ch };
            // Accelerations are listed in the model's site order.
            Ok(accel[m.site_index(site)?].clone())
        })
        .collect()
}
