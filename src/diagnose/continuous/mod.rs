//! The diagnosis on continuous excitation (road rides, random vibration):
//! every run has its own input, so runs are never averaged; they are held
//! out whole. A pipeline of stages over one [`Context`]:
//!
//! - **Split, by runs** (`design.rs`): per subject and road, alternate runs
//!   fitted and scored.
//! - **Fits.** The base model and every candidate (`refits.rs`) are fitted
//!   per subject on its fit runs together, each run simulated with its own
//!   seat input ([`crate::fit::trials`]'s multi-start Levenberg–Marquardt,
//!   the RMSD criterion), and scored on the test runs (`gap.rs`).
//! - **Floor: the output not coherent with the input** (`floor.rs`), per
//!   test run and channel.
//! - **The gap test's null** (`null.rs`): a parametric bootstrap of the
//!   held-out procedure through the per-run refits' scatter.
//! - **Verdict** (`verdict.rs`): `none`, the candidate closing the largest
//!   share of the above-null gap, or `unexplained`; the report
//!   (`report.rs`).

mod design;
mod floor;
mod gap;
mod null;
mod refits;
mod report;
mod verdict;

pub use design::{continuous_design, ContinuousDesign, RoadRuns, RunSplit};
pub use report::{ContinuousCandidate, ContinuousDiagnosis, Floor, NotFitted, NullSummary, SCHEMA};

use crate::diagnose::context::{across_subjects, Context};
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::options::DiagnoseOptions;
use crate::fit::lm::WARMUP_S;
use crate::fit::trials::{fit_groups, Group, MultiStartOptions};
use crate::fit::TrialPlan;
use crate::work::Backend;
use gap::{gap, TestRuns};

/// Runs the continuous diagnosis of `d` with `opts`, every fit through
/// `exec`, each stage noted to `progress`.
pub fn diagnose_continuous(
    d: &ContinuousDesign,
    exec: &mut dyn Backend,
    opts: &DiagnoseOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<ContinuousDiagnosis, DiagnoseError> {
    let first = d.subjects[0].runs[0];
    let mut cx = Context::new(&d.channels, first, d.store.view(), opts, exec, progress)?;
    let skip = (WARMUP_S * cx.view.index.fs_hz).round() as usize;

    // The base model on every subject's fit runs.
    cx.note("base model: fit runs");
    let plan = base_plan(&cx, d);
    let base = fit_groups(&plan, &mut *cx.exec, &mut |_| {})?;
    cx.evaluations += base.iter().map(|g| g.evaluations).sum::<u64>();
    let base_opt: Vec<Vec<f64>> = base.iter().map(|g| g.fit.best.clone()).collect();

    // The floor of every test run, the null, the base gap.
    let (welch, floor) = floor::floors(&cx, d, &base_opt, skip)?;
    let null = null::per_run_null(&mut cx, d, &plan, &base, &floor, skip)?;
    let runs = TestRuns::new(&cx, d, floor, null, skip)?;
    let base_gap = gap(&cx, d, &runs, &cx.spec, &cx.free, &base_opt)?;

    let (candidates, not_fitted) =
        refits::refit_candidates(&mut cx, d, &runs, &base_opt, &base_gap)?;
    let verdict = verdict::verdict(&base_gap, &candidates);
    let found = report::Found {
        base_parameters: across_subjects(&cx.free, &base_opt),
        base: base_gap,
        candidates,
        not_fitted,
        nperseg: welch.nperseg,
        mean_q: cx
            .sites
            .iter()
            .zip(&runs.null)
            .map(|(c, n)| (c.clone(), n.mean))
            .collect(),
        verdict,
    };
    Ok(report::assemble(&cx, d, found))
}

/// The base model's fit of every subject's fit runs.
fn base_plan(cx: &Context, d: &ContinuousDesign) -> TrialPlan {
    TrialPlan {
        model: cx.spec.clone(),
        free: cx.free.clone(),
        defaults: cx.defaults.clone(),
        groups: d
            .subjects
            .iter()
            .map(|sub| Group {
                id: sub.id.clone(),
                targets: sub.targets(false),
            })
            .collect(),
        objective: cx.objective.clone(),
        // The held-out design compares like with like: every fit half in the
        // same bounds, none widened.
        options: MultiStartOptions {
            span: cx.opts.base_fit.span,
            widen_rounds: 0,
            ..MultiStartOptions::default()
        },
    }
}
