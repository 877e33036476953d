//! The ARMAX work item of an order search (seed 003): one candidate's
//! orders and options, the trial targets it is estimated on and those it is
//! scored on; it travels in the envelope of [`crate::work`].

use super::{fit, ArmaxData, ArmaxError, ArmaxFit, ArmaxOptions, Orders};
use crate::targets::{TargetError, TargetView};
use crate::work::{Item, WorkError};
use serde::{Deserialize, Serialize};

/// Estimate one ARMAX candidate from the seat input to `output` of the
/// `estimation` targets (separate experiments, never stitched), then score
/// its one-step prediction loss on the `held_out` targets (if any).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmaxJob {
    /// Output channel (e.g. `head`); the input is the targets' input.
    pub output: String,
    /// Target indices of the estimation trials, in order.
    pub estimation: Vec<usize>,
    /// Target indices of the validation trials (empty: none).
    pub held_out: Vec<usize>,
    /// The candidate's orders.
    pub orders: Orders,
    /// Estimation settings; `options.start` is the order search's common
    /// first predicted sample, so all candidates share samples.
    pub options: ArmaxOptions,
}

/// Why an ARMAX item failed, naming the target.
#[derive(Debug, thiserror::Error)]
pub enum ArmaxJobError {
    /// A target or channel is missing.
    #[error(transparent)]
    Targets(#[from] TargetError),
    /// A target's series that ARMAX refuses (a non-finite sample).
    #[error("target `{id}`: {error}")]
    Trial {
        /// Target id.
        id: String,
        /// What ARMAX refused.
        error: ArmaxError,
    },
    /// A target too short for the orders.
    #[error(
        "ARMAX orders {orders}: target {target} has {len} samples but needs at least {needed}"
    )]
    TooShort {
        /// The candidate's orders.
        orders: Orders,
        /// Target id in backquotes, or `trial N` when unknown.
        target: String,
        /// Its samples.
        len: usize,
        /// Samples needed.
        needed: usize,
    },
    /// The estimation failed.
    #[error("ARMAX orders {orders}: {error}")]
    Estimate {
        /// The candidate's orders.
        orders: Orders,
        /// Why.
        error: ArmaxError,
    },
    /// The batch backend failed or answered wrongly.
    #[error(transparent)]
    Work(#[from] WorkError),
}

/// The ARMAX trials (input, `output`) of `targets`, in order.
///
/// Errors: an unknown target or channel, or a series that ARMAX refuses
/// (non-finite sample), naming the target.
pub fn armax_trials(
    view: &TargetView,
    targets: &[usize],
    output: &str,
) -> Result<Vec<ArmaxData>, ArmaxJobError> {
    let c = view.require_channel(output)?;
    targets
        .iter()
        .map(|&t| {
            let (u, y) = (view.input(t)?, view.output(t, c)?);
            ArmaxData::from_channels(u.to_vec(), y.to_vec()).map_err(|error| ArmaxJobError::Trial {
                id: view.index.targets[t].id.clone(),
                error,
            })
        })
        .collect()
}

/// An ARMAX error with the trial index replaced by the target's id.
fn named(view: &TargetView, targets: &[usize], orders: Orders, e: ArmaxError) -> ArmaxJobError {
    match e {
        ArmaxError::TrialTooShort {
            trial, len, needed, ..
        } => ArmaxJobError::TooShort {
            orders,
            target: targets
                .get(trial)
                .and_then(|&t| view.index.targets.get(t))
                .map_or_else(|| format!("trial {trial}"), |m| format!("`{}`", m.id)),
            len,
            needed,
        },
        error => ArmaxJobError::Estimate { orders, error },
    }
}

impl Item for ArmaxJob {
    const KIND: &'static str = "Armax";
    /// The estimated candidate (with its held-out loss if asked).
    type Output = ArmaxFit;
    type Error = ArmaxJobError;

    fn evaluate(&self, view: &TargetView) -> Result<ArmaxFit, ArmaxJobError> {
        let data = armax_trials(view, &self.estimation, &self.output)?;
        let mut fit = fit(&data, self.orders, &self.options)
            .map_err(|e| named(view, &self.estimation, self.orders, e))?;
        if !self.held_out.is_empty() {
            let validation = armax_trials(view, &self.held_out, &self.output)?;
            fit = fit
                .with_held_out(&validation)
                .map_err(|e| named(view, &self.held_out, self.orders, e))?;
        }
        Ok(fit)
    }

    fn check(&self, fit: &ArmaxFit) -> Result<(), String> {
        let finite = fit
            .parameters
            .iter()
            .chain(&fit.std_errors)
            .all(|v| v.is_finite())
            && [fit.loss, fit.aic, fit.bic, fit.fpe]
                .iter()
                .all(|v| v.is_finite());
        if fit.orders != self.orders || fit.parameters.len() != self.orders.parameters() || !finite
        {
            Err(format!(
                "ARMAX result for orders {} is malformed or not finite",
                self.orders
            ))
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::targets::{TargetKind, TargetMeta, TargetSeries, TargetStore};
    use crate::work::{self, LocalBackend};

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
                        given_segments_kg: Default::default(),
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

    fn job(estimation: Vec<usize>, held_out: Vec<usize>) -> ArmaxJob {
        ArmaxJob {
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
    fn armax_job_recovers_a_noise_free_arx_system() {
        let store = store();
        let fits = work::run(
            &mut LocalBackend { view: store.view() },
            &[job(vec![0], vec![1])],
        )
        .unwrap();
        let fit = &fits[0];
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
        let mut fit = job(vec![0, 1], vec![]).evaluate(&store.view()).unwrap();
        fit.fit_percent_simulation[1] = f64::NEG_INFINITY;
        let back: ArmaxFit = serde_json::from_slice(&serde_json::to_vec(&fit).unwrap()).unwrap();
        assert_eq!(
            back.fit_percent_simulation[0],
            fit.fit_percent_simulation[0]
        );
        assert!(back.fit_percent_simulation[1].is_nan());
        // NaN != NaN: compare everything else.
        let (mut back, mut fit) = (back, fit);
        back.fit_percent_simulation.clear();
        fit.fit_percent_simulation.clear();
        assert_eq!(back, fit);
    }

    #[test]
    fn armax_errors_name_the_target() {
        let store = store();
        let e = job(vec![0, 2], vec![]).evaluate(&store.view()).unwrap_err();
        assert!(
            matches!(&e, ArmaxJobError::TooShort { target, len: 1, needed: 2, .. } if target == "`S01/3`"),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("target `S01/3` has 1 samples but needs at least 2"),
            "{e}"
        );
        let e = job(vec![0], vec![2]).evaluate(&store.view()).unwrap_err();
        assert!(e.to_string().contains("target `S01/3`"), "{e}");
        let e = armax_trials(&store.view(), &[0], "trunk").unwrap_err();
        assert!(
            matches!(&e, ArmaxJobError::Targets(TargetError::Channel { name, .. }) if name == "trunk"),
            "{e}"
        );
    }
}
