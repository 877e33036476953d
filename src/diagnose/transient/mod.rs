//! The diagnosis of transient records (onset-aligned events such as speed
//! bumps), a pipeline of stages over one [`Context`]:
//!
//! 1. [`design()`] (`design.rs`): a held-out split of each subject's trials
//!    (fit half, test half); the noise floor (SE of the test-half average,
//!    per sample and per frequency) and the gap statistic's null
//!    (`null.rs`), a parametric bootstrap of the whole held-out procedure
//!    fitting included, are set once the base model is fitted.
//! 2. The base model (`base.rs`) is fitted per subject on the fit half
//!    ([`crate::fit::fit_targets`] through any [`Backend`]); its held-out
//!    residual is located (`analysis.rs`, `score.rs`): per channel, channel ×
//!    window, channel × band, coherence with the input, parameter drift
//!    with excitation strength (per-trial refits against peak seat
//!    acceleration).
//! 3. Every candidate effect is fitted the same way: a coarse grid over its
//!    extra parameters from the base optimum and from the published base
//!    values, then Nelder–Mead polishes of all parameters from the best
//!    grid points (`grids.rs`), the best restarted and finished
//!    (`polish.rs`), all as worker jobs.
//! 4. Each is scored on the test halves against the base (`candidate.rs`:
//!    a held-out likelihood-ratio statistic with a BIC-like penalty) and
//!    ranked (`verdict.rs`); when no single effect leaves the gap at the
//!    floor, the best pair is fitted (`pair.rs`); the verdict rule names
//!    the effect and `report.rs` writes the report.

pub mod analysis;
mod base;
mod candidate;
pub mod design;
mod grids;
mod null;
mod pair;
mod plot_data;
mod polish;
mod report;
mod score;
mod verdict;

pub use design::{design, Design, NullStats, SubjectSplit};
pub use null::Sensitivity;
pub use plot_data::PlotData;
pub use report::{Candidate, ChannelShrink, Diagnosis, Holdout, Remaining, RunnerUp, Tests};

use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::options::DiagnoseOptions;
use crate::fit::{ModelSpec, PolishJob, Polished};
use crate::model::effects::Effect;
use crate::work::Backend;
use base::Base;
use pair::Singles;
use std::collections::BTreeMap;

/// Runs the diagnosis of design `d` with `opts`, every fit through `exec`,
/// each stage noted to `progress`: the base model ([`base`]), the
/// candidates' search ([`search`]), their scores ([`score_singles`]) and
/// judgement ([`verdict::judge`]), with the best pair when no single
/// effect leaves every channel within its null ([`pair::best_pair`]).
pub fn diagnose(
    d: &mut Design,
    exec: &mut dyn Backend,
    opts: &DiagnoseOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Diagnosis, DiagnoseError> {
    let store = d.store.clone();
    let first = d.subjects[0].fit;
    let mut cx = Context::new(&d.channels, first, store.view(), opts, exec, progress)?;
    let mut base = base::base(&mut cx, d)?;
    let d: &Design = d;
    let searched = search(&mut cx, d, &base.opt)?;
    let (ranked, predictions, reference) = score_singles(&cx, d, &base, &searched)?;
    // The runner-up test compares the two best only (a swap keeps the two).
    let energies: BTreeMap<Effect, Vec<Vec<f64>>> = ranked
        .iter()
        .take(2)
        .map(|(e, c)| (*e, subject_energies(c, &cx.sites)))
        .collect();
    let plot_data = PlotData::new(d, &cx, std::mem::take(&mut base.model), predictions)?;
    let (ranked, runner_up) = verdict::settle(d, &base.gap, ranked, &energies, &cx.sites);
    let singles = Singles {
        planned: &searched.planned,
        jobs: &searched.kept,
        polished: searched.polished,
    };
    let pair = pair::best_pair(&mut cx, d, &base, &ranked, &singles)?;
    let (candidates, verdict) = verdict::judge(
        &base.gap,
        ranked,
        pair.as_ref().map(|(p, t)| (p, t)),
        runner_up.as_ref(),
    );
    let judged = report::Judged {
        candidates,
        verdict,
        reference,
        pair,
        runner_up,
    };
    Ok(report::assemble(
        d,
        &opts.model,
        base,
        judged,
        cx.evaluations,
        plot_data,
    ))
}

/// Candidate `c`'s held-out residual energy `[subject][k]` on `channels[k]`.
fn subject_energies(c: &Candidate, channels: &[String]) -> Vec<Vec<f64>> {
    let subjects = channels
        .first()
        .map_or(0, |n| c.remaining.channels[n].subject_energy.len());
    (0..subjects)
        .map(|s| {
            channels
                .iter()
                .map(|n| c.remaining.channels[n].subject_energy[s])
                .collect()
        })
        .collect()
}

/// The candidates searched (stage 3): per candidate then subject the kept
/// polish and its result; the reference's last, when asked for.
struct Searched {
    planned: Vec<grids::Planned>,
    kept: Vec<PolishJob>,
    polished: Vec<Polished>,
    /// The reference's effect, model and parameter names.
    reference: Option<(Effect, ModelSpec, Vec<String>)>,
}

/// Stage 3: the candidates' grids, then polishes from the best grid
/// points, the best polish per subject restarted once and finished in its
/// full form; the reference's refit among them.
fn search(cx: &mut Context, d: &Design, base_opt: &[Vec<f64>]) -> Result<Searched, DiagnoseError> {
    cx.note("candidates: grids");
    let (planned, grids) = grids::candidate_grids(cx, d, base_opt)?;
    cx.note("candidates: polish");
    let (mut jobs, mut groups) = grids::candidate_polishes(cx, d, &planned, grids)?;
    let opts = cx.opts;
    let reference = match &opts.reference {
        None => None,
        Some(r) => Some(polish::reference_polishes(
            cx,
            d,
            r,
            &mut jobs,
            &mut groups,
        )?),
    };
    let (mut kept, mut polished) = polish::best_polishes(cx, jobs, &groups)?;
    polish::restart_polishes(cx, &mut kept, &mut polished)?;
    polish::finish_polishes(cx, &mut kept, &mut polished)?;
    Ok(Searched {
        planned,
        kept,
        polished,
        reference,
    })
}

/// The candidates ranked, each with its held-out predictions by effect, and
/// the reference's refit.
type Ranked = (
    Vec<(Effect, Candidate)>,
    BTreeMap<Effect, Vec<Vec<Vec<f64>>>>,
    Option<Candidate>,
);

/// Stage 4: every candidate (and the reference) scored on the test halves
/// against the base and ranked ([`verdict::rank`]).
fn score_singles(
    cx: &Context,
    d: &Design,
    base: &Base,
    s: &Searched,
) -> Result<Ranked, DiagnoseError> {
    let mut polished = s.polished.clone().into_iter();
    let mut scored = Vec::new();
    let mut predictions = BTreeMap::new();
    for (g, p) in s.planned.iter().enumerate() {
        // The kept jobs' own names: the full form frees axes the search held.
        let names = &s.kept[g * d.subjects.len()].free;
        let (c, model) =
            candidate::score_fitted(cx, d, base, (p.effect, &p.spec, names), &mut polished)?;
        predictions.insert(p.effect, model);
        scored.push((p.effect, c));
    }
    let reference = s
        .reference
        .as_ref()
        .map(|(e, spec, names)| {
            candidate::score_fitted(cx, d, base, (*e, spec, names), &mut polished).map(|r| r.0)
        })
        .transpose()?;
    Ok((verdict::rank(scored), predictions, reference))
}
