//! A fit as its caller asks for it, and the plan that request becomes once
//! checked against the data (settings apart from the data, checked once,
//! as linfa's `Params::check()`): the model, its free parameters, the
//! channels scored with their weights and the criterion. Every value is
//! typed where it enters (`FromStr`); every mismatch with the model or the
//! dataset is a [`RequestError`] that names it.

use super::job::ModelSpec;
use super::objective::{Criterion, Objective};
use super::search::{FitOptions, FitPlan};
use super::trials::{self, MultiStartOptions, TrialPlan};
use super::FitError;
use crate::targets::{TargetKind, TargetView};
use std::str::FromStr;
use thiserror::Error;

/// A request that does not fit the model or the dataset.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RequestError {
    /// No weight given and none of the model's sites is measured.
    #[error("model {model} has none of its sites {sites:?} among the dataset's output channels {channels:?}")]
    NoSiteMeasured {
        /// The model's name.
        model: String,
        /// Its sites.
        sites: Vec<String>,
        /// The dataset's output channels.
        channels: Vec<String>,
    },
    /// A weighted channel that is no site of the model.
    #[error("model {model} has no site `{site}` (its sites are {sites:?})")]
    NoSite {
        /// The model's name.
        model: String,
        /// The channel asked for.
        site: String,
        /// The model's sites.
        sites: Vec<String>,
    },
    /// A weighted channel that the dataset does not measure.
    #[error("the dataset has no output channel `{channel}` (it has {channels:?})")]
    NoChannel {
        /// The channel asked for.
        channel: String,
        /// The dataset's output channels.
        channels: Vec<String>,
    },
    /// The dataset gave no population average (a fit of averages needs one).
    #[error("the dataset gave no population average")]
    NoPopulation,
    /// The dataset gave no trial (a trial-by-trial fit needs one).
    #[error("the dataset gave no trial")]
    NoTrial,
}

/// A name of a model's parameter or body site as the caller spells it: a
/// word without spaces, `=` or `,` (whether the model has it is checked
/// against the model, [`FitRequest::check`]).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Name(String);

impl Name {
    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for Name {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl FromStr for Name {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s.is_empty() || s.contains(|c: char| c.is_whitespace() || c == '=' || c == ',') {
            return Err(format!(
                "`{s}` is not a name (a word without spaces, `=` or `,`)"
            ));
        }
        Ok(Name(s.to_string()))
    }
}

/// A channel scored with its weight, `channel=weight`.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelWeight {
    /// The channel (a site of the model the dataset measures).
    pub channel: Name,
    /// Its weight in the objective.
    pub weight: f64,
}

impl FromStr for ChannelWeight {
    type Err = String;

    fn from_str(w: &str) -> Result<Self, String> {
        let Some((c, v)) = w.split_once('=') else {
            return Err(format!("{w}: expected channel=weight"));
        };
        let Ok(weight) = v.parse::<f64>() else {
            return Err(format!("{w}: the weight is not a number"));
        };
        Ok(ChannelWeight {
            channel: c.parse()?,
            weight,
        })
    }
}

/// What a caller asks to fit, before it meets the data.
#[derive(Clone, Debug, PartialEq)]
pub struct FitRequest {
    /// The model.
    pub model: ModelSpec,
    /// The free parameters; empty: the model's own (its stiffness and damping).
    pub free: Vec<Name>,
    /// The channels scored; empty: every site of the model the data measure, weight 1.
    pub weights: Vec<ChannelWeight>,
    /// The criterion maximised.
    pub criterion: Criterion,
}

/// A request checked against the data: the model, its free parameters
/// with their defaults (the model's built for the target checked on) and
/// the objective.
#[derive(Clone, Debug, PartialEq)]
pub struct Checked {
    /// The model.
    pub model: ModelSpec,
    /// Names of the free parameters.
    pub free: Vec<String>,
    /// Their defaults.
    pub defaults: Vec<f64>,
    /// The objective.
    pub objective: Objective,
}

impl FitRequest {
    /// The request against the model built for `target` of `view`: every
    /// free parameter the model's, every weighted channel a site of the
    /// model that the dataset measures.
    pub fn check(&self, view: &TargetView, target: usize) -> Result<Checked, FitError> {
        let model = self.model.build(view, target)?;
        let free: Vec<String> = if self.free.is_empty() {
            let free = model.free_indices();
            free.iter().map(|&i| model.params[i].name.clone()).collect()
        } else {
            self.free.iter().map(|n| n.0.clone()).collect()
        };
        let defaults = free
            .iter()
            .map(|n| Ok(model.params[model.param_index(n)?].value))
            .collect::<Result<Vec<f64>, crate::model::ModelError>>()?;
        let channels = &view.index.channels;
        let weights: Vec<(String, f64)> = if self.weights.is_empty() {
            let measured = channels.iter().filter(|c| model.site_index(c).is_ok());
            measured.map(|c| (c.clone(), 1.0)).collect()
        } else {
            let given = self.weights.iter();
            given.map(|w| (w.channel.0.clone(), w.weight)).collect()
        };
        let sites = || model.site_names().into_iter().map(String::from).collect();
        if weights.is_empty() {
            return Err(RequestError::NoSiteMeasured {
                model: self.model.name.clone(),
                sites: sites(),
                channels: channels.clone(),
            }
            .into());
        }
        for (c, _) in &weights {
            if model.site_index(c).is_err() {
                let (model, site) = (self.model.name.clone(), c.clone());
                return Err(RequestError::NoSite {
                    model,
                    site,
                    sites: sites(),
                }
                .into());
            }
            if view.channel(c).is_none() {
                let (channel, channels) = (c.clone(), channels.clone());
                return Err(RequestError::NoChannel { channel, channels }.into());
            }
        }
        Ok(Checked {
            model: self.model.clone(),
            free,
            defaults,
            objective: Objective {
                criterion: self.criterion,
                weights,
            },
        })
    }

    /// The plan of a fit of averages: the population's and the subjects'
    /// targets, the request checked on the population's model.
    pub fn averages(&self, view: &TargetView, options: FitOptions) -> Result<FitPlan, FitError> {
        let metas = &view.index.targets;
        let targets: Vec<usize> = (0..metas.len())
            .filter(|&t| metas[t].kind != TargetKind::Trial)
            .collect();
        let population = targets
            .iter()
            .copied()
            .find(|&t| metas[t].kind == TargetKind::Population)
            .ok_or(RequestError::NoPopulation)?;
        let c = self.check(view, population)?;
        Ok(FitPlan {
            model: c.model,
            free: c.free,
            defaults: c.defaults,
            targets,
            objective: c.objective,
            options,
        })
    }

    /// The plan of a trial-by-trial fit: each subject's trials together,
    /// the request checked on the first trial's model.
    pub fn trials(
        &self,
        view: &TargetView,
        options: MultiStartOptions,
    ) -> Result<TrialPlan, FitError> {
        let groups = trials::subject_groups(view);
        let first = groups
            .first()
            .and_then(|g| g.targets.first().copied())
            .ok_or(RequestError::NoTrial)?;
        let c = self.check(view, first)?;
        Ok(TrialPlan {
            model: c.model,
            free: c.free,
            defaults: c.defaults,
            groups,
            objective: c.objective,
            options,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typed_values_parse_as_the_command_line_spells_them() {
        assert_eq!("pcc".parse::<Criterion>(), Ok(Criterion::Pcc));
        assert_eq!("rmsd".parse::<Criterion>(), Ok(Criterion::Rmsd));
        assert!("max"
            .parse::<Criterion>()
            .unwrap_err()
            .contains("pcc or rmsd"));
        let w: ChannelWeight = "head=0.5".parse().unwrap();
        assert_eq!((w.channel.as_str(), w.weight), ("head", 0.5));
        assert!("head"
            .parse::<ChannelWeight>()
            .unwrap_err()
            .contains("channel=weight"));
        assert!("head=x"
            .parse::<ChannelWeight>()
            .unwrap_err()
            .contains("not a number"));
        assert!("".parse::<Name>().is_err());
        assert!("k head".parse::<Name>().is_err());
    }
}
