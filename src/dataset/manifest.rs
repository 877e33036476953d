//! `manifest.json`: the dataset's description, read and written with serde.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// The only format string of version 1.
pub const FORMAT: &str = "wbv-dataset/1";

/// The parsed `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Short identifier, `[a-z0-9._-]+`.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Sample rate of every trial, Hz (> 0).
    pub sample_rate_hz: f64,
    /// Always `m/s^2` in version 1.
    pub units: String,
    /// The channel that excites the body model (normally `seat`).
    pub input: String,
    /// Column order of every trial file after `time_s`.
    pub channels: Vec<String>,
    /// What excited the vehicle.
    pub excitation: Excitation,
    /// `None` for raw recordings, or the filter already applied.
    pub filtered: Option<Value>,
    /// At least one subject, ids unique.
    pub subjects: Vec<Subject>,
    /// At least one trial, (subject, trial) unique.
    pub trials: Vec<TrialEntry>,
    /// Unknown top-level fields, kept so later versions can add some.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The `excitation` object: a `kind` and free-form fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Excitation {
    /// One of `speed-bump`, `road`, `sine`, `sweep`, `other`.
    pub kind: String,
    /// Any further fields (speed, road class, bump height, ...).
    #[serde(flatten)]
    pub fields: Map<String, Value>,
}

/// One entry of `subjects`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    /// Unique id.
    pub id: String,
    /// Body mass, kg (> 0).
    pub mass_kg: f64,
    /// Stature, cm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_cm: Option<f64>,
    /// Age, years.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub age_years: Option<f64>,
    /// Segment masses by site name, kg; derived from `mass_kg` when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments_kg: Option<BTreeMap<String, f64>>,
}

/// One entry of `trials`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialEntry {
    /// A subject id of `subjects`.
    pub subject: String,
    /// Trial number, unique per subject.
    pub trial: u32,
    /// Relative path of the CSV file inside the dataset directory.
    pub file: String,
}
