//! The diagnosis on continuous excitation (road rides, random vibration):
//! every run has its own input, so runs are never averaged; they are held
//! out whole.
//!
//! - **Split, by runs.** Per subject and road (the manifest's
//!   `excitation.iso8608_class_by_trial` or `road_by_trial`,
//!   [`crate::fit::assessment::roads`]; one road `all` without them), the
//!   road's runs in trial order go 1st, 3rd, … to the *fit* runs and 2nd,
//!   4th, … to the *test* runs: every road is fitted and scored. A subject
//!   needs two runs on each of its roads.
//! - **Fits.** The base model and every candidate are fitted per subject on
//!   its fit runs together, each run simulated with its own seat input
//!   ([`crate::fit::trials`]'s multi-start Levenberg–Marquardt, the RMSD
//!   criterion), and scored on the test runs.
//! - **Floor: the output not coherent with the input.** Per test run and
//!   channel, `N Σ_f (1 − γ²(f)) S_yy(f) Δf` (Welch coherence,
//!   [`crate::dsp::spectrum::cross_spectra`], estimated on the base model's
//!   residual, which has the same incoherent part: `incoherent_energy`): the
//!   energy no time-invariant linear model of the seat input can predict
//!   (sensor noise, and what is not a response to the seat). Chosen over the
//!   run-to-run scatter of the residual because runs have different inputs:
//!   their residuals cannot be averaged sample by sample as the transient
//!   floor's are, and each run's floor comes from that run alone.
//! - **The gap test's null**, calibrated as the transient path's
//!   ([`super::design::Design::set_null`]) but with a derived shortcut: a
//!   correct model's test-run residual is the incoherent part (its
//!   expected energy is the floor `F`) plus the part that the run-to-run
//!   parameter scatter (posture, muscle tone) puts in the model's own
//!   parameter space, `J_i (δ_i − δ̂)`, where `δ_i` is run `i`'s log-parameter
//!   deviation and `δ̂` the refit of the fit runs. The bootstrap takes the
//!   deviations from the per-run refits of the base model (from the
//!   subject's optimum, centred per road, scaled by `√(n/(n − 1))`),
//!   permutes them over the subject's runs with random signs, refits the fit
//!   runs by the linearised least-squares step of the RMSD objective (each
//!   run's channels weighted by `1/‖m‖²` as the objective does) and scores
//!   the test runs: `Q* = (Σ (δ_i − δ̂)ᵀ G_i (δ_i − δ̂) + F) / F` with `G_i = J_iᵀ J_i`.
//!   The incoherent part enters by its expectation: over 63 s at 512 Hz its
//!   relative scatter is under 1 %, far below the scatter term's.
//! - **Verdict**: `none` when no channel's `Q` exceeds its critical value;
//!   else the candidate closing the largest share of the above-null gap
//!   (`E_base − mean(Q*) F`, pooled over channels), named when that share is
//!   at least [`stats::NAME_MIN_CLOSED`], else `unexplained`. Candidates
//!   whose model is not a linear state space (delayed feedback, nonlinear
//!   springs) are not fitted here: the trial-by-trial Levenberg–Marquardt
//!   simulates by a linear recurrence; they are listed with that reason.

use super::analysis::ChannelGap;
use super::design::solve_psd;
use super::{
    across_subjects, log_sensitivities, predict, setup, stats, DiagnoseError, DiagnoseOptions,
    Setup, Uncertain, Verdict,
};
use crate::dataset::Dataset;
use crate::dsp::spectrum::{cross_spectra, WelchOptions};
use crate::fit::assessment::roads;
use crate::fit::lm::{halton, WARMUP_S};
use crate::fit::trials::{fit_groups, fit_per_trial, Group, GroupFit, MultiStartOptions};
use crate::fit::{LmJob, TargetKind, TargetStore, TrialPlan};
use crate::metrics;
use crate::preprocess::{Mode, ModeChoice, Preprocessed};
use crate::work::{self, Backend};
use nalgebra::{DMatrix, DVector};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Schema of the continuous diagnosis report.
pub const SCHEMA: &str = "biodyn-diagnosis-continuous/1";

/// One road of a subject: its fit and test runs (target ids).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RoadRuns {
    /// Road name (from the manifest), `all` without one.
    pub road: String,
    /// Runs fitted.
    pub fit: Vec<String>,
    /// Runs scored.
    pub test: Vec<String>,
}

/// One subject's held-out split by runs.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSplit {
    /// Subject id.
    pub id: String,
    /// Every run's target, trial order.
    pub runs: Vec<usize>,
    /// Road of each run (same order).
    pub road: Vec<String>,
    /// Whether each run is a test run (same order).
    pub test: Vec<bool>,
    /// The split by road, for the report.
    pub roads: Vec<RoadRuns>,
}

impl RunSplit {
    fn targets(&self, test: bool) -> Vec<usize> {
        self.runs
            .iter()
            .zip(&self.test)
            .filter(|(_, &t)| t == test)
            .map(|(&r, _)| r)
            .collect()
    }
}

/// Everything the continuous diagnosis needs from the data before any fit.
#[derive(Clone, Debug, PartialEq)]
pub struct ContinuousDesign {
    /// One trial target per run.
    pub store: TargetStore,
    /// Subjects split.
    pub subjects: Vec<RunSplit>,
    /// Subjects left out, with why.
    pub skipped: Vec<String>,
    /// Output channels, store order.
    pub channels: Vec<String>,
    /// How the trials were preprocessed.
    pub preprocessing: ModeChoice,
    /// Bootstrap replicates of the null.
    pub null_splits: usize,
}

/// Builds the run split of a continuous `pre` (the preprocessed `ds`).
/// Errors: a transient `pre`, or no subject with two runs on each road.
pub fn continuous_design(
    ds: &Dataset,
    pre: &Preprocessed,
    null_splits: usize,
) -> Result<ContinuousDesign, DiagnoseError> {
    if pre.header.mode.mode != Mode::Continuous {
        return Err(DiagnoseError::Design(format!(
            "the run split is for continuous records; these are transient ({})",
            pre.header.mode.reason
        )));
    }
    let store = TargetStore::from_preprocessed(ds, pre, true)?;
    let road_of = roads(&ds.manifest);
    let mut subjects = Vec::new();
    let mut skipped = Vec::new();
    for s in &ds.manifest.subjects {
        let runs: Vec<(usize, String)> = store
            .index()
            .targets
            .iter()
            .enumerate()
            .filter(|(_, m)| m.kind == TargetKind::Trial && m.subject.as_ref() == Some(&s.id))
            .map(|(i, m)| (i, m.id.clone()))
            .collect();
        if runs.is_empty() {
            continue;
        }
        let road: Vec<String> = runs
            .iter()
            .map(|(_, id)| road_of.get(id).cloned().unwrap_or_else(|| "all".into()))
            .collect();
        let mut names: Vec<String> = Vec::new();
        for r in &road {
            if !names.contains(r) {
                names.push(r.clone());
            }
        }
        let mut test = vec![false; runs.len()];
        let mut by_road = Vec::new();
        let mut short = Vec::new();
        for name in &names {
            let mine: Vec<usize> = (0..runs.len()).filter(|&i| &road[i] == name).collect();
            if mine.len() < 2 {
                short.push(format!("road `{name}` has {} run", mine.len()));
            }
            for (k, &i) in mine.iter().enumerate() {
                test[i] = k % 2 == 1;
            }
            let ids = |t: bool| -> Vec<String> {
                mine.iter()
                    .filter(|&&i| test[i] == t)
                    .map(|&i| runs[i].1.clone())
                    .collect()
            };
            by_road.push(RoadRuns {
                road: name.clone(),
                fit: ids(false),
                test: ids(true),
            });
        }
        if !short.is_empty() {
            skipped.push(format!("{}: {}", s.id, short.join(", ")));
            continue;
        }
        subjects.push(RunSplit {
            id: s.id.clone(),
            runs: runs.iter().map(|(i, _)| *i).collect(),
            road,
            test,
            roads: by_road,
        });
    }
    if subjects.is_empty() {
        return Err(DiagnoseError::Design(format!(
            "continuous records are held out by runs: every subject needs two runs on each \
             road (one to fit, one to score), and none has ({}); record at least two runs per \
             road, or group the runs into fewer roads (excitation.iso8608_class_by_trial or \
             road_by_trial in the manifest; without either all runs are one road)",
            skipped.join("; ")
        )));
    }
    Ok(ContinuousDesign {
        channels: store.index().channels.clone(),
        store,
        subjects,
        skipped,
        preprocessing: pre.header.mode.clone(),
        null_splits,
    })
}

/// What the floor is and why (in the report).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Floor {
    /// `incoherent-output`.
    pub source: String,
    /// Why this floor.
    pub why: String,
    /// Welch segment, samples.
    pub nperseg: usize,
    /// Start of each run left out (the model starts from rest), s.
    pub warmup_s: f64,
}

/// The gap test's null (in the report).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NullSummary {
    /// How it is made.
    pub method: String,
    /// Bootstrap replicates.
    pub replicates: usize,
    /// Per channel: the null's mean `Q*`.
    pub mean_q: BTreeMap<String, f64>,
}

/// A candidate on continuous records.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuousCandidate {
    /// Effect name.
    pub effect: String,
    /// Extra parameters over the base model.
    pub extra_parameters: usize,
    /// Fitted parameters across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// Held-out gap per channel with the effect.
    pub channels: BTreeMap<String, ChannelGap>,
    /// Share of the base model's above-null gap it closes (pooled over channels).
    pub closed: f64,
    /// Whether a channel's gap stays significant.
    pub remaining_significant: bool,
}

/// A candidate not fitted on continuous records, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NotFitted {
    /// Effect name.
    pub effect: String,
    /// Why.
    pub reason: String,
}

/// The diagnosis of a continuous set.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ContinuousDiagnosis {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// Dataset name.
    pub dataset: String,
    /// Base model.
    pub model: String,
    /// Preprocessing mode and why (`continuous`).
    pub preprocessing: ModeChoice,
    /// The split rule.
    pub split: String,
    /// Per subject, its roads' fit and test runs.
    pub subjects: BTreeMap<String, Vec<RoadRuns>>,
    /// Subjects left out and why.
    pub skipped: Vec<String>,
    /// The noise floor.
    pub floor: Floor,
    /// The gap test's null.
    pub null: NullSummary,
    /// Base parameters across subjects (fit runs).
    pub base_parameters: BTreeMap<String, Uncertain>,
    /// Held-out gap of the base model per channel.
    pub base: BTreeMap<String, ChannelGap>,
    /// Candidates, largest share closed first.
    pub candidates: Vec<ContinuousCandidate>,
    /// Candidates not fitted.
    pub not_fitted: Vec<NotFitted>,
    /// `none`, `unexplained` or the effect's name.
    pub verdict: String,
    /// Why, with the numbers.
    pub verdict_reason: String,
    /// The verdict's rule.
    pub verdict_rule: String,
    /// Trial simulations spent.
    pub evaluations: u64,
    /// How the data were joined to the model (sites, masses) and what
    /// looks wrong: `data_model` and `warnings`.
    #[serde(flatten)]
    pub contract: crate::contract::Contract,
}

/// Welch segment of the floor: 2 s rounded up to a power of two (0.5 Hz
/// bins, below the body modes), at most an eighth of the run.
fn floor_welch(fs_hz: f64, len: usize) -> WelchOptions {
    let mut n = (2.0 * fs_hz).ceil().max(16.0) as usize;
    n = n.next_power_of_two();
    while n > 16 && n * 8 > len {
        n /= 2;
    }
    WelchOptions {
        nperseg: n,
        noverlap: None,
    }
}

/// Energy of the part of `y` not coherent with `x`, `N Σ_f (1 − γ²) S_yy Δf`
/// (Welch, `welch`), corrected for the estimator's bias: with `n`
/// averaged segments `E[Ŝ_yy (1 − γ̂²)] = S_yy (1 − γ²)(1 − 1/n)`; `n` is
/// taken as the non-overlapping segments (fewer than Welch's half-overlapped
/// ones: the larger correction). `S_yy (1 − γ²) = S_yy − |S_xy|²/S_xx` does
/// not change when any linear filtering of `x` is subtracted from `y`, so
/// the output's and the base residual's incoherent parts are the same
/// quantity; the residual's estimate is the better one: the output's
/// sharp body resonances bias a Welch coherence low (resolution bias,
/// measured 5× on a 64-s ride with 2-s segments), the residual's smooth
/// remainder hardly.
fn incoherent_energy(
    x: &[f64],
    y: &[f64],
    fs: f64,
    welch: &WelchOptions,
) -> Result<f64, DiagnoseError> {
    let cs = cross_spectra(x, y, fs, welch)?;
    let df = cs.freq_hz.get(1).copied().unwrap_or(0.0);
    let incoherent: f64 = cs
        .coherence()
        .iter()
        .zip(&cs.pyy)
        .map(|(g, p)| if g.is_finite() { (1.0 - g) * p } else { *p })
        .sum();
    let n = (y.len() / welch.nperseg).max(2) as f64;
    Ok(incoherent * df * y.len() as f64 * n / (n - 1.0))
}

/// Per run and scored channel (after the warm-up): the measured series.
type Series = Vec<Vec<f64>>;

/// Runs the continuous diagnosis of `d` with `opts`, every fit through `exec`.
pub fn diagnose_continuous(
    d: &ContinuousDesign,
    exec: &mut dyn Backend,
    opts: &DiagnoseOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<ContinuousDiagnosis, DiagnoseError> {
    let view = d.store.view();
    let s = setup(&d.channels, d.subjects[0].runs[0], view, opts)?;
    let fs = s.view.index.fs_hz;
    let skip = (WARMUP_S * fs).round() as usize;
    let mut evaluations = 0u64;

    // The base model on every subject's fit runs.
    progress("base model: fit runs");
    let plan = TrialPlan {
        model: s.spec.clone(),
        free: s.free.clone(),
        defaults: s.defaults.clone(),
        groups: d
            .subjects
            .iter()
            .map(|sub| Group {
                id: sub.id.clone(),
                targets: sub.targets(false),
            })
            .collect(),
        objective: s.objective.clone(),
        // The held-out design compares like with like: every fit half in the
        // same bounds, none widened.
        options: MultiStartOptions {
            span: opts.base_fit.span,
            widen_rounds: 0,
            ..MultiStartOptions::default()
        },
    };
    let base = fit_groups(&plan, exec, &mut |_| {})?;
    evaluations += base.iter().map(|g| g.evaluations).sum::<u64>();
    let base_opt: Vec<Vec<f64>> = base.iter().map(|g| g.fit.best.clone()).collect();

    // The floor of every test run: the incoherent part of its output,
    // estimated on the base model's residual (the same quantity, see
    // `incoherent_energy`).
    let welch = floor_welch(fs, s.view.input(d.subjects[0].runs[0])?.len() - skip);
    let mut floor = Vec::new();
    for (sub, opt) in d.subjects.iter().zip(&base_opt) {
        let mut mine = Vec::new();
        for &t in &sub.targets(true) {
            let x = &s.view.input(t)?[skip..];
            let pred = predict(&s.view, &s.spec, t, &s.free, opt, &s.sites)?;
            let mut per = Vec::new();
            for (&c, p) in s.scored.iter().zip(&pred) {
                let r: Vec<f64> = s.view.output(t, c)?[skip..]
                    .iter()
                    .zip(&p[skip..])
                    .map(|(m, p)| m - p)
                    .collect();
                per.push(incoherent_energy(x, &r, fs, &welch)?);
            }
            mine.push(per);
        }
        floor.push(mine);
    }

    // The null: per-run refits' scatter through the linearised refit.
    progress("base model: per-run refits");
    let all: Vec<GroupFit> = base
        .iter()
        .zip(&d.subjects)
        .map(|(g, sub)| GroupFit {
            group: Group {
                id: sub.id.clone(),
                targets: sub.runs.clone(),
            },
            ..g.clone()
        })
        .collect();
    let per_run = fit_per_trial(&plan, &s.view, &all, exec, &mut |_| {})?;
    evaluations += per_run.iter().map(|g| g.evaluations).sum::<u64>();
    let mut pools = Vec::new();
    let mut it = per_run.into_iter();
    for (k, (sub, opt)) in d.subjects.iter().zip(&base_opt).enumerate() {
        let refits: Vec<Vec<f64>> = it
            .by_ref()
            .take(sub.runs.len())
            .map(|g| g.fit.best)
            .collect();
        pools.push(NullPool::new(&s, sub, opt, &refits, &floor[k], skip)?);
    }
    let null = bootstrap(&pools, d.null_splits, s.scored.len());

    // The base gap.
    let measured = measured_test(&s, d, skip)?;
    let base_gap = gap(
        &s, d, &s.spec, &s.free, &base_opt, &measured, &floor, &null, skip,
    )?;

    // Candidates.
    let mut candidates = Vec::new();
    let mut not_fitted = Vec::new();
    for &e in &opts.candidates {
        // A candidate with a cheaper search form (the head linearised
        // about rest) is fitted in it: the trial-by-trial fit needs a
        // linear recurrence.
        let spec = crate::fit::ModelSpec {
            name: opts.model.clone(),
            effects: vec![e],
            set: super::search_set(e),
        };
        let m = match spec.build(&s.view, d.subjects[0].runs[0]) {
            Ok(m) => m,
            Err(err) => {
                not_fitted.push(NotFitted {
                    effect: e.name().into(),
                    reason: format!("the model does not build: {err}"),
                });
                continue;
            }
        };
        if !m.is_linear() {
            not_fitted.push(NotFitted {
                effect: e.name().into(),
                reason: "not a linear state space (delayed feedback or nonlinear spring): the \
                         trial-by-trial Levenberg–Marquardt simulates runs by a linear recurrence"
                    .into(),
            });
            continue;
        }
        progress(&format!("candidate {}", e.name()));
        let axes = super::candidates::axes(e, &m);
        let mut names = s.free.clone();
        names.extend(axes.iter().map(|a| a.name.to_string()));
        let mut jobs = Vec::new();
        for (sub, opt) in d.subjects.iter().zip(&base_opt) {
            let span = opts.base_fit.span;
            let mut lower: Vec<f64> = opt.iter().map(|v| v / span).collect();
            let mut upper: Vec<f64> = opt.iter().map(|v| v * span).collect();
            lower.extend(axes.iter().map(|a| a.lower));
            upper.extend(axes.iter().map(|a| a.upper));
            let mid: Vec<f64> = axes.iter().map(|a| a.grid[a.grid.len() / 2]).collect();
            let mut extras = vec![mid];
            for u in halton(CANDIDATE_STARTS - 1, axes.len()) {
                extras.push(
                    u.iter()
                        .zip(&axes)
                        .map(|(f, a)| (a.lower.ln() + f * (a.upper / a.lower).ln()).exp())
                        .collect(),
                );
            }
            for x in extras {
                let mut start = opt.clone();
                start.extend(x);
                jobs.push(LmJob {
                    model: spec.clone(),
                    targets: sub.targets(false),
                    free: names.clone(),
                    start,
                    lower: lower.clone(),
                    upper: upper.clone(),
                    max_iters: MultiStartOptions::default().max_iters,
                    objective: s.objective.clone(),
                });
            }
        }
        let answers = work::run(exec, &jobs)?;
        evaluations += answers.iter().map(|a| a.evaluations).sum::<u64>();
        // Per subject the lowest cost (ties: the earlier start).
        let best: Vec<Vec<f64>> = answers
            .chunks(CANDIDATE_STARTS)
            .map(|c| {
                c.iter()
                    .fold(&c[0], |b, f| if f.cost < b.cost { f } else { b })
                    .best
                    .clone()
            })
            .collect();
        let g = gap(&s, d, &spec, &names, &best, &measured, &floor, &null, skip)?;
        candidates.push(ContinuousCandidate {
            effect: e.name().into(),
            extra_parameters: axes.len(),
            parameters: across_subjects(&names, &best),
            closed: closed(&base_gap, &g, &null),
            remaining_significant: g.values().any(|c| c.significant),
            channels: g,
        });
    }
    candidates.sort_by(|a, b| b.closed.total_cmp(&a.closed));
    let verdict = if !base_gap.values().any(|c| c.significant) {
        Verdict::None
    } else {
        match candidates.first() {
            Some(c) if c.closed >= stats::NAME_MIN_CLOSED => opts
                .candidates
                .iter()
                .copied()
                .find(|e| e.name() == c.effect)
                .map_or(Verdict::Unexplained, Verdict::Effect),
            _ => Verdict::Unexplained,
        }
    };
    let qs = base_gap
        .iter()
        .map(|(c, g)| format!("{c} Q {:.2} vs {:.2}", g.q, g.q_critical))
        .collect::<Vec<_>>()
        .join(", ");
    let verdict_reason = match (verdict, candidates.first()) {
        (Verdict::None, _) => format!("no channel's gap exceeds its critical value ({qs})"),
        (_, Some(c)) => format!(
            "a gap above the floor ({qs}); {} closes {:.0} % of it",
            c.effect,
            100.0 * c.closed
        ),
        (_, None) => format!("a gap above the floor ({qs}); no candidate was fitted"),
    };
    Ok(ContinuousDiagnosis {
        schema: SCHEMA,
        verdict_reason,
        dataset: s.view.index.dataset.clone(),
        model: opts.model.clone(),
        preprocessing: d.preprocessing.clone(),
        split: "per subject and road, the road's runs in trial order: 1st, 3rd, … fitted, \
                2nd, 4th, … scored (each run simulated with its own seat input)"
            .into(),
        subjects: d
            .subjects
            .iter()
            .map(|sub| (sub.id.clone(), sub.roads.clone()))
            .collect(),
        skipped: d.skipped.clone(),
        floor: Floor {
            source: "incoherent-output".into(),
            why: "runs have different inputs, so their residuals cannot be averaged to \
                  separate scatter from a gap; the output not coherent with the seat input, \
                  N·Σ(1 − γ²)·S_yy·Δf per test run, is what no linear time-invariant model \
                  of the seat can predict, from each run alone"
                .into(),
            nperseg: welch.nperseg,
            warmup_s: WARMUP_S,
        },
        null: NullSummary {
            method: "parametric bootstrap of the held-out procedure: per-run refits' \
                     log-parameter deviations (centred per road) permuted and sign-flipped \
                     over the subject's runs, the fit runs refitted by the linearised RMSD \
                     step, the test runs scored; the incoherent part by its expectation, \
                     the floor"
                .into(),
            replicates: d.null_splits,
            mean_q: s
                .sites
                .iter()
                .zip(&null)
                .map(|(c, n)| (c.clone(), n.mean))
                .collect(),
        },
        base_parameters: across_subjects(&s.free, &base_opt),
        base: base_gap,
        candidates,
        not_fitted,
        verdict: verdict.to_string(),
        verdict_rule: format!(
            "none when no channel's Q exceeds its critical value (the bootstrap null's \
             1 − {}/channels quantile); else the candidate closing the largest share of \
             the above-null gap, named when it closes at least {:.0} %, else unexplained",
            stats::ALPHA,
            100.0 * stats::NAME_MIN_CLOSED
        ),
        evaluations,
        contract: crate::contract::Contract::default(),
    })
}

/// Starts per subject of a candidate's fit: the extras at their grid's
/// middle, then Halton points in their bounds, the base part at the base
/// optimum.
const CANDIDATE_STARTS: usize = 6;

/// Measured test runs `[subject][run][k][sample]` after the warm-up.
fn measured_test(
    s: &Setup,
    d: &ContinuousDesign,
    skip: usize,
) -> Result<Vec<Vec<Series>>, DiagnoseError> {
    d.subjects
        .iter()
        .map(|sub| {
            sub.targets(true)
                .iter()
                .map(|&t| {
                    s.scored
                        .iter()
                        .map(|&c| Ok(s.view.output(t, c)?[skip..].to_vec()))
                        .collect::<Result<Series, DiagnoseError>>()
                })
                .collect()
        })
        .collect()
}

/// The null of one channel.
struct ChannelNull {
    critical: f64,
    mean: f64,
}

/// Held-out gap per scored channel of `spec` with `free` at `values[subject]`.
#[allow(clippy::too_many_arguments)]
fn gap(
    s: &Setup,
    d: &ContinuousDesign,
    spec: &crate::fit::ModelSpec,
    free: &[String],
    values: &[Vec<f64>],
    measured: &[Vec<Series>],
    floor: &[Vec<Vec<f64>>],
    null: &[ChannelNull],
    skip: usize,
) -> Result<BTreeMap<String, ChannelGap>, DiagnoseError> {
    let k = s.scored.len();
    let (mut e, mut f, mut m2) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
    let mut pcc = vec![Vec::new(); k];
    for (si, (sub, v)) in d.subjects.iter().zip(values).enumerate() {
        for (ri, &t) in sub.targets(true).iter().enumerate() {
            let pred = predict(&s.view, spec, t, free, v, &s.sites)?;
            for c in 0..k {
                let m = &measured[si][ri][c];
                let p = &pred[c][skip..];
                e[c] += m.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
                m2[c] += m.iter().map(|a| a * a).sum::<f64>();
                f[c] += floor[si][ri][c];
                // A flat record has no PCC: NaN (null in the JSON).
                pcc[c].push(metrics::pcc(m, p).unwrap_or(f64::NAN));
            }
        }
    }
    Ok(s.sites
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let q = e[c] / f[c];
            (
                name.clone(),
                ChannelGap {
                    pcc: metrics::mean_sd(&pcc[c]).0,
                    rmsd: (e[c] / m2[c]).sqrt(),
                    noise_floor_rmsd: (f[c] / m2[c]).sqrt(),
                    above_floor_fraction: (1.0 - f[c] / e[c]).max(0.0),
                    q,
                    q_critical: null[c].critical,
                    significant: q > null[c].critical,
                    energy: e[c],
                    floor_energy: f[c],
                },
            )
        })
        .collect())
}

/// Share of the base's above-null energy (`E − mean(Q*) F`, pooled over
/// channels) that `with` removes, clamped to [0, 1].
fn closed(
    base: &BTreeMap<String, ChannelGap>,
    with: &BTreeMap<String, ChannelGap>,
    null: &[ChannelNull],
) -> f64 {
    let (mut above, mut gained) = (0.0, 0.0);
    for ((name, b), n) in base.iter().zip(null) {
        let expected = n.mean * b.floor_energy;
        let a = (b.energy - expected).max(0.0);
        above += a;
        if let Some(w) = with.get(name) {
            gained += (b.energy - w.energy.max(expected)).clamp(0.0, a);
        }
    }
    if above > 0.0 {
        (gained / above).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// One subject's part of the null: the runs' scaled log-parameter
/// deviations, the weighted Gram matrices of their sensitivities per
/// channel, the split and the test runs' floors.
struct NullPool {
    dev: Vec<DVector<f64>>,
    /// `J_iᵀ J_i / ‖m_i‖²` per run and channel (the objective's weights).
    weighted: Vec<Vec<DMatrix<f64>>>,
    /// `J_iᵀ J_i` per run and channel.
    gram: Vec<Vec<DMatrix<f64>>>,
    test: Vec<bool>,
    /// Σ floor over the test runs per channel.
    floor: Vec<f64>,
}

impl NullPool {
    fn new(
        s: &Setup,
        sub: &RunSplit,
        opt: &[f64],
        refits: &[Vec<f64>],
        floor: &[Vec<f64>],
        skip: usize,
    ) -> Result<Self, DiagnoseError> {
        let p = opt.len();
        let logs: Vec<Vec<f64>> = refits
            .iter()
            .map(|r| r.iter().map(|v| v.ln()).collect())
            .collect();
        let mut dev = vec![DVector::zeros(p); sub.runs.len()];
        for road in &sub.roads {
            let mine: Vec<usize> = (0..sub.runs.len())
                .filter(|&i| sub.road[i] == road.road)
                .collect();
            let n = mine.len() as f64;
            let scale = (n / (n - 1.0)).sqrt();
            for j in 0..p {
                let mean = mine.iter().map(|&i| logs[i][j]).sum::<f64>() / n;
                for &i in &mine {
                    dev[i][j] = (logs[i][j] - mean) * scale;
                }
            }
        }
        let (mut weighted, mut gram) = (Vec::new(), Vec::new());
        for &t in &sub.runs {
            let jac = log_sensitivities(s, t, opt)?;
            let (mut w, mut g) = (Vec::new(), Vec::new());
            for (k, &c) in s.scored.iter().enumerate() {
                let m2: f64 = s.view.output(t, c)?[skip..].iter().map(|v| v * v).sum();
                let gk = DMatrix::from_fn(p, p, |a, b| {
                    jac[a][k][skip..]
                        .iter()
                        .zip(&jac[b][k][skip..])
                        .map(|(x, y)| x * y)
                        .sum()
                });
                w.push(&gk / m2.max(f64::MIN_POSITIVE));
                g.push(gk);
            }
            weighted.push(w);
            gram.push(g);
        }
        let channels = s.scored.len();
        let floor = (0..channels)
            .map(|k| floor.iter().map(|r| r[k]).sum())
            .collect();
        Ok(NullPool {
            dev,
            weighted,
            gram,
            test: sub.test.clone(),
            floor,
        })
    }
}

/// The null of `Q` per channel over `pools` (see the module doc), seeded.
fn bootstrap(pools: &[NullPool], replicates: usize, channels: usize) -> Vec<ChannelNull> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x726f_6164);
    let mut q = vec![Vec::with_capacity(replicates); channels];
    let floor: Vec<f64> = (0..channels)
        .map(|k| pools.iter().map(|p| p.floor[k]).sum())
        .collect();
    for _ in 0..replicates {
        let mut num = vec![0.0; channels];
        for pool in pools {
            let n = pool.dev.len();
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            let delta: Vec<DVector<f64>> = order
                .iter()
                .map(|&i| {
                    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                    &pool.dev[i] * sign
                })
                .collect();
            let p = delta[0].len();
            let (mut a, mut b) = (DMatrix::zeros(p, p), DVector::zeros(p));
            for (i, d) in delta.iter().enumerate().filter(|(i, _)| !pool.test[*i]) {
                for w in &pool.weighted[i] {
                    a += w;
                    b += w * d;
                }
            }
            let fitted = solve_psd(a, &b);
            for (i, d) in delta.iter().enumerate().filter(|(i, _)| pool.test[*i]) {
                let r = d - &fitted;
                for (k, g) in pool.gram[i].iter().enumerate() {
                    num[k] += (g * &r).dot(&r);
                }
            }
        }
        for k in 0..channels {
            q[k].push((num[k] + floor[k]) / floor[k]);
        }
    }
    let level = 1.0 - stats::ALPHA / channels.max(1) as f64;
    q.iter()
        .map(|q| ChannelNull {
            critical: stats::quantile(q, level),
            mean: stats::mean_sd(q).0,
        })
        .collect()
}

impl ContinuousDiagnosis {
    /// A plain-text summary.
    pub fn to_table(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "diagnosis of {} (continuous: held out by runs) with {}",
            self.dataset, self.model
        );
        out.push_str(&self.contract.to_table());
        let _ = writeln!(out, "floor: {}", self.floor.source);
        let _ = writeln!(
            out,
            "{:<22} {:>8} {:>8} {:>8} {:>8} {:>8}",
            "model / channel", "rmsd", "floor", "Q", "Q crit", "closed"
        );
        let row = |out: &mut String, name: &str, g: &BTreeMap<String, ChannelGap>, c: &str| {
            for (ch, v) in g {
                let _ = writeln!(
                    out,
                    "{:<22} {:>8.4} {:>8.4} {:>8.2} {:>8.2} {:>8}",
                    format!("{name} / {ch}"),
                    v.rmsd,
                    v.noise_floor_rmsd,
                    v.q,
                    v.q_critical,
                    c
                );
            }
        };
        row(&mut out, "base", &self.base, "");
        for c in &self.candidates {
            row(
                &mut out,
                &c.effect,
                &c.channels,
                &format!("{:.0} %", 100.0 * c.closed),
            );
        }
        for n in &self.not_fitted {
            let _ = writeln!(out, "{}: not fitted ({})", n.effect, n.reason);
        }
        let _ = writeln!(out, "verdict: {} ({})", self.verdict, self.verdict_reason);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_segments_are_two_seconds_at_most_an_eighth_of_the_run() {
        assert_eq!(floor_welch(512.0, 32_256).nperseg, 1024);
        assert_eq!(floor_welch(512.0, 4096).nperseg, 512);
        assert_eq!(floor_welch(62.5, 3750).nperseg, 128);
    }

    #[test]
    fn closed_share_counts_only_the_gap_above_the_null() {
        let gap = |energy: f64| ChannelGap {
            pcc: 1.0,
            rmsd: 0.0,
            noise_floor_rmsd: 0.0,
            above_floor_fraction: 0.0,
            q: 0.0,
            q_critical: 0.0,
            significant: false,
            energy,
            floor_energy: 1.0,
        };
        let null = [ChannelNull {
            critical: 3.0,
            mean: 2.0,
        }];
        let base: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(10.0))].into();
        let half: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(6.0))].into();
        let all: BTreeMap<String, ChannelGap> = [("head".to_string(), gap(1.0))].into();
        assert!((closed(&base, &half, &null) - 0.5).abs() < 1e-12);
        assert_eq!(closed(&base, &all, &null), 1.0);
        assert_eq!(closed(&base, &base, &null), 0.0);
    }
}
