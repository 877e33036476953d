//! `manifest.json`: the dataset's description, read and written with serde,
//! and the rules of `shared/DATASET_FORMAT.md` that the manifest alone decides.

use super::DatasetError;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::{BTreeMap, HashSet};
use std::fmt;
use std::path::{Component, Path};

/// The only format string of version 1.
pub const FORMAT: &str = "wbv-dataset/1";

/// The excitation kinds of version 1.
pub const EXCITATION_KINDS: [&str; 5] = ["speed-bump", "road", "sine", "sweep", "other"];

/// The only unit of version 1.
pub const UNITS: &str = "m/s^2";

/// The first column of every trial file.
pub const TIME_COLUMN: &str = "time_s";

/// The parsed `manifest.json`.
///
/// Deserialisation is hand-written (below) rather than derived: a derived
/// `#[serde(flatten)]` buffers the whole object, so serde_json would report
/// every type error at the closing brace instead of at the offending line,
/// and a derived `Option` would accept a missing `filtered`, which the format
/// requires (as `null` at least).
#[derive(Clone, Debug, PartialEq, Serialize)]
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
    /// `None` for raw recordings (`null`), or the filter already applied (an
    /// object). The field itself is required.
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
    /// The road this run was on, where the manifest says so per trial (a
    /// field the format allows; see `fit::assessment::roads`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road: Option<String>,
}

/// Every top-level field of version 1, in the order they are written.
const KNOWN_FIELDS: [&str; 11] = [
    "format",
    "name",
    "description",
    "sample_rate_hz",
    "units",
    "input",
    "channels",
    "excitation",
    "filtered",
    "subjects",
    "trials",
];

impl<'de> Deserialize<'de> for Manifest {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(ManifestVisitor)
    }
}

struct ManifestVisitor;

/// Stores the next value of `map` in `slot`, refusing a second occurrence.
fn take<'de, T: Deserialize<'de>, A: MapAccess<'de>>(
    slot: &mut Option<T>,
    map: &mut A,
    name: &'static str,
) -> Result<(), A::Error> {
    if slot.is_some() {
        return Err(de::Error::duplicate_field(name));
    }
    *slot = Some(map.next_value()?);
    Ok(())
}

fn required<T, E: de::Error>(slot: Option<T>, name: &'static str) -> Result<T, E> {
    slot.ok_or_else(|| E::missing_field(name))
}

impl<'de> Visitor<'de> for ManifestVisitor {
    type Value = Manifest;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a wbv-dataset/1 manifest object")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Manifest, A::Error> {
        let (mut format, mut name, mut description) = (None, None, None);
        let (mut sample_rate_hz, mut units, mut input, mut channels) = (None, None, None, None);
        let (mut excitation, mut subjects, mut trials) = (None, None, None);
        // `Some(None)` is an explicit `null`, `None` a missing field.
        let mut filtered: Option<Option<Value>> = None;
        let mut extra = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "format" => take(&mut format, &mut map, "format")?,
                "name" => take(&mut name, &mut map, "name")?,
                "description" => take(&mut description, &mut map, "description")?,
                "sample_rate_hz" => take(&mut sample_rate_hz, &mut map, "sample_rate_hz")?,
                "units" => take(&mut units, &mut map, "units")?,
                "input" => take(&mut input, &mut map, "input")?,
                "channels" => take(&mut channels, &mut map, "channels")?,
                "excitation" => take(&mut excitation, &mut map, "excitation")?,
                "filtered" => take(&mut filtered, &mut map, "filtered")?,
                "subjects" => take(&mut subjects, &mut map, "subjects")?,
                "trials" => take(&mut trials, &mut map, "trials")?,
                _ => {
                    let value = map.next_value()?;
                    if extra.insert(key.clone(), value).is_some() {
                        return Err(de::Error::custom(format_args!("duplicate field `{key}`")));
                    }
                }
            }
        }
        Ok(Manifest {
            format: required(format, "format")?,
            name: required(name, "name")?,
            description: description.flatten(),
            sample_rate_hz: required(sample_rate_hz, "sample_rate_hz")?,
            units: required(units, "units")?,
            input: required(input, "input")?,
            channels: required(channels, "channels")?,
            excitation: required(excitation, "excitation")?,
            filtered: required(filtered, "filtered")?,
            subjects: required(subjects, "subjects")?,
            trials: required(trials, "trials")?,
            extra,
        })
    }
}

/// A channel name must be writable as one header cell.
fn channel_name_ok(name: &str) -> bool {
    !name.is_empty() && name != TIME_COLUMN && !name.contains([',', '\n', '\r', '"'])
}

/// `file` must stay inside the dataset directory: relative, no `..`, on any
/// platform's separator.
fn file_inside(file: &str) -> bool {
    !file.is_empty()
        && !file.starts_with(['/', '\\'])
        && Path::new(file)
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
        && !file.split(['/', '\\']).any(|part| part == "..")
        // A drive prefix (`C:`) makes the path absolute on Windows.
        && file.chars().nth(1).is_none_or(|c| c != ':')
}

impl Manifest {
    /// Checks every rule of the format that the manifest alone decides;
    /// `path` is the manifest file named in the error.
    pub fn validate(&self, path: &Path) -> Result<(), DatasetError> {
        self.check_identity()
            .and_then(|()| self.check_channels())
            .and_then(|()| self.check_fields())
            .and_then(|()| self.check_subjects())
            .map_err(|(field, message)| DatasetError::manifest(path, &field, message))
    }

    /// Format, name, sample rate and units.
    fn check_identity(&self) -> Result<(), Bad> {
        if self.format != FORMAT {
            return bad(
                "format",
                format!("is {:?}, expected {FORMAT:?}", self.format),
            );
        }
        let name_ok = !self.name.is_empty()
            && self
                .name
                .bytes()
                .all(|b| matches!(b, b'a'..=b'z' | b'0'..=b'9' | b'.' | b'_' | b'-'));
        if !name_ok {
            return bad(
                "name",
                format!("is {:?}, expected a match of [a-z0-9._-]+", self.name),
            );
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return bad(
                "sample_rate_hz",
                format!("is {}, expected a number > 0", self.sample_rate_hz),
            );
        }
        if self.units != UNITS {
            return bad("units", format!("is {:?}, expected {UNITS:?}", self.units));
        }
        Ok(())
    }

    /// The channels and the input among them.
    fn check_channels(&self) -> Result<(), Bad> {
        if self.channels.is_empty() {
            return bad("channels", "is empty, expected at least one channel".into());
        }
        let mut seen = HashSet::new();
        for (i, ch) in self.channels.iter().enumerate() {
            if !channel_name_ok(ch) {
                return bad(
                    format!("channels[{i}]"),
                    format!(
                        "is {ch:?}, expected a non-empty name other than {TIME_COLUMN:?} \
                         without commas, quotes or line breaks"
                    ),
                );
            }
            if !seen.insert(ch.as_str()) {
                return bad(
                    format!("channels[{i}]"),
                    format!("{ch:?} appears twice, expected distinct channel names"),
                );
            }
        }
        if !self.channels.contains(&self.input) {
            return bad(
                "input",
                format!(
                    "is {:?}, expected one of channels ({})",
                    self.input,
                    self.channels.join(", ")
                ),
            );
        }
        Ok(())
    }

    /// The excitation's kind, no field twice, `filtered`.
    fn check_fields(&self) -> Result<(), Bad> {
        if !EXCITATION_KINDS.contains(&self.excitation.kind.as_str()) {
            return bad(
                "excitation.kind",
                format!(
                    "is {:?}, expected one of {}",
                    self.excitation.kind,
                    EXCITATION_KINDS.join(", ")
                ),
            );
        }
        // Only a value built in code can collide like this; it would write
        // a duplicate key.
        if self.excitation.fields.contains_key("kind") {
            return bad("excitation", "has `kind` twice, expected it once".into());
        }
        if let Some(key) = self
            .extra
            .keys()
            .find(|k| KNOWN_FIELDS.contains(&k.as_str()))
        {
            return bad(key, "appears twice, expected it once".into());
        }
        if let Some(f) = &self.filtered {
            if !f.is_object() {
                return bad("filtered", format!("is {f}, expected null or an object"));
            }
        }
        Ok(())
    }

    /// The subjects, then the trials (each of a listed subject).
    fn check_subjects(&self) -> Result<(), Bad> {
        if self.subjects.is_empty() {
            return bad("subjects", "is empty, expected at least one subject".into());
        }
        let mut ids = HashSet::new();
        for (i, s) in self.subjects.iter().enumerate() {
            if !ids.insert(s.id.as_str()) {
                return bad(
                    format!("subjects[{i}].id"),
                    format!("{:?} appears twice, expected unique subject ids", s.id),
                );
            }
            if !(s.mass_kg.is_finite() && s.mass_kg > 0.0) {
                return bad(
                    format!("subjects[{i}].mass_kg"),
                    format!("is {}, expected a mass > 0 kg", s.mass_kg),
                );
            }
        }
        if self.trials.is_empty() {
            return bad("trials", "is empty, expected at least one trial".into());
        }
        let mut keys = HashSet::new();
        for (i, t) in self.trials.iter().enumerate() {
            if !ids.contains(t.subject.as_str()) {
                return bad(
                    format!("trials[{i}].subject"),
                    format!("{:?} is not the id of an entry of subjects", t.subject),
                );
            }
            if !keys.insert((t.subject.as_str(), t.trial)) {
                return bad(
                    format!("trials[{i}]"),
                    format!(
                        "subject {:?} trial {} appears twice, expected unique (subject, trial)",
                        t.subject, t.trial
                    ),
                );
            }
            if !file_inside(&t.file) {
                return bad(
                    format!("trials[{i}].file"),
                    format!(
                        "is {:?}, expected a relative path inside the dataset directory \
                         (no `..`, not absolute)",
                        t.file
                    ),
                );
            }
        }
        Ok(())
    }
}

/// A broken rule of a manifest: the field and what is wrong with it.
type Bad = (String, String);

/// The broken rule of `field`.
fn bad(field: impl Into<String>, message: String) -> Result<(), Bad> {
    Err((field.into(), message))
}
