//! The continuous diagnosis's report: JSON (`biodyn-diagnosis-continuous/2`)
//! and a table.

use super::design::{ContinuousDesign, RoadRuns};
use crate::diagnose::context::Context;
use crate::diagnose::report::{ChannelGap, Uncertain, Verdict};
use crate::diagnose::stats;
use crate::fit::lm::WARMUP_S;
use crate::model::effects::Effect;
use crate::preprocess::ModeChoice;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Schema of the continuous diagnosis report.
pub const SCHEMA: &str = "biodyn-diagnosis-continuous/2";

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
    /// The effect, by canonical name.
    pub effect: Effect,
    /// Extra parameters over the base model.
    pub extra_parameters: usize,
    /// Fitted parameters across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// Held-out gap per channel with the effect.
    pub channels: BTreeMap<String, ChannelGap>,
    /// Share of the gap between the base model's held-out residual and a
    /// correct model's level (the null's mean `Q*` times the floor) it
    /// closes, pooled over channels ([`crate::diagnose::shrink`]; NaN when
    /// no channel lies above that level).
    pub gap_closed_fraction: f64,
    /// Its 95 % bootstrap interval over subjects.
    pub gap_closed_interval: [f64; 2],
    /// Whether a channel's gap stays significant.
    pub remaining_significant: bool,
}

/// A candidate not fitted on continuous records, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NotFitted {
    /// The effect, by canonical name.
    pub effect: Effect,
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
    pub verdict: Verdict,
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

/// What the stages found, for the report.
pub(super) struct Found {
    /// Base parameters across subjects (fit runs).
    pub base_parameters: BTreeMap<String, Uncertain>,
    /// Held-out gap of the base model per channel.
    pub base: BTreeMap<String, ChannelGap>,
    /// Candidates, largest share closed first.
    pub candidates: Vec<ContinuousCandidate>,
    /// Candidates not fitted.
    pub not_fitted: Vec<NotFitted>,
    /// Welch segment of the floor, samples.
    pub nperseg: usize,
    /// Per channel: the null's mean `Q*`.
    pub mean_q: BTreeMap<String, f64>,
    /// The verdict and its reason.
    pub verdict: (Verdict, String),
}

/// The report of design `d` from what the stages `found`; the
/// evaluations spent as `cx` counted them.
pub(super) fn assemble(cx: &Context, d: &ContinuousDesign, found: Found) -> ContinuousDiagnosis {
    let (verdict, verdict_reason) = found.verdict;
    ContinuousDiagnosis {
        schema: SCHEMA,
        verdict_reason,
        dataset: cx.view.index.dataset.clone(),
        model: cx.opts.model.clone(),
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
            nperseg: found.nperseg,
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
            mean_q: found.mean_q,
        },
        base_parameters: found.base_parameters,
        base: found.base,
        candidates: found.candidates,
        not_fitted: found.not_fitted,
        verdict,
        verdict_rule: format!(
            "none when no channel's Q exceeds its critical value (the bootstrap null's \
             1 − {}/channels quantile); else the candidate closing the largest share of \
             the gap to a correct model's level (the floor times the null's mean Q*), \
             named when it closes at least {:.0} %, else unexplained",
            stats::ALPHA,
            100.0 * stats::NAME_MIN_CLOSED
        ),
        evaluations: cx.evaluations,
        contract: crate::contract::Contract::default(),
    }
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
                c.effect.name(),
                &c.channels,
                &format!("{:.0} %", 100.0 * c.gap_closed_fraction),
            );
        }
        for n in &self.not_fitted {
            let _ = writeln!(out, "{}: not fitted ({})", n.effect, n.reason);
        }
        let _ = writeln!(out, "verdict: {} ({})", self.verdict, self.verdict_reason);
        out
    }
}
