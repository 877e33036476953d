//! One session, end to end: subjects and trials drawn from the seed, each
//! trial driven, felt by the occupant, recorded, and the truth collected in a
//! key that is written apart from the dataset.
//!
//! Random streams: every draw comes from a ChaCha8 generator seeded with the
//! user's seed, one stream per subject (its parameters) and one per trial
//! (speed, trigger, road, trial parameters, sensor noise and bias, in that
//! order), so a trial's data do not depend on how many others are generated.

use crate::layout::Layout;
use crate::occupant::{self, OccupantError};
use crate::sensor::Sensor;
use crate::session::{clamped_normal, Session, SubjectSpec, TrialDrive};
use crate::vehicle::{Drive, HalfCar};
use biodyn::dataset::{Dataset, Excitation, Manifest, Subject, Trial, TrialEntry, FORMAT};
use biodyn::key::{EffectKey, SubjectKey, TrialKey, KEY_FORMAT};
use biodyn::model::effects::Effect;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Master seed.
    pub seed: u64,
    /// Effects switched on (EFFECTS.md names; empty or `none`: the base model).
    pub effects: Vec<String>,
    /// Population means set on the occupant's parameters (base or effect), by name.
    pub params: Vec<(String, f64)>,
    /// No sensor noise, bias or quantisation (for comparing effects).
    pub noise_free: bool,
    /// Only the first this many subjects (a quick look; `None`: all).
    pub subjects: Option<usize>,
    /// Another lab's names and road fields (default: the project's own).
    pub layout: Layout,
}

impl Options {
    /// The base session of `seed`, as `datasets generate --seed SEED` makes
    /// it: no effect, the population means unchanged, the sensor chain on,
    /// every subject.
    pub fn base(seed: u64) -> Self {
        Options {
            seed,
            effects: Vec::new(),
            params: Vec::new(),
            noise_free: false,
            subjects: None,
            layout: Layout::default(),
        }
    }
}

/// A generation error.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// The occupant could not be built or simulated.
    #[error(transparent)]
    Occupant(#[from] OccupantError),
    /// The lab's acquisition filter could not be designed or applied.
    #[error("--prefilter-hz: {0}")]
    Filter(#[from] biodyn::dsp::DspError),
}

/// The truth behind a generated dataset (`wbv-key/1`, typed in
/// [`biodyn::key`]), with this generator's vehicle and sensor.
pub type Key = biodyn::key::Key<HalfCar, Sensor>;

/// A generated dataset and its key.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The dataset (goes to the output directory).
    pub dataset: Dataset,
    /// The truth (goes to the key file, never into the dataset).
    pub key: Key,
}

/// A generated dataset in the making: what each subject and trial adds
/// (shared with the independent physics' generator).
#[derive(Default)]
pub(crate) struct Parts {
    pub subjects: Vec<Subject>,
    pub entries: Vec<TrialEntry>,
    pub trials: Vec<Trial>,
    pub subject_keys: Vec<SubjectKey>,
    pub trial_keys: Vec<TrialKey>,
}

impl Parts {
    /// A trial recorded as `channels` with its truth `key` (which names
    /// its subject, number and file).
    pub fn push_trial(&mut self, channels: Vec<Vec<f64>>, key: TrialKey) {
        self.entries.push(TrialEntry {
            subject: key.subject.clone(),
            trial: key.trial,
            file: key.file.clone(),
            road: None,
        });
        self.trials.push(Trial {
            subject: key.subject.clone(),
            trial: key.trial,
            t0_s: 0.0,
            channels,
        });
        self.trial_keys.push(key);
    }
}

/// The file of `subject`'s trial `trial`.
pub(crate) fn trial_file(subject: &str, trial: u32) -> String {
    format!("{subject}_T{trial:02}.csv")
}

/// Generates session `kind` with `opts`.
pub fn generate(kind: Session, opts: &Options) -> Result<Generated, GenerateError> {
    let mut effects = Vec::new();
    for name in &opts.effects {
        let e: Effect = name.parse().map_err(OccupantError::from)?;
        if e != Effect::None && !effects.contains(&e) {
            effects.push(e);
        }
    }
    let mut subjects = kind.subjects();
    subjects.truncate(opts.subjects.unwrap_or(usize::MAX).max(1));
    let population = occupant::population(kind, &subjects[0], &effects, &opts.params)?;
    let rig = Rig {
        kind,
        opts,
        car: HalfCar::compact_car(),
        sensor: Sensor::adxl325(),
        fs_sim: kind.fs_hz() * kind.factor() as f64,
        // The model site each output channel records.
        sites: kind.channels()[1..]
            .iter()
            .map(|c| opts.layout.site_of(c))
            .collect(),
        // The lab's acquisition filter (the library's zero-phase Butterworth:
        // what a lab's DAQ software applies, not the physics under test).
        prefilter: opts
            .layout
            .prefilter_hz
            .map(|hz| biodyn::dsp::Butterworth::lowpass(2, hz, kind.fs_hz()))
            .transpose()?,
        population,
        effects,
    };
    let mut parts = Parts::default();
    for (si, subject) in subjects.iter().enumerate() {
        rig.subject(si, subject, &mut parts)?;
    }
    Ok(rig.finish(parts))
}

/// A trial's recorded channels and each channel's sensor bias, by name.
type Recorded = (Vec<Vec<f64>>, BTreeMap<String, f64>);

/// What every subject's and trial's generation shares.
struct Rig<'a> {
    kind: Session,
    opts: &'a Options,
    car: HalfCar,
    sensor: Sensor,
    /// Simulation rate, Hz.
    fs_sim: f64,
    /// The model site of each output channel.
    sites: Vec<&'a str>,
    prefilter: Option<biodyn::dsp::Butterworth>,
    population: Vec<occupant::Param>,
    effects: Vec<Effect>,
}

impl Rig<'_> {
    /// Subject `si`: its parameters, its trials, its manifest entry and key.
    fn subject(
        &self,
        si: usize,
        subject: &SubjectSpec,
        parts: &mut Parts,
    ) -> Result<(), GenerateError> {
        let (kind, opts) = (self.kind, self.opts);
        let mut srng = stream(opts.seed, si as u64, 0);
        let segments = occupant::segments_kg(kind, subject);
        let model = occupant::model(kind, subject, &self.effects, &opts.params)?;
        let subject_params: BTreeMap<String, f64> = self
            .population
            .iter()
            .map(|s| {
                let v = s.mean * (1.0 + s.subject_rel_sd * clamped_normal(&mut srng));
                (s.name.clone(), v.clamp(s.bounds.0, s.bounds.1))
            })
            .collect();
        for trial in 1..=kind.trials_per_subject() {
            let mut rng = stream(opts.seed, si as u64, u64::from(trial));
            let drive: TrialDrive = kind.trial_drive(trial, &mut rng);
            let params: BTreeMap<String, f64> = self
                .population
                .iter()
                .map(|s| {
                    let v =
                        subject_params[&s.name] * (1.0 + s.trial_rel_sd * clamped_normal(&mut rng));
                    (s.name.clone(), v.clamp(s.bounds.0, s.bounds.1))
                })
                .collect();
            let (recorded, bias) = self.record(&model, &params, &drive, &mut rng)?;
            let key = TrialKey {
                subject: subject.id.clone(),
                trial,
                file: trial_file(&subject.id, trial),
                params,
                bias_m_s2: bias,
                excitation: drive.key,
            };
            parts.push_trial(recorded, key);
        }
        parts.subjects.push(Subject {
            id: subject.id.clone(),
            mass_kg: subject.mass_kg,
            height_cm: subject.height_cm,
            age_years: subject.age_years,
            segments_kg: Some(
                segments
                    .iter()
                    .map(|(k, v)| (opts.layout.name_of(k).to_string(), *v))
                    .collect(),
            ),
        });
        // The key holds the truth of every effect parameter, the fixed
        // ones (a seat preload) as the model was built with them.
        let mut truth = subject_params;
        for name in self.effects.iter().flat_map(|e| e.param_names()) {
            if let Some(v) = model.param(name) {
                truth.entry(name.to_string()).or_insert(v);
            }
        }
        parts.subject_keys.push(SubjectKey {
            id: subject.id.clone(),
            segments_kg: segments,
            params: truth,
        });
        Ok(())
    }

    /// One trial driven, felt by `model` with `params` and recorded: the
    /// channels and each one's sensor bias.
    fn record(
        &self,
        model: &biodyn::model::Model,
        params: &BTreeMap<String, f64>,
        drive: &TrialDrive,
        rng: &mut ChaCha8Rng,
    ) -> Result<Recorded, GenerateError> {
        let (fs_sim, factor) = (self.fs_sim, self.kind.factor());
        let channels = self.kind.channels();
        let n_sim = drive.preroll + drive.samples * factor;
        let ride = Drive::new(
            &self.car,
            &drive.profile,
            drive.speed_m_s,
            drive.front_start_m,
        )
        .run(fs_sim, n_sim);
        let body = occupant::respond(&self.sites, model, params, fs_sim, &ride.seat)?;
        let mut recorded = Vec::with_capacity(channels.len());
        let mut bias = BTreeMap::new();
        for (ch, accel) in channels
            .iter()
            .zip(std::iter::once(&ride.seat).chain(body.iter()))
        {
            let rng = (!self.opts.noise_free).then_some(&mut *rng);
            let (rec, b) = self
                .sensor
                .record(&accel[drive.preroll..], fs_sim, factor, rng);
            recorded.push(rec[..drive.samples].to_vec());
            bias.insert(ch.to_string(), b);
        }
        if let Some(f) = &self.prefilter {
            for r in &mut recorded {
                *r = f.filtfilt(r)?;
            }
        }
        Ok((recorded, bias))
    }

    /// The dataset and key of the generated `parts`.
    fn finish(self, mut parts: Parts) -> Generated {
        let (kind, opts) = (self.kind, self.opts);
        let (exc_kind, exc_fields) = kind.excitation();
        let mut fields = match exc_fields {
            Value::Object(m) => m,
            _ => Map::new(),
        };
        let numbers: Vec<u32> = (1..=kind.trials_per_subject()).collect();
        let roads = opts.layout.roads(&mut fields, &numbers);
        for e in &mut parts.entries {
            e.road = roads.get(&e.trial).cloned();
        }
        let manifest = Manifest {
            format: FORMAT.into(),
            name: kind.name().into(),
            description: Some(kind.description().into()),
            sample_rate_hz: kind.fs_hz(),
            units: "m/s^2".into(),
            input: "seat".into(),
            channels: kind.channels().iter().map(|c| c.to_string()).collect(),
            excitation: Excitation {
                kind: exc_kind,
                fields,
            },
            filtered: opts.layout.prefilter_hz.map(|hz| {
                serde_json::json!({"kind": "butterworth-lowpass", "order": 2,
                                   "cutoff_hz": hz, "zero_phase": true})
            }),
            subjects: parts.subjects,
            trials: parts.entries,
            extra: Map::new(),
        };
        let effect_keys = self
            .effects
            .iter()
            .map(|e| EffectKey {
                name: *e,
                params: self
                    .population
                    .iter()
                    .filter(|s| s.effect.as_deref() == Some(e.name()))
                    .map(|s| (s.name.clone(), s.mean))
                    .collect(),
            })
            .collect();
        let key = Key {
            format: KEY_FORMAT.into(),
            dataset: kind.name().into(),
            generator: format!("datasets {}", env!("CARGO_PKG_VERSION")),
            seed: opts.seed,
            effects: effect_keys,
            noise_free: opts.noise_free,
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

/// The random stream of (subject, trial); trial 0 is the subject's own.
pub(crate) fn stream(seed: u64, subject: u64, trial: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((subject << 16) | trial);
    rng
}

/// Decimal places that keep the 16-bit quantisation: a tenth of a step
/// (1.5·10⁻³ m/s²) is 1.5·10⁻⁴, so 4 decimals.
pub fn decimals(sensor: &Sensor) -> usize {
    (-(sensor.step_m_s2() / 10.0).log10()).ceil() as usize
}

/// The bundled sets (`datasets/<name>/` with `datasets/<name>.key.json`) and
/// the options they are generated with; a test regenerates them byte for byte.
///
/// `bump40` carries `trunk-flexibility` (seed 000's own conclusion: the trunk
/// is not a solid mass): a soft, lightly damped spine (15 kN/m, 20 N·s/m,
/// 60 % of the trunk below it) gives a second trunk mode near 4.5 Hz.
pub fn bundled() -> Vec<(Session, Options)> {
    vec![
        (
            Session::Bump40,
            Options {
                seed: 0,
                effects: vec!["trunk-flexibility".into()],
                params: vec![
                    ("k_spine".into(), 15_000.0),
                    ("c_spine".into(), 20.0),
                    ("trunk_split".into(), 0.6),
                ],
                noise_free: false,
                subjects: None,
                layout: Layout::default(),
            },
        ),
        (Session::Sth62, Options::base(0)),
    ]
}
