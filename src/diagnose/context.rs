//! The stage context both pipelines pass from stage to stage: the data's
//! view, the base model's plan (model, scored channels, objective, free
//! parameters), the options, the backend every fit runs on, the progress
//! notes and the evaluations spent; with the helpers every stage uses.

use super::candidates;
use super::error::DiagnoseError;
use super::options::DiagnoseOptions;
use super::report::Uncertain;
use super::stats;
use crate::fit::identifiability::log_jacobian;
use crate::fit::{Criterion, ModelSpec, Objective, PolishJob, TargetView};
use crate::model::effects::Effect;
use crate::work::{self, Backend, Item};
use std::collections::BTreeMap;

/// What every stage shares.
pub struct Context<'a> {
    /// The targets (design order).
    pub view: TargetView<'a>,
    /// The diagnosis's settings.
    pub opts: &'a DiagnoseOptions,
    /// The base model.
    pub spec: ModelSpec,
    /// Design channel indices the model has a site for.
    pub scored: Vec<usize>,
    /// Their names.
    pub sites: Vec<String>,
    /// The fits' objective (RMSD over the scored channels).
    pub objective: Objective,
    /// The base model's free parameters.
    pub free: Vec<String>,
    /// Their published values.
    pub defaults: Vec<f64>,
    /// Where every fit runs.
    pub exec: &'a mut dyn Backend,
    /// Notes each stage as it starts.
    pub progress: &'a mut dyn FnMut(&str),
    /// Model evaluations spent on fits so far.
    pub evaluations: u64,
}

impl<'a> Context<'a> {
    /// The scored channels (those the base model has a site for), the RMSD
    /// objective over them and the base model's free parameters.
    /// `channels`: the design's output channels; `first`: a target to build
    /// the model for.
    pub fn new(
        channels: &[String],
        first: usize,
        view: TargetView<'a>,
        opts: &'a DiagnoseOptions,
        exec: &'a mut dyn Backend,
        progress: &'a mut dyn FnMut(&str),
    ) -> Result<Self, DiagnoseError> {
        let spec = ModelSpec::named(&opts.model);
        let base = spec.build(&view, first)?;
        let scored: Vec<usize> = (0..channels.len())
            .filter(|&c| base.site_index(&channels[c]).is_ok())
            .collect();
        if scored.is_empty() {
            return Err(DiagnoseError::Design(format!(
                "model `{}` has no site among the channels {:?}",
                opts.model, channels
            )));
        }
        let sites: Vec<String> = scored.iter().map(|&c| channels[c].clone()).collect();
        let objective = Objective {
            criterion: Criterion::Rmsd,
            weights: sites.iter().map(|c| (c.clone(), 1.0)).collect(),
        };
        let free = base
            .free_indices()
            .iter()
            .map(|&i| base.params[i].name.clone())
            .collect();
        let defaults = base
            .free_indices()
            .iter()
            .map(|&i| base.params[i].value)
            .collect();
        Ok(Context {
            view,
            opts,
            spec,
            scored,
            sites,
            objective,
            free,
            defaults,
            exec,
            progress,
            evaluations: 0,
        })
    }

    /// Notes that `stage` starts.
    pub fn note(&mut self, stage: &str) {
        (self.progress)(stage);
    }

    /// Runs `items` on the backend.
    pub fn run<I: Item>(&mut self, items: &[I]) -> Result<Vec<I::Output>, DiagnoseError>
    where
        DiagnoseError: From<I::Error>,
    {
        Ok(work::run(&mut *self.exec, items)?)
    }

    /// Predicted outputs `[channel][sample]` at the scored sites of `spec`
    /// for `target` with the parameters `free` set to `values`.
    pub fn predict(
        &self,
        spec: &ModelSpec,
        target: usize,
        free: &[String],
        values: &[f64],
    ) -> Result<Vec<Vec<f64>>, DiagnoseError> {
        let view = &self.view;
        let mut m = spec.build(view, target)?;
        for (n, v) in free.iter().zip(values) {
            m.set_param(n, *v)?;
        }
        let r = crate::sim::simulate(&m, view.index.fs_hz, view.input(target)?)?;
        self.sites
            .iter()
            .map(|s| {
                r.site(s)
                    .map(<[f64]>::to_vec)
                    .ok_or_else(|| DiagnoseError::Design(format!("model has no site `{s}`")))
            })
            .collect()
    }

    /// `∂ prediction / ∂ ln θ_p` of the base model on `target` at `opt`,
    /// `[p][k][sample]` (k: position among the scored channels), by
    /// [`log_jacobian`].
    pub fn log_sensitivities(
        &self,
        target: usize,
        opt: &[f64],
    ) -> Result<Vec<Vec<Vec<f64>>>, DiagnoseError> {
        log_jacobian(|v| self.predict(&self.spec, target, &self.free, v), opt)
    }

    /// The base model with `effects` added.
    pub fn with_effects(&self, effects: Vec<Effect>) -> ModelSpec {
        ModelSpec {
            effects,
            ..self.spec.clone()
        }
    }

    /// Polish iterations for `model`: the linear or the nonlinear budget,
    /// by whether the lane recurrence simulates it.
    pub fn polish_iters(&self, model: &crate::model::Model) -> u64 {
        if model.simulated_by_recurrence() {
            self.opts.linear_polish_iters
        } else {
            self.opts.nonlinear_polish_iters
        }
    }

    /// Bounds a span either side of `v`.
    pub fn span_bounds(&self, v: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let span = self.opts.base_fit.span;
        (
            v.iter().map(|x| x / span).collect(),
            v.iter().map(|x| x * span).collect(),
        )
    }

    /// A polish of the parameters `free` of `spec` on `target` from their
    /// values `start` within `(lower, upper)`, `max_iters` iterations, by
    /// the fits' objective.
    pub fn polish_job(
        &self,
        spec: ModelSpec,
        target: usize,
        (free, start): (Vec<String>, Vec<f64>),
        (lower, upper): (Vec<f64>, Vec<f64>),
        max_iters: u64,
    ) -> PolishJob {
        // Start strictly inside the bounds (the polish works in log space).
        let start = start
            .iter()
            .zip(lower.iter().zip(&upper))
            .map(|(s, (l, u))| s.clamp(*l, *u))
            .collect();
        PolishJob {
            model: spec,
            target,
            free,
            start,
            lower,
            upper,
            max_iters,
            objective: self.objective.clone(),
        }
    }

    /// The measured outputs of `target` on the scored channels.
    pub fn measured(&self, target: usize) -> Result<Vec<&'a [f64]>, DiagnoseError> {
        self.scored
            .iter()
            .map(|&c| Ok(self.view.output(target, c)?))
            .collect()
    }
}

/// A candidate's search form ([`candidates::search_form`]) as `set` entries.
pub fn search_set(e: Effect) -> Vec<(String, f64)> {
    candidates::search_form(e)
        .iter()
        .map(|&(n, v)| (n.to_string(), v))
        .collect()
}

fn uncertain(v: &[f64]) -> Uncertain {
    let (mean, sd) = stats::mean_sd(v);
    Uncertain {
        mean,
        sd,
        se: sd / (v.len() as f64).sqrt(),
    }
}

/// Each parameter `names[i]` across subjects (`values[subject][i]`).
pub fn across_subjects(names: &[String], values: &[Vec<f64>]) -> BTreeMap<String, Uncertain> {
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let v: Vec<f64> = values.iter().map(|b| b[i]).collect();
            (n.clone(), uncertain(&v))
        })
        .collect()
}
