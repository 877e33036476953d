//! Which runs form a road: read from the documented places, and said out
//! loud when none is found.

use crate::dataset::Manifest;
use serde::Serialize;
use std::collections::BTreeMap;

/// The `excitation` tables read, in order: trial ranges (`"1-3"`) to a
/// road or ISO 8608 class.
pub const RANGE_FIELDS: [&str; 2] = ["iso8608_class_by_trial", "road_by_trial"];

/// Whether trial number `trial` lies in `range`, a table key such as
/// `"1-3"` or `"4"` (`None`: not a range).
pub fn in_range(range: &str, trial: u32) -> Option<bool> {
    let (a, b) = range.split_once('-').unwrap_or((range, range));
    let (a, b) = (a.trim().parse::<u32>().ok()?, b.trim().parse::<u32>().ok()?);
    Some((a..=b).contains(&trial))
}

/// The road of a run when the manifest states none.
pub const ONE_ROAD: &str = "all";

/// How the runs were grouped into roads.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoadGrouping {
    /// Where the roads came from (`trials[].road`, `excitation.<field>`),
    /// or `None`: every run on one road, [`ONE_ROAD`].
    pub source: Option<String>,
    /// The `excitation` fields the manifest has (beside `kind`).
    pub excitation_fields: Vec<String>,
    /// Road per trial id `<subject>/<trial>`.
    #[serde(skip)]
    pub by_trial: BTreeMap<String, String>,
}

impl RoadGrouping {
    /// The roads of `manifest`'s runs: each trial's own `road` when every
    /// trial has one, else the first table of [`RANGE_FIELDS`], else one
    /// road.
    pub fn of(manifest: &Manifest) -> Self {
        let id = |t: &crate::dataset::TrialEntry| format!("{}/{}", t.subject, t.trial);
        let excitation_fields = manifest.excitation.fields.keys().cloned().collect();
        if manifest.trials.iter().all(|t| t.road.is_some()) {
            return RoadGrouping {
                source: Some("trials[].road".into()),
                excitation_fields,
                by_trial: manifest
                    .trials
                    .iter()
                    .map(|t| (id(t), t.road.clone().unwrap_or_default()))
                    .collect(),
            };
        }
        let table = RANGE_FIELDS.iter().find_map(|k| {
            manifest
                .excitation
                .fields
                .get(*k)
                .and_then(|v| v.as_object())
                .map(|t| (*k, t))
        });
        let by_trial = manifest
            .trials
            .iter()
            .map(|t| {
                let road = table
                    .and_then(|(_, tab)| {
                        tab.iter().find_map(|(range, v)| {
                            in_range(range, t.trial)?
                                .then(|| v.as_str().map_or_else(|| v.to_string(), str::to_string))
                        })
                    })
                    .unwrap_or_else(|| ONE_ROAD.to_string());
                (id(t), road)
            })
            .collect();
        RoadGrouping {
            source: table.map(|(k, _)| format!("excitation.{k}")),
            excitation_fields,
            by_trial,
        }
    }

    /// The warning when no grouping was found, naming the fields seen.
    pub fn warning(&self) -> Option<String> {
        self.source.is_none().then(|| {
            format!(
                "no road grouping found: every run was treated as one road `{ONE_ROAD}` \
                 (excitation fields seen: {}); state each run's road as a `road` field of its \
                 trial entry, or as excitation.{} (trial ranges such as \"1-3\" to a road)",
                if self.excitation_fields.is_empty() {
                    "none".to_string()
                } else {
                    self.excitation_fields.join(", ")
                },
                RANGE_FIELDS.join(" or excitation.")
            )
        })
    }
}
