//! One session under the independent physics, end to end, into the same
//! [`Generated`] (dataset and `wbv-key/1` key) as the model-based generator.
//!
//! The excitation is the session's (`bump40`: the speed bump; `road30`: the
//! ISO 8608 road rides), drawn from the same random streams as the
//! model-based generator, so the same seed drives the same roads. The
//! occupant panel is always seed 000's (its Table 1, channels seat, trunk,
//! head): the body physics here is the bump study's chain and its effects.
//!
//! Per subject stream, after nothing else: segment masses, parameters,
//! mountings. Per trial stream, after the session's drive: the bump's
//! height scale, the trial's parameters, then the noise of each sensor.

use super::body::Occupant;
use super::effects::{self, Effect, UnknownEffect};
use super::integrate::{self, Grid, IntegrateError};
use super::mount::Mount;
use super::population::{self, ParamSpec, UnknownParam};
use super::seat::D_REF_M;
use super::systems::{Coupled, SENSORS};
use crate::generate::{stream, trial_file, Generated, Key, Options, Parts};
use crate::sensor::Sensor;
use crate::session::SubjectSpec;
use crate::session::{clamped_normal, Session};
use crate::vehicle::{Drive, HalfCar};
use biodyn::dataset::{Dataset, Excitation, Manifest, Subject, FORMAT};
use biodyn::key::{EffectKey, SubjectKey, TrialKey, KEY_FORMAT};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

/// Integration substeps per simulated sample (about 8 kHz for both
/// sessions): see `datasets/README.md` for the accuracy measured.
pub const SUBSTEPS: usize = 2;

/// Trial-to-trial scatter of the bump's effective height (the wheels meet
/// it a little off the last line each time), relative SD.
pub const BUMP_HEIGHT_REL_SD: f64 = 0.02;

/// The channels written.
pub const CHANNELS: [&str; 3] = ["seat", "trunk", "head"];

/// A generation error under the independent physics.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    /// An effect outside the catalogue.
    #[error(transparent)]
    UnknownEffect(#[from] UnknownEffect),
    /// A parameter outside the population.
    #[error(transparent)]
    UnknownParam(#[from] UnknownParam),
    /// A session whose excitation this physics does not drive.
    #[error("session `{0}` has no independent physics (available: bump40, road30)")]
    Session(&'static str),
    /// A trial's integration failed.
    #[error("subject {subject}, trial {trial}: {source}")]
    Integrate {
        /// Subject id.
        subject: String,
        /// Trial number.
        trial: u32,
        /// The cause.
        source: IntegrateError,
    },
}

/// The zeroed readings of the four sensors ([`SENSORS`]) at every sample of
/// `1 / fs_hz`, `n` samples from rest, integrated at `substeps` per sample.
pub fn simulate(
    occupant: &Occupant,
    mounts: [Mount; 4],
    drive: &Drive,
    fs_hz: f64,
    n: usize,
    substeps: usize,
) -> Result<[Vec<f64>; 4], IntegrateError> {
    let sys = Coupled {
        drive,
        occupant,
        mounts,
    };
    let mut out: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    let h = 1.0 / (fs_hz * substeps as f64);
    let grid = Grid {
        t0_s: 0.0,
        step_s: h,
        steps_per_sample: substeps,
        samples: n,
    };
    integrate::run(&sys, &sys.equilibrium(), grid, |_, _, x, dx| {
        for (o, r) in out.iter_mut().zip(sys.readings(x, dx)) {
            o.push(r);
        }
    })?;
    Ok(out)
}

/// Generates session `kind` with `opts` under the independent physics.
pub fn generate(kind: Session, opts: &Options) -> Result<Generated, PhysicsError> {
    if !matches!(kind, Session::Bump40 | Session::Road30) {
        return Err(PhysicsError::Session(kind.name()));
    }
    let effects = effects::parse(&opts.effects)?;
    let mut specs = population::specs(&effects);
    population::set_means(&mut specs, &opts.params)?;
    let rig = Rig {
        kind,
        opts,
        effects,
        specs,
        car: HalfCar::compact_car(),
        sensor: Sensor::adxl325(),
        fs_sim: kind.fs_hz() * kind.factor() as f64,
    };
    let mut panel = Session::Bump40.subjects();
    panel.truncate(opts.subjects.unwrap_or(usize::MAX).max(1));
    let mut parts = Parts::default();
    for (si, spec) in panel.iter().enumerate() {
        rig.subject(si, spec, &mut parts)?;
    }
    Ok(rig.finish(parts))
}

/// What every subject's and trial's generation shares.
struct Rig<'a> {
    kind: Session,
    opts: &'a Options,
    effects: Vec<Effect>,
    specs: Vec<ParamSpec>,
    car: HalfCar,
    sensor: Sensor,
    /// Simulation rate, Hz.
    fs_sim: f64,
}

/// One subject's draws from its own stream.
struct Drawn {
    m_head: f64,
    m_trunk: f64,
    values: BTreeMap<String, f64>,
    mounts: [Mount; 4],
}

impl Rig<'_> {
    /// Subject `si` (`spec`): its draws, its trials, its manifest entry and key.
    fn subject(
        &self,
        si: usize,
        spec: &SubjectSpec,
        parts: &mut Parts,
    ) -> Result<(), PhysicsError> {
        let mut srng = stream(self.opts.seed, si as u64, 0);
        let (m_head, m_trunk) = population::draw_segments(spec.mass_kg, &mut srng);
        let values = population::draw_subject(&self.specs, &mut srng);
        let mounts = population::draw_mounts(&mut srng);
        let drawn = Drawn {
            m_head,
            m_trunk,
            values,
            mounts,
        };
        for trial in 1..=self.kind.trials_per_subject() {
            self.trial(si, spec, &drawn, trial, parts)?;
        }
        let segments =
            BTreeMap::from([("head".to_string(), m_head), ("trunk".to_string(), m_trunk)]);
        parts.subjects.push(Subject {
            id: spec.id.clone(),
            mass_kg: spec.mass_kg,
            height_cm: spec.height_cm,
            age_years: spec.age_years,
            segments_kg: Some(segments.clone()),
        });
        let build = population::build(m_trunk, m_head, &self.effects, &drawn.values);
        let mut params = truth(&drawn.values, &Occupant::new(build), &self.effects);
        for (s, m) in SENSORS.iter().zip(&mounts) {
            params.insert(format!("mount_{s}_hz"), m.freq_hz);
            params.insert(format!("mount_{s}_zeta"), m.zeta);
            params.insert(format!("gain_{s}"), m.gain);
            params.insert(format!("tilt_{s}_rad"), m.tilt_rad);
        }
        parts.subject_keys.push(SubjectKey {
            id: spec.id.clone(),
            segments_kg: segments,
            params,
        });
        Ok(())
    }

    /// Trial `trial` of subject `si`: driven, simulated, recorded.
    fn trial(
        &self,
        si: usize,
        spec: &SubjectSpec,
        drawn: &Drawn,
        trial: u32,
        parts: &mut Parts,
    ) -> Result<(), PhysicsError> {
        let (kind, factor, fs_sim) = (self.kind, self.kind.factor(), self.fs_sim);
        let mut rng = stream(self.opts.seed, si as u64, u64::from(trial));
        let mut drive = kind.trial_drive(trial, &mut rng);
        let mut excitation = drive.key.clone();
        if kind == Session::Bump40 {
            let scale = 1.0 + BUMP_HEIGHT_REL_SD * clamped_normal(&mut rng);
            drive.profile.h_m.iter_mut().for_each(|h| *h *= scale);
            excitation["bump_height_scale"] = json!(scale);
        }
        let values = population::draw_trial(&self.specs, &drawn.values, &mut rng);
        let build = population::build(drawn.m_trunk, drawn.m_head, &self.effects, &values);
        let occupant = Occupant::new(build);
        let ride = Drive::new(
            &self.car,
            &drive.profile,
            drive.speed_m_s,
            drive.front_start_m,
        );
        let n_sim = drive.preroll + drive.samples * factor;
        let readings = simulate(&occupant, drawn.mounts, &ride, fs_sim, n_sim, SUBSTEPS).map_err(
            |source| PhysicsError::Integrate {
                subject: spec.id.clone(),
                trial,
                source,
            },
        )?;
        let mut recorded = Vec::new();
        let mut biases = Vec::new();
        for r in &readings {
            let rng = (!self.opts.noise_free).then_some(&mut rng);
            let (mut rec, b) = self.sensor.record(&r[drive.preroll..], fs_sim, factor, rng);
            rec.truncate(drive.samples);
            recorded.push(rec);
            biases.push(b);
        }
        // The head channel is the mean of the two head sensors.
        let head: Vec<f64> = recorded[2]
            .iter()
            .zip(&recorded[3])
            .map(|(l, r)| 0.5 * (l + r))
            .collect();
        let mut bias = BTreeMap::new();
        for (s, b) in SENSORS.iter().zip(&biases) {
            bias.insert(s.to_string(), *b);
        }
        bias.insert("head".into(), 0.5 * (biases[2] + biases[3]));
        let channels = vec![recorded[0].clone(), recorded[1].clone(), head];
        parts.push_trial(
            channels,
            TrialKey {
                subject: spec.id.clone(),
                trial,
                file: trial_file(&spec.id, trial),
                params: truth(&values, &occupant, &self.effects),
                bias_m_s2: bias,
                excitation,
            },
        );
        Ok(())
    }

    /// The dataset and key of the generated `parts`.
    fn finish(self, parts: Parts) -> Generated {
        let kind = self.kind;
        let name = format!("{}-independent", kind.name());
        let (exc_kind, exc_fields) = kind.excitation();
        let manifest = Manifest {
            format: FORMAT.into(),
            name: name.clone(),
            description: Some(description(kind)),
            sample_rate_hz: kind.fs_hz(),
            units: "m/s^2".into(),
            input: "seat".into(),
            channels: CHANNELS.iter().map(|c| c.to_string()).collect(),
            excitation: Excitation {
                kind: exc_kind,
                fields: match exc_fields {
                    Value::Object(m) => m,
                    _ => Map::new(),
                },
            },
            filtered: None,
            subjects: parts.subjects,
            trials: parts.entries,
            extra: Map::new(),
        };
        let key = Key {
            format: KEY_FORMAT.into(),
            dataset: name,
            generator: format!(
                "datasets {} (independent physics, datasets::physics; RK4 at {} Hz)",
                env!("CARGO_PKG_VERSION"),
                self.fs_sim * SUBSTEPS as f64
            ),
            seed: self.opts.seed,
            effects: self
                .effects
                .iter()
                .map(|&e| effect_key(e, &self.specs))
                .collect(),
            noise_free: self.opts.noise_free,
            vehicle: self.car,
            sensor: self.sensor,
            simulation_rate_hz: self.fs_sim,
            subjects: parts.subject_keys,
            trials: parts.trial_keys,
        };
        Generated {
            dataset: Dataset {
                manifest,
                trials: parts.trials,
            },
            key,
        }
    }
}

/// An effect's population means with its fixed constants.
fn effect_key(e: Effect, specs: &[ParamSpec]) -> EffectKey {
    let mut params: BTreeMap<String, f64> = specs
        .iter()
        .filter(|s| s.effect == Some(e))
        .map(|s| (s.name.to_string(), s.mean))
        .collect();
    match e {
        Effect::SeatNonlinearity => {
            params.insert("seat_d_ref_m".into(), D_REF_M);
        }
        Effect::HeadRotation => {
            params.insert("head_com_forward_m".into(), population::HEAD_COM_FORWARD_M);
            params.insert("head_com_up_m".into(), population::HEAD_COM_UP_M);
            params.insert("head_gyration_m".into(), population::HEAD_GYRATION_M);
            params.insert("head_sensor_up_m".into(), population::HEAD_SENSOR_UP_M);
        }
        _ => {}
    }
    EffectKey {
        // The key's type names effects by the shared catalogue; only the
        // name crosses over, none of the library's physics.
        name: e
            .name()
            .parse()
            .expect("the independent catalogue uses the canonical names"),
        params,
    }
}

/// The truth of one set of drawn values: the values, and what they imply
/// for the foam law, the static state and the linearised pitch.
///
/// `k1` in the key is the foam law's coefficient `k` of
/// `F = k·d·(1 + α·(d/d_ref)²)` (the drawn tangent is `k1_tangent`; they
/// are equal without `seat-nonlinearity`); `seat_preload_n` is the weight
/// the seat carries; `k_pitch` the pitch stiffness linearised about rest
/// (the spring less gravity's moment), the value a model without gravity needs.
fn truth(
    values: &BTreeMap<String, f64>,
    occupant: &Occupant,
    effects: &[Effect],
) -> BTreeMap<String, f64> {
    let mut t = values.clone();
    t.insert("k1_tangent".into(), values["k1"]);
    t.insert("k1".into(), occupant.build.seat.foam.k);
    t.insert("seat_preload_n".into(), occupant.seat_load_n());
    t.insert(
        "seat_static_compression_m".into(),
        occupant.seat_static_compression_m(),
    );
    if effects.contains(&Effect::SeatNonlinearity) {
        t.insert("seat_d_ref_m".into(), D_REF_M);
    }
    if let Some(k) = occupant.pitch_stiffness_linear() {
        t.insert("k_pitch".into(), k);
    }
    t
}

fn description(kind: Session) -> String {
    let drive = match kind {
        Session::Road30 => {
            "ISO 8608 road rides at 30 km/h, 64 s (trials 1-3 class C, 4-6 B, 7-9 A), 512 Hz"
        }
        _ => "a 70 mm x 0.6 m speed bump at 40 km/h, 8 trials each, 1 kHz",
    };
    format!(
        "Simulated campaign, independent occupant physics (datasets::physics): the 15 subjects of \
         seed 000 Table 1 in a compact car, {drive}; absolute coordinates with gravity, foam \
         preloaded by the weight it carries, trial-to-trial scatter, strapped ADXL325 sensors \
         (+-5 g, 16 bit), head = mean of two sensors, gravity removed."
    )
}
