//! Who sits in the independent physics' seat: segment masses, the parameter
//! population with its subject-to-subject and trial-to-trial scatter, the
//! sensor mountings, and the occupant built from one trial's values.
//!
//! Every value is drawn as `mean·(1 + sd·n)`, `n` a standard normal clamped
//! to ±2.5, then clamped to the parameter's bounds: a subject's value around
//! the population mean, a trial's around the subject's (posture and muscle
//! tone change from ride to ride).

use super::body::{Build, Pitch, Reflex, Spine, G};
use super::effects::Effect;
use super::mount::Mount;
use super::seat::{Foam, Interface, D_REF_M};
use crate::session::clamped_normal;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Winter (2009, *Biomechanics and Motor Control of Human Movement*, Table
/// 4.1) mass fractions: head and neck.
pub const WINTER_HEAD_NECK: f64 = 0.081;
/// Winter's trunk with both arms (0.497 + 2·(0.028 + 0.016 + 0.006)).
pub const WINTER_TRUNK_ARMS: f64 = 0.597;
/// Person-to-person relative SD of the head and trunk mass fractions
/// around Winter's cadaver means (body shape differs; the manifest states
/// each subject's true masses).
pub const SEGMENT_REL_SD: (f64, f64) = (0.05, 0.03);

/// Head centre of mass forward of the neck joint in the seated posture, m
/// (head and neck ahead of the cervico-thoracic joint, as in a slightly
/// forward head posture).
pub const HEAD_COM_FORWARD_M: f64 = 0.05;
/// Head centre of mass above the neck joint, m.
pub const HEAD_COM_UP_M: f64 = 0.10;
/// Head (with neck) radius of gyration in pitch about its centre of mass, m.
pub const HEAD_GYRATION_M: f64 = 0.07;
/// Head sensors (at the temples) above the neck joint, m.
pub const HEAD_SENSOR_UP_M: f64 = 0.15;

/// One parameter of the population.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Name (the key's name for it).
    pub name: &'static str,
    /// Effect that brings it (`None`: the base chain).
    pub effect: Option<Effect>,
    /// Population mean.
    pub mean: f64,
    /// Between-subject relative SD.
    pub subject_rel_sd: f64,
    /// Within-subject (trial-to-trial) relative SD.
    pub trial_rel_sd: f64,
    /// Range every drawn value is clamped to.
    pub bounds: (f64, f64),
}

const POSITIVE: (f64, f64) = (0.0, f64::INFINITY);

/// The population of the base chain and of `effects`. Base: seed 000
/// Table 2 (k1 = 48 ± 4 kN/m, c1 = 1482 ± 36 N·s/m, k2 = 23 ± 4 kN/m,
/// c2 = 238 ± 7 N·s/m), its SD split into a trial part (3 % on
/// stiffness, 2 % on damping) and the subject rest. `k1` is the seat
/// interface's tangent stiffness at the static operating point (what a
/// linear fit of the bump study sees), whatever the foam law.
/// Effects: 10 % between subjects, 3 % between trials.
pub fn specs(effects: &[Effect]) -> Vec<ParamSpec> {
    let base = |name, mean: f64, table_sd: f64, trial| ParamSpec {
        name,
        effect: None,
        mean,
        subject_rel_sd: ((table_sd / mean).powi(2) - f64::powi(trial, 2)).sqrt(),
        trial_rel_sd: trial,
        bounds: POSITIVE,
    };
    let mut out = vec![
        base("k1", 48_000.0, 4_000.0, 0.03),
        base("c1", 1_482.0, 36.0, 0.02),
        base("k2", 23_000.0, 4_000.0, 0.03),
        base("c2", 238.0, 7.0, 0.02),
    ];
    for &e in effects {
        let p = |name, mean, bounds| ParamSpec {
            name,
            effect: Some(e),
            mean,
            subject_rel_sd: 0.10,
            trial_rel_sd: 0.03,
            bounds,
        };
        match e {
            // A second trunk mode near 8 Hz (upper torso and head, about
            // 21 kg, on 50 kN/m), damping ratio about 0.2.
            Effect::TrunkFlexibility => out.extend([
                p("k_spine", 50_000.0, POSITIVE),
                p("c_spine", 400.0, POSITIVE),
                // EFFECTS.md: the split lies between 45/55 and 75/25.
                p("trunk_split", 0.6, (0.45, 0.75)),
            ]),
            // α = 1 at d_ref = 10 mm: with the tangent held at k1 the static
            // compression is about 30 mm (cushion and tissue of a car seat).
            Effect::SeatNonlinearity => out.push(p("seat_alpha", 1.0, POSITIVE)),
            // Neck stretch reflex: a quarter of the passive neck stiffness,
            // 40 ms latency (long-latency neck reflexes, 30–60 ms).
            Effect::MuscleReflex => out.extend([
                p("reflex_gain", 6_000.0, POSITIVE),
                p("reflex_velocity_gain", 150.0, POSITIVE),
                p("reflex_delay_s", 0.040, (0.005, 0.2)),
            ]),
            // A pitch mode near 3 Hz with damping ratio about 0.2 for a
            // 6.5 kg head (inertia about the joint ≈ 0.11 kg·m²).
            Effect::HeadRotation => out.extend([
                p("k_pitch_spring", 46.0, POSITIVE),
                p("c_pitch", 0.9, POSITIVE),
                p("lever_arm_m", 0.08, POSITIVE),
            ]),
            // The contact's preload is the weight it carries: with the
            // whole trunk and head on it the 0.7 g bump never unloads it;
            // here the ischial contact carries half (about 260 N), the rest
            // resting on the thighs, feet and backrest.
            Effect::SeatSeparation => out.push(p("seat_load_share", 0.5, (0.05, 1.0))),
        }
    }
    out
}

/// An `--effect-param` naming no parameter of the population.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown parameter `{name}` for these effects (known: {known})")]
pub struct UnknownParam {
    /// The name given.
    pub name: String,
    /// The names there are.
    pub known: String,
}

/// Sets population means by name.
pub fn set_means(specs: &mut [ParamSpec], means: &[(String, f64)]) -> Result<(), UnknownParam> {
    for (name, value) in means {
        let Some(s) = specs.iter_mut().find(|s| s.name == name) else {
            return Err(UnknownParam {
                name: name.clone(),
                known: specs.iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
            });
        };
        s.mean = *value;
    }
    Ok(())
}

fn scatter(rng: &mut ChaCha8Rng, centre: f64, rel_sd: f64, bounds: (f64, f64)) -> f64 {
    (centre * (1.0 + rel_sd * clamped_normal(rng))).clamp(bounds.0, bounds.1)
}

/// A subject's values around the population means.
pub fn draw_subject(specs: &[ParamSpec], rng: &mut ChaCha8Rng) -> BTreeMap<String, f64> {
    specs
        .iter()
        .map(|s| {
            let v = scatter(rng, s.mean, s.subject_rel_sd, s.bounds);
            (s.name.to_string(), v)
        })
        .collect()
}

/// A trial's values around its subject's.
pub fn draw_trial(
    specs: &[ParamSpec],
    subject: &BTreeMap<String, f64>,
    rng: &mut ChaCha8Rng,
) -> BTreeMap<String, f64> {
    specs
        .iter()
        .map(|s| {
            let v = scatter(rng, subject[s.name], s.trial_rel_sd, s.bounds);
            (s.name.to_string(), v)
        })
        .collect()
}

/// Head and trunk masses of a subject of `mass_kg`, rounded to grams.
pub fn draw_segments(mass_kg: f64, rng: &mut ChaCha8Rng) -> (f64, f64) {
    let g = |v: f64| (v * 1000.0).round() / 1000.0;
    let head = scatter(rng, WINTER_HEAD_NECK * mass_kg, SEGMENT_REL_SD.0, POSITIVE);
    let trunk = scatter(rng, WINTER_TRUNK_ARMS * mass_kg, SEGMENT_REL_SD.1, POSITIVE);
    (g(head), g(trunk))
}

/// A subject's four mountings (seat pad, trunk, head left, head right),
/// fixed for the session. Seat: the SAE pad's rubber disc pressed by the
/// buttocks, 120 Hz ± 10 %, ζ 0.15; body sensors strapped on the chest and
/// the temples: 60 and 70 Hz ± 15 %, ζ 0.3 ± 15 %. Calibration 0.5 %;
/// misalignment 1° (pad) and 3° (body) SD.
pub fn draw_mounts(rng: &mut ChaCha8Rng) -> [Mount; 4] {
    let deg = std::f64::consts::PI / 180.0;
    let specs = [
        (120.0, 0.10, 0.15, 1.0 * deg),
        (60.0, 0.15, 0.30, 3.0 * deg),
        (70.0, 0.15, 0.30, 3.0 * deg),
        (70.0, 0.15, 0.30, 3.0 * deg),
    ];
    specs.map(|(f, f_sd, zeta, tilt_sd)| Mount {
        freq_hz: scatter(rng, f, f_sd, POSITIVE),
        zeta: scatter(rng, zeta, 0.15, POSITIVE),
        gain: 1.0 + 0.005 * clamped_normal(rng),
        tilt_rad: tilt_sd * clamped_normal(rng),
    })
}

/// The occupant of one trial: masses, `effects` and the values `v` (of
/// [`specs`]); the foam is set so that its tangent under the weight it
/// carries is `k1`; the seat carries the whole trunk and head unless
/// `seat_load_share` says otherwise.
pub fn build(m_trunk: f64, m_head: f64, effects: &[Effect], v: &BTreeMap<String, f64>) -> Build {
    let on = |e| effects.contains(&e);
    let share = v.get("seat_load_share").copied().unwrap_or(1.0);
    let load = share * (m_trunk + m_head) * G;
    let foam = if on(Effect::SeatNonlinearity) {
        Foam::with_tangent_under(v["k1"], v["seat_alpha"], D_REF_M, load)
    } else {
        Foam {
            k: v["k1"],
            alpha: 0.0,
            d_ref: D_REF_M,
        }
    };
    Build {
        m_trunk,
        m_head,
        seat: Interface {
            foam,
            damping: v["c1"],
            unilateral: on(Effect::SeatSeparation),
        },
        seat_load_share: share,
        k_neck: v["k2"],
        c_neck: v["c2"],
        spine: on(Effect::TrunkFlexibility).then(|| Spine {
            k: v["k_spine"],
            c: v["c_spine"],
            split: v["trunk_split"],
        }),
        reflex: on(Effect::MuscleReflex).then(|| Reflex {
            gain: v["reflex_gain"],
            velocity_gain: v["reflex_velocity_gain"],
            delay_s: v["reflex_delay_s"],
        }),
        pitch: on(Effect::HeadRotation).then(|| Pitch {
            k_spring: v["k_pitch_spring"],
            c: v["c_pitch"],
            com_forward_m: HEAD_COM_FORWARD_M,
            com_up_m: HEAD_COM_UP_M,
            gyration_m: HEAD_GYRATION_M,
            sensor_forward_m: v["lever_arm_m"],
            sensor_up_m: HEAD_SENSOR_UP_M,
        }),
    }
}
