//! Work items of the identification service: self-describing jobs that a
//! worker evaluates against the published targets, and their results.
//!
//! A job names the model (library name, effects, fixed overrides), the
//! target, the free parameters and either a block of parameter points
//! (grid search) or a local optimisation (polish); or, for an ARMAX order
//! search (seed 003), one candidate's orders, options and the trial targets
//! it is estimated on and scored on. It travels as JSON
//! (serde_json with exact float round trip), so a worker needs nothing
//! but the job and the targets.

use super::objective::{Objective, PointScore, Scorer};
use super::{FitError, TargetView};
use crate::armax::{self, ArmaxData, ArmaxError, ArmaxFit, ArmaxOptions, Orders};
use crate::dataset::Subject;
use crate::model::effects::{augment, Effect};
use crate::model::{library, Model};
use serde::{Deserialize, Serialize};

/// Which model to build, for any target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// A name of [`library::NAMES`].
    pub name: String,
    /// Effects added on top, by canonical name, in order.
    #[serde(default)]
    pub effects: Vec<String>,
    /// Parameters set to these values before fitting.
    #[serde(default)]
    pub set: Vec<(String, f64)>,
}

impl ModelSpec {
    /// A library model without effects.
    pub fn named(name: &str) -> Self {
        ModelSpec {
            name: name.to_string(),
            effects: Vec::new(),
            set: Vec::new(),
        }
    }

    /// Builds the model for target `target` (its body and segment masses).
    pub fn build(&self, view: &TargetView, target: usize) -> Result<Model, FitError> {
        let meta = view.meta(target)?;
        let subject = Subject {
            id: meta.id.clone(),
            mass_kg: meta.mass_kg,
            height_cm: None,
            age_years: None,
            segments_kg: Some(meta.segments_kg.clone()),
        };
        let mut model = library::by_name(&self.name, Some(&subject))?;
        for e in &self.effects {
            let effect: Effect = e
                .parse()
                .map_err(|e: crate::model::effects::UnknownEffect| FitError::Job(e.to_string()))?;
            model = augment(&model, effect)?;
        }
        for (name, v) in &self.set {
            model.set_param(name, *v)?;
        }
        Ok(model)
    }
}

/// A work item.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Job {
    /// Score every point of a block.
    Grid {
        /// The model.
        model: ModelSpec,
        /// Target index in the published store.
        target: usize,
        /// Names of the parameters the points give, in order.
        free: Vec<String>,
        /// The points (values of `free`).
        points: Vec<Vec<f64>>,
        /// What is scored.
        objective: Objective,
    },
    /// Maximise the objective from a start point with Nelder–Mead in
    /// log-parameter space, inside bounds.
    Polish {
        /// The model.
        model: ModelSpec,
        /// Target index.
        target: usize,
        /// Names of the free parameters.
        free: Vec<String>,
        /// Start point.
        start: Vec<f64>,
        /// Lower bounds (> 0).
        lower: Vec<f64>,
        /// Upper bounds.
        upper: Vec<f64>,
        /// Iteration limit.
        max_iters: u64,
        /// What is scored.
        objective: Objective,
    },
    /// Estimate one ARMAX candidate from the seat input to `output` of the
    /// `estimation` targets (separate experiments, never stitched), then
    /// score its one-step prediction loss on the `held_out` targets (if any).
    Armax {
        /// Output channel (e.g. `head`); the input is the targets' input.
        output: String,
        /// Target indices of the estimation trials, in order.
        estimation: Vec<usize>,
        /// Target indices of the validation trials (empty: none).
        held_out: Vec<usize>,
        /// The candidate's orders.
        orders: Orders,
        /// Estimation settings; `options.start` is the order search's
        /// common first predicted sample, so all candidates share samples.
        options: ArmaxOptions,
    },
}

/// The result of a [`Job`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JobResult {
    /// Scores in the order of the points.
    Grid(Vec<PointScore>),
    /// The polished optimum.
    Polish {
        /// Best point (values of `free`).
        best: Vec<f64>,
        /// Its scores.
        score: PointScore,
        /// Objective evaluations spent.
        evaluations: u64,
        /// Why the optimiser stopped.
        termination: String,
    },
    /// The estimated ARMAX candidate (with its held-out loss if asked). A
    /// simulation fit that is not finite (the simulation of an unstable
    /// `B/A` diverged) travels as `null` and arrives as NaN.
    Armax(#[serde(with = "armax_wire")] Box<ArmaxFit>),
}

impl JobResult {
    /// Number of model evaluations this result cost (Gauss–Newton
    /// iterations for an ARMAX fit).
    pub fn evaluations(&self) -> u64 {
        match self {
            JobResult::Grid(s) => s.len() as u64,
            JobResult::Polish { evaluations, .. } => *evaluations,
            JobResult::Armax(fit) => fit.iterations as u64,
        }
    }

    /// Checks that every number is finite and that a grid result has one
    /// score per point of `job`: what a coordinator must verify before
    /// folding a worker's answer into a report.
    pub fn validate(&self, job: &Job) -> Result<(), FitError> {
        let finite = |s: &PointScore| {
            s.objective.is_finite() && s.pcc.iter().chain(&s.rmsd).all(|v| v.is_finite())
        };
        match (self, job) {
            (JobResult::Grid(scores), Job::Grid { points, .. }) => {
                if scores.len() != points.len() {
                    return Err(FitError::Job(format!(
                        "grid result has {} scores for {} points",
                        scores.len(),
                        points.len()
                    )));
                }
                match scores.iter().position(|s| !finite(s)) {
                    Some(i) => Err(FitError::Job(format!("grid score {i} is not finite"))),
                    None => Ok(()),
                }
            }
            (JobResult::Polish { best, score, .. }, Job::Polish { free, .. }) => {
                if best.len() != free.len() || !best.iter().all(|v| v.is_finite()) || !finite(score)
                {
                    Err(FitError::Job(
                        "polish result is malformed or not finite".into(),
                    ))
                } else {
                    Ok(())
                }
            }
            (JobResult::Armax(fit), Job::Armax { orders, .. }) => {
                let finite = fit
                    .parameters
                    .iter()
                    .chain(&fit.std_errors)
                    .all(|v| v.is_finite())
                    && [fit.loss, fit.aic, fit.bic, fit.fpe]
                        .iter()
                        .all(|v| v.is_finite());
                if fit.orders != *orders || fit.parameters.len() != orders.parameters() || !finite {
                    Err(FitError::Job(format!(
                        "ARMAX result for orders {orders} is malformed or not finite"
                    )))
                } else {
                    Ok(())
                }
            }
            _ => Err(FitError::Job("result kind does not match the job".into())),
        }
    }
}

/// JSON has no infinities or NaN (serde_json writes `null` and cannot read
/// it back into an `f64`), but a diverging simulation fit is a legitimate
/// answer: the simulation fits travel beside the fit as options.
mod armax_wire {
    use crate::armax::ArmaxFit;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(fit: &ArmaxFit, s: S) -> Result<S::Ok, S::Error> {
        let simulation: Vec<Option<f64>> = fit
            .fit_percent_simulation
            .iter()
            .map(|v| v.is_finite().then_some(*v))
            .collect();
        let mut rest = fit.clone();
        rest.fit_percent_simulation.clear();
        (rest, simulation).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Box<ArmaxFit>, D::Error> {
        let (mut fit, simulation): (ArmaxFit, Vec<Option<f64>>) = Deserialize::deserialize(d)?;
        fit.fit_percent_simulation = simulation
            .into_iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect();
        Ok(Box::new(fit))
    }
}

/// Evaluates a job against the targets.
pub fn evaluate(job: &Job, view: &TargetView) -> Result<JobResult, FitError> {
    match job {
        Job::Grid {
            model,
            target,
            free,
            points,
            objective,
        } => {
            let m = model.build(view, *target)?;
            let scorer = Scorer::new(&m, view, *target, free, objective)?;
            Ok(JobResult::Grid(scorer.score_points(points)?))
        }
        Job::Polish {
            model,
            target,
            free,
            start,
            lower,
            upper,
            max_iters,
            objective,
        } => {
            let m = model.build(view, *target)?;
            let scorer = Scorer::new(&m, view, *target, free, objective)?;
            let p = super::polish::polish(&scorer, start, lower, upper, *max_iters)?;
            Ok(JobResult::Polish {
                best: p.best,
                score: p.score,
                evaluations: p.evaluations,
                termination: p.termination,
            })
        }
        Job::Armax {
            output,
            estimation,
            held_out,
            orders,
            options,
        } => {
            let data = armax_trials(view, estimation, output)?;
            let named = |e: ArmaxError, targets: &[usize]| armax_error(view, targets, *orders, e);
            let mut fit = armax::fit(&data, *orders, options).map_err(|e| named(e, estimation))?;
            if !held_out.is_empty() {
                let validation = armax_trials(view, held_out, output)?;
                fit = fit
                    .with_held_out(&validation)
                    .map_err(|e| named(e, held_out))?;
            }
            Ok(JobResult::Armax(Box::new(fit)))
        }
    }
}

/// The ARMAX trials (input, `output`) of `targets`, in order.
///
/// Errors: an unknown target or channel, or a series that ARMAX refuses
/// (non-finite sample), naming the target.
pub fn armax_trials(
    view: &TargetView,
    targets: &[usize],
    output: &str,
) -> Result<Vec<ArmaxData>, FitError> {
    let c = view.channel(output).ok_or_else(|| {
        FitError::Targets(format!(
            "no output channel `{output}` (the targets have {:?})",
            view.index.channels
        ))
    })?;
    targets
        .iter()
        .map(|&t| {
            let (u, y) = (view.input(t)?, view.output(t, c)?);
            ArmaxData::from_channels(u.to_vec(), y.to_vec())
                .map_err(|e| FitError::Job(format!("target `{}`: {e}", view.index.targets[t].id)))
        })
        .collect()
}

/// An ARMAX error with the trial index replaced by the target's id.
fn armax_error(view: &TargetView, targets: &[usize], orders: Orders, e: ArmaxError) -> FitError {
    let id = |trial: usize| {
        targets
            .get(trial)
            .and_then(|&t| view.index.targets.get(t))
            .map_or_else(|| format!("trial {trial}"), |m| format!("`{}`", m.id))
    };
    match e {
        ArmaxError::TrialTooShort {
            trial, len, needed, ..
        } => FitError::Job(format!(
            "ARMAX orders {orders}: target {} has {len} samples but needs at least {needed}",
            id(trial)
        )),
        e => FitError::Job(format!("ARMAX orders {orders}: {e}")),
    }
}

/// Decodes a JSON job, evaluates it and encodes the result: the whole of a
/// worker's science.
pub fn handle(job: &[u8], view: &TargetView) -> Result<Vec<u8>, FitError> {
    let job: Job =
        serde_json::from_slice(job).map_err(|e| FitError::Job(format!("undecodable job: {e}")))?;
    let result = evaluate(&job, view)?;
    serde_json::to_vec(&result).map_err(|e| FitError::Job(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::{TargetKind, TargetMeta, TargetSeries, TargetStore};

    /// Two trial targets of `y(t) = 0.5 y(t-1) + 2 u(t-1)` (no noise) driven by a
    /// deterministic chirp-like input, plus a 1-sample trial.
    fn store() -> TargetStore {
        let mut store = TargetStore::new("t", 62.5, 0.0, "seat", vec!["head".into()]);
        for (i, len) in [200usize, 150, 1].into_iter().enumerate() {
            let u: Vec<f64> = (0..len)
                .map(|n| ((n * n) as f64 * 0.013 + i as f64).sin())
                .collect();
            let mut y = vec![0.0; len];
            for t in 1..len {
                y[t] = 0.5 * y[t - 1] + 2.0 * u[t - 1];
            }
            store
                .push(TargetSeries {
                    meta: TargetMeta {
                        id: format!("S01/{}", i + 1),
                        kind: TargetKind::Trial,
                        subject: Some("S01".into()),
                        trials: 1,
                        mass_kg: 66.0,
                        segments_kg: Default::default(),
                        peak_input: 1.0,
                        len: 0,
                        offset: 0,
                    },
                    input: u,
                    outputs: vec![y],
                    se: vec![vec![0.0; len]],
                })
                .unwrap();
        }
        store
    }

    fn job(estimation: Vec<usize>, held_out: Vec<usize>) -> Job {
        Job::Armax {
            output: "head".into(),
            estimation,
            held_out,
            orders: Orders {
                na: 1,
                nb: 1,
                nc: 0,
                nk: 1,
            },
            options: ArmaxOptions::default(),
        }
    }

    #[test]
    fn armax_job_recovers_a_noise_free_arx_system_through_json() {
        let store = store();
        let job = job(vec![0], vec![1]);
        let bytes = handle(&serde_json::to_vec(&job).unwrap(), &store.view()).unwrap();
        let result: JobResult = serde_json::from_slice(&bytes).unwrap();
        result.validate(&job).unwrap();
        let JobResult::Armax(fit) = result else {
            panic!("not an ARMAX result")
        };
        // A(q) = 1 - 0.5 q^-1, B = 2 (analytic: the simulated system).
        assert!(
            (fit.parameters[0] + 0.5).abs() < 1e-9,
            "{:?}",
            fit.parameters
        );
        assert!(
            (fit.parameters[1] - 2.0).abs() < 1e-9,
            "{:?}",
            fit.parameters
        );
        assert!(fit.held_out_loss.unwrap() < 1e-18);
    }

    #[test]
    fn diverging_simulation_fit_survives_the_wire_as_nan() {
        let store = store();
        let JobResult::Armax(mut fit) = evaluate(&job(vec![0, 1], vec![]), &store.view()).unwrap()
        else {
            panic!("not an ARMAX result")
        };
        fit.fit_percent_simulation[1] = f64::NEG_INFINITY;
        let sent = JobResult::Armax(fit.clone());
        let back: JobResult = serde_json::from_slice(&serde_json::to_vec(&sent).unwrap()).unwrap();
        let JobResult::Armax(got) = back else {
            panic!("not an ARMAX result")
        };
        assert_eq!(got.fit_percent_simulation[0], fit.fit_percent_simulation[0]);
        assert!(got.fit_percent_simulation[1].is_nan());
        // NaN != NaN: compare everything else.
        let (mut got, mut fit) = (got, fit);
        got.fit_percent_simulation.clear();
        fit.fit_percent_simulation.clear();
        assert_eq!(got, fit);
    }

    #[test]
    fn armax_errors_name_the_target() {
        let store = store();
        let e = evaluate(&job(vec![0, 2], vec![]), &store.view()).unwrap_err();
        assert!(
            e.to_string()
                .contains("target `S01/3` has 1 samples but needs at least 2"),
            "{e}"
        );
        let e = evaluate(&job(vec![0], vec![2]), &store.view()).unwrap_err();
        assert!(e.to_string().contains("target `S01/3`"), "{e}");
        let Job::Armax { estimation, .. } = job(vec![0], vec![]) else {
            unreachable!()
        };
        let e = armax_trials(&store.view(), &estimation, "trunk").unwrap_err();
        assert!(e.to_string().contains("no output channel `trunk`"), "{e}");
    }
}
