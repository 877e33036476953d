//! The three measurement sessions of the source studies, as generator specs:
//! who sat, how often, on what road, at what speed, recorded how.
//!
//! - `bump40` — seed 000 (speed-bump study): the 15 subjects of its Table 1,
//!   8 trials each, 1 kHz, channels seat, trunk, head; a 2-DOF seat → trunk →
//!   head occupant whose population is the study's Table 2.
//! - `road30` — seed 002: one 55 kg subject, three roads (ISO 8608 classes C,
//!   B, A for its "high", "middle" and "smooth" roads), three 64 s trials each,
//!   512 Hz, seat, lower_torso, upper_torso, head; Boileau & Rakheja 4-DOF.
//! - `sth62` — seed 003: one 66 kg, 1.73 m subject, three trials over a row of
//!   wooden sticks at about 10 km/h, seat and head at 62.5 Hz; the Wan &
//!   Schimmels 4-DOF occupant (the 4-DOF model that study retained).

use crate::profile::{iso8608_profile, Profile, RoadClass};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::{json, Value};

/// Which session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Session {
    /// Seed 000: speed bump at 40 km/h.
    Bump40,
    /// Seed 002: road rides at 30 km/h.
    Road30,
    /// Seed 003: sticks at 10 km/h, 62.5 Hz.
    Sth62,
}

impl Session {
    /// All sessions, in CLI order.
    pub const ALL: [Session; 3] = [Session::Bump40, Session::Road30, Session::Sth62];

    /// The dataset name (also the CLI word).
    pub fn name(self) -> &'static str {
        match self {
            Session::Bump40 => "bump40",
            Session::Road30 => "road30",
            Session::Sth62 => "sth62",
        }
    }

    /// The session of a CLI word.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// A subject of a session, as its study reports them.
#[derive(Clone, Debug, PartialEq)]
pub struct SubjectSpec {
    /// Id in the manifest.
    pub id: String,
    /// Body mass, kg.
    pub mass_kg: f64,
    /// Stature, cm.
    pub height_cm: Option<f64>,
    /// Age, years.
    pub age_years: Option<f64>,
}

/// Seed 000, Table 1: (age, mass kg, height cm) of the 15 male subjects.
pub const BUMP_TABLE1: [(f64, f64, f64); 15] = [
    (25.0, 76.0, 179.0),
    (25.0, 83.0, 176.0),
    (23.0, 78.0, 177.0),
    (24.0, 82.0, 177.0),
    (24.0, 80.0, 181.0),
    (25.0, 85.0, 182.0),
    (25.0, 78.0, 178.0),
    (24.0, 79.0, 176.0),
    (24.0, 85.0, 180.0),
    (23.0, 81.0, 181.0),
    (25.0, 75.0, 176.0),
    (25.0, 79.0, 178.0),
    (23.0, 83.0, 182.0),
    (23.0, 75.0, 179.0),
    (24.0, 84.0, 180.0),
];

/// Relative spreads for effect parameters and for the published one-subject
/// models: 10 % between people, 3 % between trials (posture and muscle tone
/// change from ride to ride).
pub const DEFAULT_SUBJECT_REL_SD: f64 = 0.10;
/// See [`DEFAULT_SUBJECT_REL_SD`].
pub const DEFAULT_TRIAL_REL_SD: f64 = 0.03;

/// A standard normal draw clamped to ±2.5.
pub fn clamped_normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal).clamp(-2.5, 2.5)
}

/// What one trial drives over and how it is recorded.
pub struct TrialDrive {
    /// The enveloped road under the wheels.
    pub profile: Profile,
    /// Speed, m/s.
    pub speed_m_s: f64,
    /// Front-axle position at the start of the simulation, m.
    pub front_start_m: f64,
    /// Simulated samples before the recording starts (settling), at the simulation rate.
    pub preroll: usize,
    /// Recorded samples at the recording rate.
    pub samples: usize,
    /// What the key file says about this trial's excitation.
    pub key: Value,
}

/// Settling time simulated before every recording, s: the slowest mode (body
/// bounce, 1.2 Hz at ζ ≈ 0.3) decays by e⁻⁴·⁵ in 2 s.
pub const PREROLL_S: f64 = 2.0;

impl Session {
    /// Recording rate, Hz.
    pub fn fs_hz(self) -> f64 {
        match self {
            Session::Bump40 => 1000.0,
            Session::Road30 => 512.0,
            Session::Sth62 => 62.5,
        }
    }

    /// Simulation rate over recording rate: the simulation runs at about
    /// 4 kHz, well above the wheel-hop and tyre dynamics.
    pub fn factor(self) -> usize {
        match self {
            Session::Bump40 => 4,
            Session::Road30 => 8,
            Session::Sth62 => 64,
        }
    }

    /// Channel names, input first.
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            Session::Bump40 => &["seat", "trunk", "head"],
            Session::Road30 => &["seat", "lower_torso", "upper_torso", "head"],
            Session::Sth62 => &["seat", "head"],
        }
    }

    /// Trials per subject.
    pub fn trials_per_subject(self) -> u32 {
        match self {
            Session::Bump40 => 8,
            Session::Road30 => 9,
            Session::Sth62 => 3,
        }
    }

    /// The subjects.
    pub fn subjects(self) -> Vec<SubjectSpec> {
        match self {
            Session::Bump40 => BUMP_TABLE1
                .iter()
                .enumerate()
                .map(|(i, &(age, mass, height))| SubjectSpec {
                    id: format!("S{:02}", i + 1),
                    mass_kg: mass,
                    height_cm: Some(height),
                    age_years: Some(age),
                })
                .collect(),
            // Seed 002: a 21-year-old male of 55 kg (stature not reported).
            Session::Road30 => vec![SubjectSpec {
                id: "S01".into(),
                mass_kg: 55.0,
                height_cm: None,
                age_years: Some(21.0),
            }],
            // Seed 003: the subject of its transfer function, 30 years, 1.73 m, 66 kg.
            Session::Sth62 => vec![SubjectSpec {
                id: "S01".into(),
                mass_kg: 66.0,
                height_cm: Some(173.0),
                age_years: Some(30.0),
            }],
        }
    }

    /// Free-text description for the manifest.
    pub fn description(self) -> &'static str {
        match self {
            Session::Bump40 => {
                "Simulated speed-bump campaign after seed 000: 15 subjects (its Table 1) x 8 trials, \
                 passenger seat of a compact car crossing a 70 mm x 0.6 m bump at 40 km/h; raw ADXL325 \
                 (+-5 g) readings, 16 bit, gravity removed; generated by the `datasets` crate."
            }
            Session::Road30 => {
                "Simulated road rides after seed 002: one 55 kg subject, 30 km/h, 64 s, trials 1-3 on an \
                 ISO 8608 class C road, 4-6 class B, 7-9 class A; raw ADXL325 readings; generated by the \
                 `datasets` crate."
            }
            Session::Sth62 => {
                "Simulated seat-to-head set after seed 003: one 66 kg subject, three runs at about \
                 10 km/h over 1.5 cm x 2.5 cm sticks 55 cm apart (11.5 m), seat and head at 62.5 Hz; \
                 raw ADXL325 readings; generated by the `datasets` crate."
            }
        }
    }

    /// The manifest's `excitation` fields after `kind`.
    pub fn excitation(self) -> (String, Value) {
        match self {
            Session::Bump40 => (
                "speed-bump".into(),
                json!({"speed_kmh": BUMP_SPEED_KMH, "bump_height_m": BUMP_HEIGHT_M,
                       "bump_length_m": BUMP_LENGTH_M, "bump_shape": "haversine"}),
            ),
            Session::Road30 => (
                "road".into(),
                json!({"speed_kmh": ROAD_SPEED_KMH, "duration_s": ROAD_DURATION_S,
                       "iso8608_class_by_trial": {"1-3": "C", "4-6": "B", "7-9": "A"}}),
            ),
            Session::Sth62 => (
                "other".into(),
                json!({"obstacle": "wooden sticks across the lane", "speed_kmh": STICK_SPEED_KMH,
                       "stick_height_m": STICK_HEIGHT_M, "stick_length_m": STICK_LENGTH_M,
                       "stick_spacing_m": STICK_SPACING_M, "route_m": STICK_ROUTE_M}),
            ),
        }
    }

    /// Draws one trial's excitation (speed, trigger offset, road) from `rng`.
    /// `trial` counts from 1.
    pub fn trial_drive(self, trial: u32, rng: &mut ChaCha8Rng) -> TrialDrive {
        let fs_sim = self.fs_hz() * self.factor() as f64;
        let preroll = (PREROLL_S * fs_sim).round() as usize;
        match self {
            Session::Bump40 => {
                let speed_kmh = BUMP_SPEED_KMH + BUMP_SPEED_SD_KMH * clamped_normal(rng);
                let trigger_s = rng.random_range(BUMP_TRIGGER_S.0..BUMP_TRIGGER_S.1);
                let v = speed_kmh / 3.6;
                let front_start = -v * (PREROLL_S + trigger_s);
                let profile =
                    obstacle_road(front_start, v * (PREROLL_S + BUMP_RECORD_S), rng, |p| {
                        p.add_haversine(0.0, BUMP_LENGTH_M, BUMP_HEIGHT_M)
                    });
                TrialDrive {
                    profile,
                    speed_m_s: v,
                    front_start_m: front_start,
                    preroll,
                    samples: (BUMP_RECORD_S * self.fs_hz()).round() as usize,
                    key: json!({"speed_kmh": speed_kmh, "front_axle_at_bump_s": trigger_s,
                                "rear_axle_at_bump_s": trigger_s + crate::vehicle::HalfCar::compact_car().wheelbase_m() / v,
                                "cruise_road_class": "A"}),
                }
            }
            Session::Road30 => {
                let class =
                    [RoadClass::C, RoadClass::B, RoadClass::A][((trial - 1) / 3) as usize % 3];
                let speed_kmh = ROAD_SPEED_KMH + ROAD_SPEED_SD_KMH * clamped_normal(rng);
                let v = speed_kmh / 3.6;
                let len = v * (PREROLL_S + ROAD_DURATION_S) + 20.0;
                let profile = iso8608_profile(class, -10.0, len, ROAD_DX_M, rng);
                TrialDrive {
                    profile,
                    speed_m_s: v,
                    front_start_m: 0.0,
                    preroll,
                    samples: (ROAD_DURATION_S * self.fs_hz()).round() as usize,
                    key: json!({"speed_kmh": speed_kmh, "iso8608_class": class.letter(),
                                "iso8608_gd_n0_m3": class.gd_n0()}),
                }
            }
            Session::Sth62 => {
                let speed_kmh = STICK_SPEED_KMH + STICK_SPEED_SD_KMH * clamped_normal(rng);
                let trigger_s = rng.random_range(STICK_TRIGGER_S.0..STICK_TRIGGER_S.1);
                let v = speed_kmh / 3.6;
                let front_start = -v * (PREROLL_S + trigger_s);
                let record_s = STICK_RECORD_S;
                let profile = obstacle_road(front_start, v * (PREROLL_S + record_s), rng, |p| {
                    let sticks = (STICK_ROUTE_M / STICK_SPACING_M).floor() as usize + 1;
                    for i in 0..sticks {
                        p.add_block(i as f64 * STICK_SPACING_M, STICK_LENGTH_M, STICK_HEIGHT_M);
                    }
                });
                TrialDrive {
                    profile,
                    speed_m_s: v,
                    front_start_m: front_start,
                    preroll,
                    samples: (record_s * self.fs_hz()).round() as usize,
                    key: json!({"speed_kmh": speed_kmh, "front_axle_at_first_stick_s": trigger_s,
                                "cruise_road_class": "A"}),
                }
            }
        }
    }
}

/// A smooth (ISO 8608 class A) road from `start_m` over `len_m` plus the
/// wheelbase behind, with obstacles added by `obstacles`, seen through the
/// rigid-wheel envelope of the tyre.
fn obstacle_road(
    start_m: f64,
    len_m: f64,
    rng: &mut ChaCha8Rng,
    obstacles: impl FnOnce(&mut Profile),
) -> Profile {
    let car = crate::vehicle::HalfCar::compact_car();
    let x0 = start_m - car.wheelbase_m() - 1.0;
    let mut p = iso8608_profile(
        RoadClass::A,
        x0,
        len_m + car.wheelbase_m() + 2.0,
        OBSTACLE_DX_M,
        rng,
    );
    obstacles(&mut p);
    p.rigid_wheel_envelope(car.tyre_radius_m)
}

/// Seed 000: 40 km/h, held with an optical speed sensor (Correvit).
pub const BUMP_SPEED_KMH: f64 = 40.0;
/// Trial-to-trial speed scatter, km/h (a driver holding a speed with a display).
pub const BUMP_SPEED_SD_KMH: f64 = 0.7;
/// The bump (seed 000, Fig. 3, dimensions not given): a 70 mm, 0.6 m
/// prefabricated road bump, haversine section.
pub const BUMP_HEIGHT_M: f64 = 0.07;
/// See [`BUMP_HEIGHT_M`].
pub const BUMP_LENGTH_M: f64 = 0.6;
/// Cruising before the front wheels reach the bump (random trigger offset), s.
pub const BUMP_TRIGGER_S: (f64, f64) = (0.3, 0.8);
/// Recorded length per trial, s (the response has died out after 2.5 s).
pub const BUMP_RECORD_S: f64 = 3.5;
/// Grid of obstacle roads, m (150 points over the bump, 6 over a stick).
pub const OBSTACLE_DX_M: f64 = 0.004;

/// Seed 002: 30 km/h, 64 s per trial.
pub const ROAD_SPEED_KMH: f64 = 30.0;
/// Speed scatter on the road rides, km/h.
pub const ROAD_SPEED_SD_KMH: f64 = 0.5;
/// See [`ROAD_SPEED_KMH`].
pub const ROAD_DURATION_S: f64 = 64.0;
/// Grid of the rough roads, m (20 points per shortest wavelength synthesised).
pub const ROAD_DX_M: f64 = 0.01;

/// Seed 003: "about 10 km/h" over sticks 55 cm apart, 2.5 × 1.5 cm section
/// (laid flat: 1.5 cm high, 2.5 cm along the lane), on an 11.5 m route.
pub const STICK_SPEED_KMH: f64 = 10.0;
/// Speed scatter over the sticks, km/h.
pub const STICK_SPEED_SD_KMH: f64 = 0.5;
/// See [`STICK_SPEED_KMH`].
pub const STICK_HEIGHT_M: f64 = 0.015;
/// See [`STICK_SPEED_KMH`].
pub const STICK_LENGTH_M: f64 = 0.025;
/// See [`STICK_SPEED_KMH`].
pub const STICK_SPACING_M: f64 = 0.55;
/// See [`STICK_SPEED_KMH`].
pub const STICK_ROUTE_M: f64 = 11.5;
/// Cruising before the first stick, s.
pub const STICK_TRIGGER_S: (f64, f64) = (1.0, 2.0);
/// Recorded length per run, s (up to 2 s cruising, 4.1 s of sticks, decay).
pub const STICK_RECORD_S: f64 = 8.0;
