//! The diagnosis report: JSON for machines (`biodyn-diagnosis/2`) and a
//! table for people.

use super::analysis::{AmplitudeDrift, BandCoherence, Cell, Gap};
use super::base::Base;
use super::design::Design;
use super::plot_data::PlotData;
use crate::diagnose::report::{CandidateEffect, ChannelGap, Uncertain, Verdict};
use crate::diagnose::stats;
use crate::model::effects::Effect;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Identifies the JSON layout.
pub const SCHEMA: &str = "biodyn-diagnosis/2";

/// One channel before and after adding a candidate (held out).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelShrink {
    /// PCC of the base model.
    pub pcc_before: f64,
    /// PCC with the candidate.
    pub pcc_after: f64,
    /// Normalised RMSD of the base model.
    pub rmsd_before: f64,
    /// Normalised RMSD with the candidate.
    pub rmsd_after: f64,
    /// Normalised RMSD of the noise floor.
    pub noise_floor_rmsd: f64,
    /// Normalised RMSD a correct model is expected to leave (the null's
    /// mean held-out residual).
    pub correct_model_rmsd: f64,
    /// Share of the gap between the base model's residual and
    /// `correct_model_rmsd` removed ([`crate::diagnose::shrink`]; NaN when
    /// the base lies at or under that level).
    pub gap_closed_fraction: f64,
    /// Its 95 % bootstrap interval over subjects.
    pub gap_closed_interval: [f64; 2],
    /// Share of the base model's above-floor residual energy removed (NaN
    /// when the base lies at or under the floor).
    pub gap_closed_fraction_vs_floor: f64,
}

/// Where a candidate leaves the gap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Remaining {
    /// Per channel, with the candidate.
    pub channels: BTreeMap<String, ChannelGap>,
    /// Windows holding most of what remains above the floor.
    pub top_windows: Vec<Cell>,
    /// Bands holding most of what remains above the floor.
    pub top_bands: Vec<Cell>,
}

/// One candidate effect, fitted and scored on held-out data.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    /// Rank (1 = best score).
    pub rank: usize,
    /// The effect (a pair: `a+b`), by canonical name.
    pub effect: CandidateEffect,
    /// Extra parameters fitted.
    pub extra_parameters: usize,
    /// Every fitted parameter (base refitted and extra) across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// Held-out agreement per channel, before and after.
    pub channels: BTreeMap<String, ChannelShrink>,
    /// Share of the gap to the correct-model level removed, all channels
    /// pooled ([`crate::diagnose::shrink`]): ≈ 1 for the true form.
    pub gap_closed_fraction: f64,
    /// Its 95 % bootstrap interval over subjects.
    pub gap_closed_interval: [f64; 2],
    /// Share of the above-floor residual energy removed, all channels.
    pub gap_closed_fraction_vs_floor: f64,
    /// Held-out likelihood ratio `Σ_c n_eff,c · ln(E_base,c / E_cand,c)`.
    pub lr_statistic: f64,
    /// Its critical value (χ² with `extra_parameters` degrees of freedom,
    /// α = 0.01 Bonferroni over five candidates).
    pub lr_critical: f64,
    /// `lr_statistic > lr_critical`.
    pub significant: bool,
    /// Ranking score `lr_statistic − extra_parameters · ln(Σ n_eff)` (BIC-like).
    pub score: f64,
    /// Where the data lack the signature EFFECTS.md gives for the effect.
    pub signature_flags: Vec<String>,
    /// What remains.
    pub remaining: Remaining,
}

/// The best pair against the single it was built from: the held-out
/// likelihood ratio of the pair over that single alone.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairTest {
    /// The single effect (the best-ranked candidate).
    pub single: Effect,
    /// `Σ_c n_eff,c · ln(E_single,c / E_pair,c)` over the scored channels.
    pub lr_statistic: f64,
    /// χ² critical value for the pair's extra parameters over the single's
    /// (as for the candidates).
    pub lr_critical: f64,
    /// `lr_statistic > lr_critical`: the second effect is needed.
    pub significant: bool,
}

/// The held-out design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Holdout {
    /// How data were held out.
    pub scheme: String,
    /// Subjects used.
    pub subjects: usize,
    /// Subjects left out (fewer than four trials).
    pub skipped: Vec<String>,
    /// Trials in the fit halves.
    pub fit_trials: usize,
    /// Trials in the test halves.
    pub test_trials: usize,
}

/// The tests and their thresholds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tests {
    /// Family-wise level.
    pub alpha: f64,
    /// Bootstrap replicates (random re-splits) of the null distribution.
    pub null_splits: usize,
    /// Critical gap statistic per channel (1 − (α/2)/channels quantile of the null).
    pub q_critical: BTreeMap<String, f64>,
    /// Effective independent samples per channel: `2 mean(E)² / var(E)` of
    /// the null replicates' held-out residual energies `E`.
    pub n_eff: BTreeMap<String, f64>,
    /// Likelihood-ratio critical values by number of extra parameters.
    pub lr_critical: BTreeMap<usize, f64>,
    /// Critical |t| of the parameter drift.
    pub drift_t_critical: f64,
    /// Share of the gap to the correct-model level a candidate must close
    /// to be named.
    pub name_min_gap_closed: f64,
    /// The rules, in words.
    pub rules: Vec<String>,
}

/// Whether the leading candidate's held-out fit can be told from the next
/// one's: Vuong's test of two non-nested models on the subjects' held-out
/// log-likelihood differences (without the ranking's parameter penalty).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunnerUp {
    /// The best-ranked candidate (the verdict, when it names one).
    pub leader: Effect,
    /// The next-ranked candidate.
    pub effect: Effect,
    /// Vuong's z: `Σ_s D_s` (half the LR difference) over `sd(D_s)·√S`,
    /// `D_s` subject s's share of the held-out log-likelihood difference
    /// (positive: the leader fits better).
    pub vuong_z: f64,
    /// Two-sided normal critical value at the family-wise α.
    pub critical: f64,
    /// `|vuong_z| > critical`: the held-out data tell the two apart.
    pub distinguishable: bool,
}

/// The whole diagnosis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Always `biodyn-diagnosis/2`.
    pub schema: &'static str,
    /// Dataset name.
    pub dataset: String,
    /// Base model.
    pub model: String,
    /// A catalogue name, a pair `a+b`, `none` or `unexplained`.
    pub verdict: Verdict,
    /// Why, in one sentence with the numbers.
    pub verdict_reason: String,
    /// The held-out design.
    pub holdout: Holdout,
    /// The tests.
    pub tests: Tests,
    /// The base model's held-out gap.
    pub gap: Gap,
    /// The base model's fitted parameters across subjects.
    pub base_parameters: BTreeMap<String, Uncertain>,
    /// Input–residual coherence of the base model per channel and band.
    pub coherence: BTreeMap<String, Vec<BandCoherence>>,
    /// Drift of the base parameters with the trial's peak input.
    pub amplitude: AmplitudeDrift,
    /// Candidates, best first.
    pub candidates: Vec<Candidate>,
    /// Validation only (`--reference-key`): the key's effect refitted from
    /// its true values; not part of the verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<Candidate>,
    /// When no single candidate leaves every channel within its null: the
    /// best two combinable singles fitted together (`effect` is `a+b`),
    /// scored like a candidate; the verdict when it passes the pair rule.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pair: Option<Candidate>,
    /// With `pair`: the pair against its best-ranked single.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pair_test: Option<PairTest>,
    /// When there is a gap and two or more candidates: the leader against
    /// the runner-up ([`RunnerUp`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runner_up: Option<RunnerUp>,
    /// Model evaluations spent on fits.
    pub evaluations: u64,
    /// Held-out series and spectra for [`crate::plots::diagnosis`] (not in the JSON).
    #[serde(skip)]
    pub plot_data: PlotData,
    /// How the data were joined to the model (sites, masses) and what
    /// looks wrong: `data_model` and `warnings`.
    #[serde(flatten)]
    pub contract: crate::contract::Contract,
}

/// Where the cells lie, with their above-floor shares, in words.
pub(super) fn place(cells: &[Cell]) -> String {
    if cells.is_empty() {
        return "nowhere above the floor".into();
    }
    cells
        .iter()
        .map(|c| {
            format!(
                "{} {} ({:.0} %)",
                c.channel,
                c.place,
                100.0 * c.above_floor_share
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The judged candidates: what the report states beside the base model.
pub(super) struct Judged {
    /// Candidates, best first.
    pub candidates: Vec<Candidate>,
    /// The verdict and its reason.
    pub verdict: (Verdict, String),
    /// The reference's refit (validation only).
    pub reference: Option<Candidate>,
    /// The best pair, when fitted, with its test against its single.
    pub pair: Option<(Candidate, PairTest)>,
    /// The leader against the runner-up.
    pub runner_up: Option<RunnerUp>,
}

/// Assembles the report of design `d` and base model `model` from the
/// base model's stages and the judged candidates.
pub(super) fn assemble(
    d: &Design,
    model: &str,
    base: Base,
    judged: Judged,
    evaluations: u64,
    plot_data: PlotData,
) -> Diagnosis {
    let Judged {
        candidates,
        verdict: (verdict, verdict_reason),
        reference,
        pair,
        runner_up,
    } = judged;
    let fit_trials = d
        .subjects
        .iter()
        .map(|s| d.store.index().targets[s.fit].trials)
        .sum();
    let test_trials = d
        .subjects
        .iter()
        .map(|s| d.store.index().targets[s.test].trials)
        .sum();
    let by_channel = |f: &dyn Fn(usize) -> f64| -> BTreeMap<String, f64> {
        d.scored
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), f(i)))
            .collect()
    };
    let tests = Tests {
        alpha: stats::ALPHA,
        null_splits: d.null_splits,
        q_critical: by_channel(&|i| d.null[i].critical),
        n_eff: by_channel(&|i| d.null[i].n_eff),
        lr_critical: (1..=4).map(|k| (k, stats::lr_critical(k))).collect(),
        drift_t_critical: base.amplitude.t_critical,
        name_min_gap_closed: stats::NAME_MIN_CLOSED,
        rules: vec![
            "gap on a channel: Q = sum(residual^2) / sum(SE^2) of the held-out test averages exceeds the 1 - (alpha/2)/channels quantile of Q under the null made by the whole held-out procedure: a parametric bootstrap (null_splits replicates) of synthetic trials = base prediction + the subject's own trial-residual deviations (permuted, sign-flipped), the fit half refitted from the optimum (linearised step of the RMSD objective), scored on the test half against its own floor".into(),
            "candidate significant: held-out LR = sum_c n_eff,c ln(E_base,c / E_cand,c) exceeds chi2(1 - (alpha/2)/5, extra parameters); n_eff,c = 2 mean(E_null,c)^2 / var(E_null,c), E_null,c the bootstrap replicates' held-out residual energy (the numerator of Q)".into(),
            "shrink: gap_closed_fraction = sum (E_base - E_cand) / sum (E_base - E_correct) over subjects and the channels whose base residual lies above E_correct, E_correct the null's mean held-out residual energy per subject (what a correct model leaves after the same held-out procedure, so the true form reads 1), with a 95 % percentile bootstrap interval over subjects; gap_closed_fraction_vs_floor: the share of the above-floor energy (E_base - sum SE^2)".into(),
            "gap shown: a channel has a gap or a candidate is significant (both test the same null, the base model being right; each family at alpha/2, so a right base model is called anything but none with probability at most alpha)".into(),
            "rank: LR - extra parameters * ln(sum n_eff) (BIC-like); the runner-up leads instead when its held-out fit is significantly better (runner-up test below, z < -critical)".into(),
            format!("verdict: none if no gap is shown; else the best-ranked candidate that is significant and closes at least {:.0} % of the gap to a correct model's level; else unexplained (with the partial candidates and what each closes)", 100.0 * stats::NAME_MIN_CLOSED),
            format!("runner-up: the two best-ranked candidates are told apart when Vuong's z = sum_s D_s / (sd(D_s) sqrt(S)) (sum_s D_s = (LR_1 - LR_2) / 2, no parameter penalty) exceeds the two-sided alpha normal quantile ({:.2}) in magnitude; D_s: subject s's share of the held-out log-likelihood difference; a tie is stated in the verdict's reason and does not change the verdict", stats::z_critical(1)),
            format!("pair: when no single significant candidate leaves every channel within its null, the best-ranked candidate and the next one combinable with it are fitted together and reported as `pair`, with `pair_test`: the held-out LR of the pair over that single, against chi2(1 - (alpha/2)/5, the pair's extra parameters over the single's); the pair is the verdict (`a+b`) when that test is significant, the pair is significant against the base model, it leaves every channel within its null and it closes at least {:.0} % of the gap to a correct model's level", 100.0 * stats::NAME_MIN_CLOSED),
            "drift: within-subject slope of ln(parameter) on ln(peak input) over per-trial refits, |t| above the two-sided alpha/parameters normal quantile".into(),
        ],
    };
    Diagnosis {
        schema: SCHEMA,
        dataset: d.store.index().dataset.clone(),
        model: model.to_string(),
        verdict,
        verdict_reason,
        holdout: Holdout {
            scheme: "held-out trials: per subject, the 1st, 3rd, 5th... trials (manifest order) are fitted, the 2nd, 4th... scored".into(),
            subjects: d.subjects.len(),
            skipped: d.skipped.clone(),
            fit_trials,
            test_trials,
        },
        tests,
        gap: base.gap,
        base_parameters: base.parameters,
        coherence: base.coherence,
        amplitude: base.amplitude,
        candidates,
        reference,
        pair_test: pair.as_ref().map(|(_, t)| t.clone()),
        pair: pair.map(|(p, _)| p),
        runner_up,
        evaluations,
        plot_data,
        contract: crate::contract::Contract::default(),
    }
}

impl Diagnosis {
    /// The readable summary.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        self.write_verdict(&mut s);
        self.write_gap(&mut s);
        self.write_candidates(&mut s);
        s
    }

    /// The header: the data, the contract, the verdict and the runner-up.
    fn write_verdict(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "Diagnosis of {} with {} ({} subjects, {} trials fitted / {} scored)",
            self.dataset,
            self.model,
            self.holdout.subjects,
            self.holdout.fit_trials,
            self.holdout.test_trials
        );
        s.push_str(&self.contract.to_table());
        let _ = writeln!(s, "verdict: {}", self.verdict);
        let _ = writeln!(s, "  {}", self.verdict_reason);
        if let Some(r) = &self.runner_up {
            let _ = writeln!(
                s,
                "  {} against runner-up {}: Vuong z = {:.2} ({} {:.2}: {})",
                r.leader,
                r.effect,
                r.vuong_z,
                if r.distinguishable { ">" } else { "<=" },
                r.critical,
                if r.distinguishable {
                    "told apart"
                } else {
                    "not told apart"
                }
            );
        }
    }

    /// The base model's held-out gap, where it lies, its amplitude drift.
    fn write_gap(&self, s: &mut String) {
        let _ = writeln!(s, "\nGap of the base model (held out):");
        let _ = writeln!(
            s,
            "  {:<12} {:>6} {:>7} {:>7} {:>7} {:>8} {:>8}",
            "channel", "PCC", "RMSD", "floor", "above", "Q", "Q crit"
        );
        for (n, g) in &self.gap.channels {
            let _ = writeln!(
                s,
                "  {:<12} {:>6.3} {:>7.4} {:>7.4} {:>6.0}% {:>8.2} {:>8.2}{}",
                n,
                g.pcc,
                g.rmsd,
                g.noise_floor_rmsd,
                100.0 * g.above_floor_fraction,
                g.q,
                g.q_critical,
                if g.significant { "  gap" } else { "" }
            );
        }
        let _ = writeln!(s, "  where: {}", place(&self.gap.top_windows));
        let _ = writeln!(s, "  bands: {}", place(&self.gap.top_bands));
        let _ = writeln!(
            s,
            "  amplitude drift: {}",
            if self.amplitude.significant {
                self.amplitude
                    .params
                    .iter()
                    .filter(|p| p.significant)
                    .map(|p| format!("{} slope {:.3} (t = {:.1})", p.name, p.slope, p.t))
                    .collect::<Vec<_>>()
                    .join(", ")
            } else {
                "none significant".into()
            }
        );
    }

    /// The candidates, the best pair and the reference.
    fn write_candidates(&self, s: &mut String) {
        let _ = writeln!(s, "\nCandidates (held out, best first):");
        let _ = writeln!(
            s,
            "  {:<3} {:<18} {:>2} {:>9} {:>7} {:>7} {:>10} {:>8}  per channel RMSD before -> after (a correct model's)",
            "#", "effect", "k", "LR", "crit", "closed", "95 % CI", "vs floor"
        );
        for c in &self.candidates {
            write_row(s, &c.rank.to_string(), c);
        }
        if let Some(p) = &self.pair {
            let _ = writeln!(
                s,
                "\nBest pair (no single effect leaves every channel within its null):"
            );
            write_row(s, "pair", p);
            if let Some(t) = &self.pair_test {
                let _ = writeln!(
                    s,
                    "      over {} alone: LR = {:.1} {} {:.1}",
                    t.single,
                    t.lr_statistic,
                    if t.significant { ">" } else { "<=" },
                    t.lr_critical
                );
            }
        }
        if let Some(r) = &self.reference {
            let _ = writeln!(
                s,
                "\nReference (the key's effect refitted from its true values; not in the verdict):"
            );
            write_row(s, "ref", r);
        }
    }
}

/// One candidate's row of the table (`rank`: its rank or role), with its flags.
fn write_row(s: &mut String, rank: &str, c: &Candidate) {
    let ch = c
        .channels
        .iter()
        .map(|(n, v)| {
            format!(
                "{n} {:.4}->{:.4} ({:.4})",
                v.rmsd_before, v.rmsd_after, v.correct_model_rmsd
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    let [lo, hi] = c.gap_closed_interval;
    let interval = if lo.is_finite() && hi.is_finite() {
        format!("{:.0}-{:.0}%", 100.0 * lo, 100.0 * hi)
    } else {
        "-".into()
    };
    let _ = writeln!(
        s,
        "  {:<3} {:<18} {:>2} {:>9.1} {:>7.1} {:>6.0}% {:>10} {:>7.0}%  {}{}",
        rank,
        c.effect,
        c.extra_parameters,
        c.lr_statistic,
        c.lr_critical,
        100.0 * c.gap_closed_fraction,
        interval,
        100.0 * c.gap_closed_fraction_vs_floor,
        ch,
        if c.significant { "" } else { "  (n.s.)" }
    );
    for f in &c.signature_flags {
        let _ = writeln!(s, "      flag: {f}");
    }
}
