//! The data–model contract: how a dataset's names join a model's, stated
//! and checked. Which model site each channel is compared with and which
//! degrees of freedom that site reads ([`sites`]); which mass each
//! manifest segment sets, the value of every mass and where it came from
//! ([`masses`]); whether a channel matches another site clearly better with
//! the published parameters ([`placement`]). Every report that compares
//! data with a model carries a [`Contract`]; what looks wrong is a warning
//! that names the fix.

pub mod masses;
pub mod placement;
pub mod roads;
pub mod sites;

pub use placement::Placement;
pub use sites::{Join, SiteMap, SiteUse};

use crate::dataset::{Manifest, Subject};
use crate::model::effects::{augment, Effect};
use crate::model::library::{self, MassSource, MassUse};
use crate::model::{Model, ModelError};
use crate::targets::{TargetStore, TargetView};
use serde::Serialize;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use thiserror::Error;

/// A `--sites` map that cannot join this dataset to this model.
#[derive(Debug, Error)]
pub enum ContractError {
    /// Not `NAME=SITE`.
    #[error("--sites `{0}`: expected NAME=SITE (a dataset channel or segment, a model site)")]
    Syntax(String),
    /// A name given twice.
    #[error("--sites names `{0}` twice")]
    Twice(String),
    /// The input channel mapped.
    #[error("--sites `{0}`: that is the dataset's input channel, which drives the model and is compared with nothing")]
    Input(String),
    /// A name the dataset does not have.
    #[error("--sites `{name}`: the dataset has no output channel or segments_kg entry of that name (channels: {channels}; segments: {segments})")]
    UnknownName {
        /// The name.
        name: String,
        /// The dataset's output channels.
        channels: String,
        /// The dataset's segment names.
        segments: String,
    },
    /// A target the model does not have.
    #[error("--sites {name}={site}: model {model} has no site `{site}` (its sites: {sites})")]
    UnknownSite {
        /// The dataset's name.
        name: String,
        /// The target given.
        site: String,
        /// The model.
        model: String,
        /// Its sites.
        sites: String,
    },
    /// Two names joined to one site.
    #[error("--sites: `{a}` and `{b}` would both be compared with model site `{site}`")]
    Collision {
        /// One name.
        a: String,
        /// The other.
        b: String,
        /// The site both land on.
        site: String,
    },
    /// The model could not be built.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The published model could not be simulated for the placement hint.
    #[error("placement hint: {0}")]
    Simulation(String),
}

/// How the data were joined to the model.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DataModel {
    /// The `--sites` map given (empty: every name its own).
    pub sites_given: SiteMap,
    /// Per output channel: the model site and dofs it is compared with.
    pub sites: Vec<SiteUse>,
    /// The model's masses for the population's mean subject, with where
    /// each value came from.
    pub masses: Vec<MassUse>,
    /// Per compared channel, the published model's agreement at every
    /// site (empty when not computed).
    pub placement: Vec<Placement>,
    /// The `--sites` the placement hint suggests, if any.
    pub suggested_sites: Option<SiteMap>,
    /// How continuous runs were grouped into roads (`None`: transient).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roads: Option<roads::RoadGrouping>,
}

/// A report's data–model contract and its warnings.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Contract {
    /// How the data were joined to the model.
    pub data_model: DataModel,
    /// What looks wrong, each with its fix.
    pub warnings: Vec<String>,
}

/// The model `name` with `effects`, as published (sites), and without
/// them (masses).
fn models(name: &str, effects: &[Effect]) -> Result<(Model, Model), ModelError> {
    let base = library::by_name(name, None)?;
    let mut full = base.clone();
    for &e in effects {
        full = augment(&full, e)?;
    }
    Ok((base, full))
}

/// The subjects of `manifest` with their segments renamed by `map` onto
/// the masses of `base`.
fn renamed_subjects(manifest: &Manifest, map: &SiteMap, base: &Model) -> Vec<Subject> {
    manifest
        .subjects
        .iter()
        .map(|s| Subject {
            segments_kg: s.segments_kg.as_ref().map(|seg| {
                seg.iter()
                    .map(|(k, v)| (map.segment(k, base), *v))
                    .collect()
            }),
            ..s.clone()
        })
        .collect()
}

impl Contract {
    /// Checks `map` against `manifest` and model `name` with `effects`,
    /// and states the join: sites per channel, masses, their warnings
    /// (no placement yet: [`Contract::place`]).
    pub fn new(
        map: &SiteMap,
        manifest: &Manifest,
        name: &str,
        effects: &[Effect],
    ) -> Result<Self, ContractError> {
        let (base, full) = models(name, effects)?;
        let outputs: Vec<String> = manifest
            .channels
            .iter()
            .filter(|c| **c != manifest.input)
            .cloned()
            .collect();
        let segments: BTreeSet<String> = manifest
            .subjects
            .iter()
            .flat_map(|s| s.segments_kg.iter().flatten().map(|(k, _)| k.clone()))
            .collect();
        map.check(&manifest.input, &outputs, &segments, &full)?;
        let subjects = renamed_subjects(manifest, map, &base);
        let warnings = masses::check(name, &subjects)?;
        Ok(Contract {
            data_model: DataModel {
                sites_given: map.clone(),
                sites: map.uses(&outputs, &full),
                masses: masses::population_masses(name, &subjects)?,
                placement: Vec::new(),
                suggested_sites: None,
                roads: None,
            },
            warnings,
        })
    }

    /// States how `manifest`'s runs were grouped into roads, with a
    /// warning when no grouping was found.
    pub fn with_roads(&mut self, manifest: &Manifest) {
        let g = roads::RoadGrouping::of(manifest);
        self.warnings.extend(g.warning());
        self.data_model.roads = Some(g);
    }

    /// Adds the placement hint on target `target` of `view` (renamed by
    /// [`rename_store`]) with `model` at its published parameters: where a
    /// channel matches another site clearly better, a warning and the
    /// `--sites` to try.
    pub fn place(
        &mut self,
        model: &Model,
        view: &TargetView,
        target: usize,
    ) -> Result<(), ContractError> {
        let dm = &mut self.data_model;
        let mut outputs = Vec::with_capacity(dm.sites.len());
        for u in &dm.sites {
            let name = u.site.clone().unwrap_or_else(|| u.channel.clone());
            let c = view
                .require_channel(&name)
                .map_err(|e| ContractError::Simulation(e.to_string()))?;
            outputs.push(
                view.output(target, c)
                    .map_err(|e| ContractError::Simulation(e.to_string()))?,
            );
        }
        let input = view
            .input(target)
            .map_err(|e| ContractError::Simulation(e.to_string()))?;
        dm.placement = placement::placement(model, view.index.fs_hz, input, &dm.sites, &outputs)?;
        let mut suggested = dm.sites_given.clone();
        for p in &dm.placement {
            let Some(better) = &p.better_site else {
                continue;
            };
            let text = match &p.compared_with {
                Some(site) => format!(
                    "channel `{}` is compared with model site {site} (PCC {:.3} with the published parameters), \
                     but matches site {better} clearly better ({:.3}): if the sensor sat there, rerun with --sites {}={better}",
                    p.channel, p.pcc.get(site).copied().unwrap_or(f64::NAN), p.pcc[better], p.channel
                ),
                None => format!(
                    "channel `{}` is no site of model {} and is not compared, but matches site {better} \
                     ({:.3} with the published parameters): to compare it there, --sites {}={better}",
                    p.channel, model.name, p.pcc[better], p.channel
                ),
            };
            self.warnings.push(text);
            suggested.0.insert(p.channel.clone(), better.clone());
        }
        if suggested != dm.sites_given {
            self.warnings
                .push(format!("placement hint: rerun with --sites {suggested}"));
            dm.suggested_sites = Some(suggested);
        }
        Ok(())
    }

    /// The contract as lines of a table.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let dm = &self.data_model;
        let _ = writeln!(s, "data and model:");
        for (i, u) in dm.sites.iter().enumerate() {
            let how = match u.by {
                Join::ByName => "by name",
                Join::BySites => "by --sites",
                Join::NotCompared => "not compared: no such model site",
            };
            let site = match &u.site {
                Some(site) => format!("site {site} (dof {})", u.dofs.join(" + ")),
                None => "-".into(),
            };
            let pcc = dm
                .placement
                .get(i)
                .and_then(|p| p.compared_with.as_ref().and_then(|c| p.pcc.get(c)))
                .map_or_else(String::new, |r| format!("; published-parameter PCC {r:.3}"));
            let _ = writeln!(s, "  channel {:<14} -> {site}, {how}{pcc}", u.channel);
        }
        let masses: Vec<String> = dm
            .masses
            .iter()
            .map(|m| {
                let from = match &m.source {
                    MassSource::Published => "published".to_string(),
                    MassSource::Scaled {
                        reference_kg,
                        body_kg,
                        ..
                    } => format!("scaled {body_kg:.1}/{reference_kg:.1} kg"),
                    MassSource::Winter { fraction } => {
                        format!("Winter {:.1} % of body mass", 100.0 * fraction)
                    }
                    MassSource::Segment { name, .. } => format!("segments_kg.{name}"),
                };
                format!("{} {:.3} kg ({from})", m.mass, m.kg)
            })
            .collect();
        let _ = writeln!(s, "  masses: {}", masses.join(", "));
        if let Some(r) = &dm.roads {
            let _ = writeln!(
                s,
                "  roads: {}",
                r.source.as_deref().unwrap_or("none found: one road")
            );
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        s
    }
}

/// Renames `store`'s channels and segments by `map` onto model `name`'s
/// sites and masses.
pub fn rename_store(
    store: &mut TargetStore,
    map: &SiteMap,
    name: &str,
) -> Result<(), ContractError> {
    let base = library::by_name(name, None)?;
    store.rename(|c| map.channel(c), |s| map.segment(s, &base));
    Ok(())
}

/// Renames `manifest`'s output channels and segments by `map` onto model
/// `name`'s sites and masses, for analyses that read the dataset itself
/// (the trials' series stay as read, by position).
pub fn rename_manifest(
    manifest: &mut Manifest,
    map: &SiteMap,
    name: &str,
) -> Result<(), ContractError> {
    let base = library::by_name(name, None)?;
    let input = manifest.input.clone();
    for c in &mut manifest.channels {
        if *c != input {
            *c = map.channel(c);
        }
    }
    manifest.subjects = renamed_subjects(manifest, map, &base);
    Ok(())
}
