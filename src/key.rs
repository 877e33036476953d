//! The `wbv-key/1` answer key of a generated dataset: the truth behind it,
//! written by the generator (`datasets/`) apart from the data and read back
//! for validation (`coordinator diagnose --reference-key`).
//!
//! The vehicle and the sensor chain are the generator's own types; a reader
//! that does not need them takes them as plain JSON (the defaults).

use crate::model::effects::Effect;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// Format string of key files.
pub const KEY_FORMAT: &str = "wbv-key/1";

/// The truth behind a generated dataset.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Key<Vehicle = Value, Sensor = Value> {
    /// Always [`KEY_FORMAT`].
    pub format: String,
    /// The dataset's name.
    pub dataset: String,
    /// Generator crate and version.
    pub generator: String,
    /// Master seed.
    pub seed: u64,
    /// Effects switched on, with their population-mean parameters.
    pub effects: Vec<EffectKey>,
    /// Whether noise, bias and quantisation were off.
    pub noise_free: bool,
    /// The vehicle.
    pub vehicle: Vehicle,
    /// The sensor chain.
    pub sensor: Sensor,
    /// Simulation rate, Hz.
    pub simulation_rate_hz: f64,
    /// Each subject's true occupant parameters.
    pub subjects: Vec<SubjectKey>,
    /// Each trial's true parameters and excitation.
    pub trials: Vec<TrialKey>,
}

/// An effect in the key.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EffectKey {
    /// The effect (by canonical name).
    pub name: Effect,
    /// Its parameters' population means (those the generator held fixed
    /// are here, not in every subject's `params`).
    pub params: BTreeMap<String, f64>,
}

/// A subject in the key.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SubjectKey {
    /// Subject id.
    pub id: String,
    /// Segment masses used, kg.
    pub segments_kg: BTreeMap<String, f64>,
    /// The subject's parameter values (before trial scatter).
    pub params: BTreeMap<String, f64>,
}

/// A trial in the key.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrialKey {
    /// Subject id.
    pub subject: String,
    /// Trial number.
    pub trial: u32,
    /// File in the dataset.
    pub file: String,
    /// The parameter values this trial was simulated with.
    pub params: BTreeMap<String, f64>,
    /// The constant bias added per channel, m/s².
    pub bias_m_s2: BTreeMap<String, f64>,
    /// Speed, trigger and road of this trial.
    pub excitation: Value,
}

/// Per subject id, every parameter's true value by name.
pub type Truth = BTreeMap<String, BTreeMap<String, f64>>;

/// A key file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// Not JSON of the key's layout.
    #[error("not a wbv-key/1 key")]
    Json(#[source] serde_json::Error),
    /// Another format string.
    #[error("\"format\" is {0:?}; expected \"wbv-key/1\"")]
    Format(String),
}

impl Key {
    /// Reads a key from its JSON text.
    pub fn from_json(text: &str) -> Result<Self, KeyError> {
        let key: Key = serde_json::from_str(text).map_err(KeyError::Json)?;
        if key.format != KEY_FORMAT {
            return Err(KeyError::Format(key.format));
        }
        Ok(key)
    }
}

impl<V, S> Key<V, S> {
    /// The first effect and every subject's true values of all parameters
    /// (the effect's shared values where a subject has none); `None` for a
    /// key without an effect (`none`).
    pub fn truth(&self) -> Option<(Effect, Truth)> {
        let first = self.effects.first()?;
        if first.name == Effect::None {
            return None;
        }
        let subjects = self
            .subjects
            .iter()
            .map(|s| {
                let mut params = s.params.clone();
                for (n, v) in &first.params {
                    params.entry(n.clone()).or_insert(*v);
                }
                (s.id.clone(), params)
            })
            .collect();
        Some((first.name, subjects))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_merges_the_effects_shared_values() {
        let text = r#"{"format": "wbv-key/1", "dataset": "d", "generator": "g", "seed": 1,
            "effects": [{"name": "seat-separation", "params": {"seat_preload_n": 50.0}}],
            "noise_free": false, "vehicle": {}, "sensor": {}, "simulation_rate_hz": 1000.0,
            "subjects": [{"id": "S01", "segments_kg": {}, "params": {"k1": 2.0}}],
            "trials": []}"#;
        let key = Key::from_json(text).unwrap();
        let (effect, subjects) = key.truth().unwrap();
        assert_eq!(effect, Effect::SeatSeparation);
        assert_eq!(subjects["S01"]["k1"], 2.0);
        assert_eq!(subjects["S01"]["seat_preload_n"], 50.0);
        let other = text.replace("wbv-key/1", "wbv-key/2");
        assert!(matches!(Key::from_json(&other), Err(KeyError::Format(f)) if f == "wbv-key/2"));
    }
}
