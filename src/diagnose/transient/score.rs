//! A fitted model scored on the test halves: its held-out predictions and
//! where their residual lies against the floor ([`analysis::gap`]).

use super::analysis::{self, Gap};
use super::design::Design;
use crate::diagnose::context::{across_subjects, Context};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::Uncertain;
use crate::fit::{ModelSpec, Polished};
use std::collections::BTreeMap;

/// Held-out predictions `[subject][k][sample]` (k: position among the
/// scored channels).
pub(super) type Predictions = Vec<Vec<Vec<f64>>>;

/// Held-out predictions of every subject's test half and their gap.
pub(super) struct Scored {
    /// Where the held-out residual lies.
    pub gap: Gap,
    /// Predictions `[subject][k][sample]` (k: position among the scored channels).
    pub model: Vec<Vec<Vec<f64>>>,
}

/// Held-out predictions and gap of `spec` with `free` set to `values[subject]`.
pub(super) fn score(
    cx: &Context,
    d: &Design,
    spec: &ModelSpec,
    free: &[String],
    values: &[Vec<f64>],
) -> Result<Scored, DiagnoseError> {
    let mut measured = Vec::new();
    let mut model = Vec::new();
    let mut inputs = Vec::new();
    for (sub, v) in d.subjects.iter().zip(values) {
        model.push(cx.predict(spec, sub.test, free, v)?);
        measured.push(cx.measured(sub.test)?);
        inputs.push(cx.view.input(sub.test)?);
    }
    Ok(Scored {
        gap: analysis::gap(d, &cx.scored, &measured, &model, &inputs)?,
        model,
    })
}

/// A fitted candidate before it is judged.
pub(super) struct Fit {
    /// Extra parameters over the base model.
    pub extra: usize,
    /// Every fitted parameter across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// Its held-out gap.
    pub after: Gap,
}

/// A fitted model — `spec` with `names` free, the polished values per
/// subject `best` — scored on the test halves; with its held-out
/// predictions.
pub(super) fn fitted(
    cx: &Context,
    d: &Design,
    spec: &ModelSpec,
    names: &[String],
    best: &[Vec<f64>],
) -> Result<(Fit, Predictions), DiagnoseError> {
    let sc = score(cx, d, spec, names, best)?;
    let fit = Fit {
        extra: names.len() - cx.free.len(),
        parameters: across_subjects(names, best),
        after: sc.gap,
    };
    Ok((fit, sc.model))
}

/// The best values of the next polish per subject taken from `results`.
pub(super) fn take_best(
    d: &Design,
    results: &mut impl Iterator<Item = Polished>,
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    d.subjects
        .iter()
        .map(|_| {
            results
                .next()
                .map(|p| p.best)
                .ok_or_else(|| DiagnoseError::Design("candidate polish: missing result".into()))
        })
        .collect()
}
