//! Another lab's layout of a session: what the format allows but the
//! project's own sessions do not do — the lab's names for the model's
//! masses (so a channel called `lower_torso` may record the mass the
//! model calls `pelvis`, and `segments_kg` may carry names the model
//! lacks), the runs' roads under another field, and records the lab's
//! acquisition already low-passed (stated in the manifest's `filtered`).
//! The physics is the same; only what the dataset says and holds moves.

use biodyn::contract::roads::in_range;
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;

/// Where a ride's manifest says which road each run was on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum RoadField {
    /// `excitation.iso8608_class_by_trial`, trial ranges to classes (the
    /// project's own).
    #[default]
    Ranges,
    /// A `road` field on every trial entry.
    PerTrial,
    /// Fields of another lab's own: `excitation.road_of_trial` (trial
    /// number to road id) and `road_class_of_road` (road id to class).
    OtherLab,
}

/// A lab's layout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Layout {
    /// The lab's name for a model site or mass (model name → lab name);
    /// names it does not list are the model's.
    pub names: BTreeMap<String, String>,
    /// Where the runs' roads are stated.
    pub roads: RoadField,
    /// A zero-phase 2nd-order Butterworth low-pass at this cut-off (Hz)
    /// applied to every recorded channel by the lab's acquisition.
    pub prefilter_hz: Option<f64>,
}

impl Layout {
    /// Parses `MODEL=LAB[,…]` into [`Layout::names`].
    pub fn parse_names(text: &str) -> Result<BTreeMap<String, String>, String> {
        text.split(',')
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(|p| match p.split_once('=') {
                Some((a, b)) if !a.trim().is_empty() && !b.trim().is_empty() => {
                    Ok((a.trim().to_string(), b.trim().to_string()))
                }
                _ => Err(format!("`{p}`: expected MODEL_SITE=LAB_NAME")),
            })
            .collect()
    }

    /// The model site a channel the lab calls `channel` records: the site
    /// the lab gives that name, else the site of that name.
    pub fn site_of<'a>(&'a self, channel: &'a str) -> &'a str {
        self.names
            .iter()
            .find(|(_, lab)| lab.as_str() == channel)
            .map_or(channel, |(site, _)| site.as_str())
    }

    /// The lab's name of model mass `mass`.
    pub fn name_of<'a>(&'a self, mass: &'a str) -> &'a str {
        self.names.get(mass).map_or(mass, String::as_str)
    }

    /// Restates the roads of `excitation` (a ride's `iso8608_class_by_trial`)
    /// as this layout says; returns each trial's road for [`RoadField::PerTrial`].
    pub fn roads(
        &self,
        excitation: &mut Map<String, Value>,
        trials: &[u32],
    ) -> BTreeMap<u32, String> {
        let Some(Value::Object(ranges)) = excitation.get("iso8608_class_by_trial").cloned() else {
            return BTreeMap::new();
        };
        let class_of = |t: u32| {
            ranges.iter().find_map(|(range, v)| {
                in_range(range, t)?.then(|| v.as_str().unwrap_or("").to_string())
            })
        };
        match self.roads {
            RoadField::Ranges => BTreeMap::new(),
            RoadField::PerTrial => {
                excitation.remove("iso8608_class_by_trial");
                trials
                    .iter()
                    .filter_map(|&t| Some((t, class_of(t)?)))
                    .collect()
            }
            RoadField::OtherLab => {
                excitation.remove("iso8608_class_by_trial");
                let mut of_trial = Map::new();
                let mut class_of_road = Map::new();
                for &t in trials {
                    if let Some(c) = class_of(t) {
                        let road = format!("road-{c}");
                        of_trial.insert(t.to_string(), json!(road));
                        class_of_road.insert(road, json!(c));
                    }
                }
                excitation.insert("road_of_trial".into(), Value::Object(of_trial));
                excitation.insert("road_class_of_road".into(), Value::Object(class_of_road));
                BTreeMap::new()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_move_channels_and_segments_and_roads_move_field() {
        let names = Layout::parse_names("pelvis=lower_torso, lower_torso=abdomen").unwrap();
        let l = Layout {
            names,
            roads: RoadField::PerTrial,
            prefilter_hz: None,
        };
        assert_eq!(l.site_of("lower_torso"), "pelvis");
        assert_eq!(l.site_of("head"), "head");
        assert_eq!(l.name_of("lower_torso"), "abdomen");
        assert!(Layout::parse_names("pelvis").is_err());
        let mut exc = Map::new();
        exc.insert(
            "iso8608_class_by_trial".into(),
            json!({"1-3": "C", "4-6": "B"}),
        );
        let per = l.roads(&mut exc, &[1, 4, 7]);
        assert_eq!(per, BTreeMap::from([(1, "C".into()), (4, "B".into())]));
        assert!(!exc.contains_key("iso8608_class_by_trial"));
    }
}
