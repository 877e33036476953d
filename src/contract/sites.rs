//! `--sites`: which model site each of a dataset's names stands for. A
//! channel is compared with the model site of its name unless the map says
//! otherwise; a `segments_kg` entry sets the model mass of its name, or the
//! mass a site of that name reads alone.

use super::ContractError;
use crate::model::{Coef, Model};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::str::FromStr;

/// Dataset names (channels and `segments_kg` keys) mapped onto model
/// sites or masses: `lower_torso=pelvis,abdomen=lower_torso`. Names it
/// does not list keep their own.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SiteMap(pub BTreeMap<String, String>);

impl FromStr for SiteMap {
    type Err = ContractError;

    /// Parses `NAME=SITE[,NAME=SITE…]` (an empty text is the empty map).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut map = BTreeMap::new();
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let bad = || ContractError::Syntax(pair.to_string());
            let (name, site) = pair.split_once('=').ok_or_else(bad)?;
            let (name, site) = (name.trim(), site.trim());
            if name.is_empty() || site.is_empty() {
                return Err(bad());
            }
            if map.insert(name.to_string(), site.to_string()).is_some() {
                return Err(ContractError::Twice(name.to_string()));
            }
        }
        Ok(SiteMap(map))
    }
}

impl fmt::Display for SiteMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pairs: Vec<String> = self.0.iter().map(|(a, b)| format!("{a}={b}")).collect();
        f.write_str(&pairs.join(","))
    }
}

/// How a channel came to be compared with a site.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Join {
    /// The model has a site of the channel's name.
    ByName,
    /// `--sites` said so.
    BySites,
    /// The model has no such site: the channel is not compared.
    NotCompared,
}

/// One output channel of the dataset and what it is compared with.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SiteUse {
    /// The dataset's name of the channel.
    pub channel: String,
    /// The model site it is compared with (`None`: not compared).
    pub site: Option<String>,
    /// The degrees of freedom that site reads.
    pub dofs: Vec<String>,
    /// Why.
    pub by: Join,
}

impl SiteMap {
    /// Whether the map is empty (every name keeps its own).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The model site a channel called `name` is compared with.
    pub fn channel(&self, name: &str) -> String {
        self.0
            .get(name)
            .cloned()
            .unwrap_or_else(|| name.to_string())
    }

    /// The model mass a `segments_kg` entry called `name` sets: its own
    /// name, or the one the map gives it, resolved to the degree of freedom
    /// when that names a site that reads one alone. (An unmapped name is
    /// never resolved through a site: a site of a larger model may read a
    /// small part of the body a lab's segment of that name weighs.)
    pub fn segment(&self, name: &str, model: &Model) -> String {
        let Some(to) = self.0.get(name).cloned() else {
            return name.to_string();
        };
        if model.dof_index(&to).is_some() {
            return to;
        }
        match model.sites.iter().find(|s| s.name == to) {
            Some(site) => match site.terms.as_slice() {
                [(dof, Coef::Const(w))] if *w == 1.0 => model.dofs[*dof].name.clone(),
                _ => to,
            },
            None => to,
        }
    }

    /// Checks the map against a dataset (its `input` channel, its output
    /// `channels` and its `segments` names) and a model: every name is the
    /// dataset's, never the input; every target is a site or mass of the
    /// model; no two channels (or segments) land on one site (or mass).
    pub fn check(
        &self,
        input: &str,
        channels: &[String],
        segments: &BTreeSet<String>,
        model: &Model,
    ) -> Result<(), ContractError> {
        for (name, to) in &self.0 {
            if name == input {
                return Err(ContractError::Input(name.clone()));
            }
            let is_channel = channels.contains(name);
            if !is_channel && !segments.contains(name) {
                return Err(ContractError::UnknownName {
                    name: name.clone(),
                    channels: channels.join(", "),
                    segments: segments.iter().cloned().collect::<Vec<_>>().join(", "),
                });
            }
            let known = model.site_index(to).is_ok() || model.dof_index(to).is_some();
            if !known || (is_channel && model.site_index(to).is_err()) {
                return Err(ContractError::UnknownSite {
                    name: name.clone(),
                    site: to.clone(),
                    model: model.name.clone(),
                    sites: model.site_names().join(", "),
                });
            }
        }
        let mut seen: BTreeMap<String, &str> = BTreeMap::new();
        for c in channels {
            if let Some(other) = seen.insert(self.channel(c), c) {
                return Err(ContractError::Collision {
                    a: other.to_string(),
                    b: c.clone(),
                    site: self.channel(c),
                });
            }
        }
        let mut seen: BTreeMap<String, &str> = BTreeMap::new();
        for s in segments {
            if let Some(other) = seen.insert(self.segment(s, model), s) {
                return Err(ContractError::Collision {
                    a: other.to_string(),
                    b: s.clone(),
                    site: self.segment(s, model),
                });
            }
        }
        Ok(())
    }

    /// What each output channel (dataset names) is compared with.
    pub fn uses(&self, channels: &[String], model: &Model) -> Vec<SiteUse> {
        channels
            .iter()
            .map(|c| {
                let to = self.channel(c);
                match model.sites.iter().find(|s| s.name == to) {
                    Some(site) => SiteUse {
                        channel: c.clone(),
                        site: Some(to),
                        dofs: site
                            .terms
                            .iter()
                            .map(|(d, _)| model.dofs[*d].name.clone())
                            .collect(),
                        by: if self.0.contains_key(c) {
                            Join::BySites
                        } else {
                            Join::ByName
                        },
                    },
                    None => SiteUse {
                        channel: c.clone(),
                        site: None,
                        dofs: Vec::new(),
                        by: Join::NotCompared,
                    },
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::library::by_name;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn parses_and_prints_pairs_and_refuses_malformed_ones() {
        let m: SiteMap = "lower_torso=pelvis, abdomen=lower_torso".parse().unwrap();
        assert_eq!(m.to_string(), "abdomen=lower_torso,lower_torso=pelvis");
        assert_eq!(m.channel("lower_torso"), "pelvis");
        assert_eq!(m.channel("head"), "head");
        assert!("".parse::<SiteMap>().unwrap().is_empty());
        for bad in ["pelvis", "=head", "a=", "a=b,a=c"] {
            assert!(bad.parse::<SiteMap>().is_err(), "{bad}");
        }
    }

    #[test]
    fn checks_names_targets_and_collisions() {
        let model = by_name("boileau-rakheja-4dof", None).unwrap();
        let channels = names(&["lower_torso", "upper_torso", "head"]);
        let segments: BTreeSet<String> = names(&["abdomen", "lower_torso"]).into_iter().collect();
        let ok = |t: &str| {
            t.parse::<SiteMap>()
                .unwrap()
                .check("seat", &channels, &segments, &model)
        };
        ok("lower_torso=pelvis,abdomen=lower_torso").unwrap();
        // A swap is one simultaneous renaming.
        ok("lower_torso=head,head=lower_torso").unwrap();
        let e = ok("seat=pelvis").unwrap_err().to_string();
        assert!(e.contains("input"), "{e}");
        let e = ok("chest=head").unwrap_err().to_string();
        assert!(
            e.contains("chest") && e.contains("lower_torso, upper_torso, head"),
            "{e}"
        );
        let e = ok("head=neck").unwrap_err().to_string();
        assert!(e.contains("neck") && e.contains("pelvis"), "{e}");
        let e = ok("lower_torso=head").unwrap_err().to_string();
        assert!(e.contains("lower_torso") && e.contains("head"), "{e}");
    }

    #[test]
    fn a_segment_mapped_onto_a_site_of_one_dof_sets_that_dofs_mass() {
        let q = by_name("qassem-11dof", None).unwrap();
        let none = SiteMap::default();
        // Unmapped: its own name, even where a site has it.
        assert_eq!(none.segment("pelvis", &q), "pelvis");
        assert_eq!(none.segment("z6", &q), "z6");
        let m: SiteMap = "hips=pelvis".parse().unwrap();
        assert_eq!(m.segment("hips", &q), "z1");
        let uses = m.uses(&names(&["hips", "floor"]), &q);
        assert_eq!(uses[0].site.as_deref(), Some("pelvis"));
        assert_eq!(uses[0].dofs, vec!["z1".to_string()]);
        assert_eq!(uses[0].by, Join::BySites);
        assert_eq!(uses[1].by, Join::NotCompared);
    }
}
