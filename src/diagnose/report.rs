//! The diagnosis report: JSON for machines (`biodyn-diagnosis/1`) and a
//! table for people.

use super::analysis::{AmplitudeDrift, BandCoherence, Cell, ChannelGap, Gap};
use super::candidates;
use super::design::Design;
use super::plots::PlotData;
use super::stats;
use crate::model::effects::Effect;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Identifies the JSON layout.
pub const SCHEMA: &str = "biodyn-diagnosis/1";

/// A fitted value across subjects (the folds of the design).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Uncertain {
    /// Mean over subjects.
    pub mean: f64,
    /// Sample standard deviation over subjects.
    pub sd: f64,
    /// Standard error of the mean, `sd / sqrt(subjects)`.
    pub se: f64,
}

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
    /// Share of the base model's above-floor residual energy removed (NaN
    /// when the channel had no significant gap).
    pub gap_closed_fraction: f64,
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
    /// Canonical effect name.
    pub effect: String,
    /// Extra parameters fitted.
    pub extra_parameters: usize,
    /// Every fitted parameter (base refitted and extra) across subjects.
    pub parameters: BTreeMap<String, Uncertain>,
    /// Held-out agreement per channel, before and after.
    pub channels: BTreeMap<String, ChannelShrink>,
    /// Share of the above-floor residual energy removed, all channels.
    pub gap_closed_fraction: f64,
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
    /// Random re-splits of the null distribution.
    pub null_splits: usize,
    /// Critical gap statistic per channel (1 − α/channels quantile of the null).
    pub q_critical: BTreeMap<String, f64>,
    /// Effective independent samples per channel, `2 / var(Q_null)`.
    pub n_eff: BTreeMap<String, f64>,
    /// Likelihood-ratio critical values by number of extra parameters.
    pub lr_critical: BTreeMap<usize, f64>,
    /// Critical |t| of the parameter drift.
    pub drift_t_critical: f64,
    /// The rules, in words.
    pub rules: Vec<String>,
}

/// The whole diagnosis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Always `biodyn-diagnosis/1`.
    pub schema: &'static str,
    /// Dataset name.
    pub dataset: String,
    /// Base model.
    pub model: String,
    /// A catalogue name, `none` or `unexplained`.
    pub verdict: String,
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
    /// Model evaluations spent on fits.
    pub evaluations: u64,
    /// Held-out series and spectra for [`super::plots`] (not in the JSON).
    #[serde(skip)]
    pub plot_data: PlotData,
}

fn n_eff(d: &Design, channel: &str) -> f64 {
    d.scored
        .iter()
        .position(|c| c == channel)
        .map_or(f64::NAN, |c| d.null[c].n_eff)
}

/// Scores a candidate against the base gap (rank is set by [`assemble`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn candidate(
    effect: Effect,
    k: usize,
    parameters: BTreeMap<String, Uncertain>,
    before: &Gap,
    after: Gap,
    d: &Design,
    amplitude: &AmplitudeDrift,
    coherence: &BTreeMap<String, Vec<BandCoherence>>,
) -> Candidate {
    let mut channels = BTreeMap::new();
    let (mut lr, mut closed, mut above, mut total_n) = (0.0, 0.0, 0.0, 0.0);
    for (name, b) in &before.channels {
        let a = &after.channels[name];
        let ne = n_eff(d, name);
        lr += ne * (b.energy / a.energy).ln();
        total_n += ne;
        let gap_b = b.energy - b.floor_energy;
        closed += if gap_b > 0.0 {
            b.energy - a.energy
        } else {
            0.0
        };
        above += gap_b.max(0.0);
        channels.insert(
            name.clone(),
            ChannelShrink {
                pcc_before: b.pcc,
                pcc_after: a.pcc,
                rmsd_before: b.rmsd,
                rmsd_after: a.rmsd,
                noise_floor_rmsd: b.noise_floor_rmsd,
                gap_closed_fraction: if gap_b > 0.0 {
                    (b.energy - a.energy) / gap_b
                } else {
                    f64::NAN
                },
            },
        );
    }
    let lr_critical = stats::lr_critical(k);
    let mut flags = Vec::new();
    if let Some(expected) = candidates::expected_channels(effect) {
        let shows = expected
            .iter()
            .any(|c| before.channels.get(*c).is_some_and(|g| g.significant));
        if !shows {
            flags.push(format!(
                "EFFECTS.md expects it on {} but that channel has no gap above the floor",
                expected.join(", ")
            ));
        }
        let most = channels
            .iter()
            .max_by(|a, b| {
                let ea = before.channels[a.0].energy - after.channels[a.0].energy;
                let eb = before.channels[b.0].energy - after.channels[b.0].energy;
                ea.total_cmp(&eb)
            })
            .map(|(n, _)| n.clone());
        if let Some(m) = most {
            if !expected.contains(&m.as_str()) {
                flags.push(format!(
                    "closes most on {m}, EFFECTS.md expects {}",
                    expected.join(", ")
                ));
            }
        }
    }
    // Coherent share of the above-floor residual in the bands holding the gap.
    let top_coherent: Vec<f64> = before
        .top_bands
        .iter()
        .filter_map(|cell| {
            coherence
                .get(&cell.channel)?
                .iter()
                .find(|b| b.band == cell.place)
                .map(|b| b.coherent_fraction)
        })
        .filter(|v| v.is_finite())
        .collect();
    if !top_coherent.is_empty() {
        let mean = top_coherent.iter().sum::<f64>() / top_coherent.len() as f64;
        if candidates::is_linear(effect) && mean < 0.5 {
            flags.push(format!(
                "linear effect, but only {:.0} % of the above-floor residual in the gap's bands is coherent with the input",
                100.0 * mean
            ));
        }
    }
    if !candidates::is_linear(effect) && !amplitude.significant {
        flags
            .push("nonlinear effect, but no base parameter drifts with excitation strength".into());
    }
    if matches!(effect, Effect::SeatNonlinearity | Effect::SeatSeparation)
        && !before.top_windows.is_empty()
        && !before
            .top_windows
            .iter()
            .any(|c| c.place == "impact" || c.place == "first-rebound")
    {
        flags.push("the gap is not in the impact or first-rebound windows".into());
    }
    Candidate {
        rank: 0,
        effect: effect.name().to_string(),
        extra_parameters: k,
        parameters,
        channels,
        gap_closed_fraction: if above > 0.0 {
            closed / above
        } else {
            f64::NAN
        },
        lr_statistic: lr,
        lr_critical,
        significant: lr > lr_critical,
        score: lr - k as f64 * total_n.ln(),
        signature_flags: flags,
        remaining: Remaining {
            top_windows: after.top_windows,
            top_bands: after.top_bands,
            channels: after.channels,
        },
    }
}

fn place(cells: &[Cell]) -> String {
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

/// Ranks the candidates, decides the verdict and assembles the report.
#[allow(clippy::too_many_arguments)]
pub(super) fn assemble(
    d: &Design,
    model: &str,
    gap: Gap,
    base_parameters: BTreeMap<String, Uncertain>,
    coherence: BTreeMap<String, Vec<BandCoherence>>,
    amplitude: AmplitudeDrift,
    mut cands: Vec<Candidate>,
    reference: Option<Candidate>,
    evaluations: u64,
    plot_data: PlotData,
) -> Diagnosis {
    cands.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.effect.cmp(&b.effect)));
    for (i, c) in cands.iter_mut().enumerate() {
        c.rank = i + 1;
    }
    let gap_channels: Vec<&String> = gap
        .channels
        .iter()
        .filter(|(_, g)| g.significant)
        .map(|(n, _)| n)
        .collect();
    let best = cands.iter().find(|c| c.significant);
    let (verdict, reason) = if gap_channels.is_empty() {
        (
            "none".to_string(),
            format!(
                "no channel's held-out residual exceeds its noise floor ({})",
                gap.channels
                    .iter()
                    .map(|(n, g)| format!("{n}: Q = {:.2} <= {:.2}", g.q, g.q_critical))
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        )
    } else if let Some(c) = best {
        let left: Vec<&String> = c
            .remaining
            .channels
            .iter()
            .filter(|(_, g)| g.significant)
            .map(|(n, _)| n)
            .collect();
        let tail = if left.is_empty() {
            "; what remains is at the noise floor".to_string()
        } else {
            format!(
                "; a gap above the floor remains on {} at {}",
                left.iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                place(&c.remaining.top_windows)
            )
        };
        (
            c.effect.clone(),
            format!(
                "gap above the floor on {}; {} closes {:.0} % of it on held-out data (LR = {:.1} > {:.1}){tail}",
                gap_channels.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "),
                c.effect,
                100.0 * c.gap_closed_fraction,
                c.lr_statistic,
                c.lr_critical
            ),
        )
    } else {
        (
            "unexplained".to_string(),
            format!(
                "gap above the floor on {} at {} / {}, and no candidate reduces the held-out residual significantly",
                gap_channels.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "),
                place(&gap.top_windows),
                place(&gap.top_bands)
            ),
        )
    };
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
        lr_critical: (1..=3).map(|k| (k, stats::lr_critical(k))).collect(),
        drift_t_critical: amplitude.t_critical,
        rules: vec![
            "gap on a channel: Q = sum(residual^2) / sum(SE^2) of the held-out test averages exceeds the 1 - alpha/channels quantile of Q over random split-half differences (pure trial scatter)".into(),
            "candidate significant: held-out LR = sum_c n_eff,c ln(E_base,c / E_cand,c) exceeds chi2(1 - alpha/5, extra parameters); n_eff,c = 2 / var(Q_null,c)".into(),
            "rank: LR - extra parameters * ln(sum n_eff) (BIC-like)".into(),
            "verdict: none if no channel has a gap; else the best-ranked significant candidate; else unexplained".into(),
            "drift: within-subject slope of ln(parameter) on ln(peak input) over per-trial refits, |t| above the two-sided alpha/parameters normal quantile".into(),
        ],
    };
    Diagnosis {
        schema: SCHEMA,
        dataset: d.store.index().dataset.clone(),
        model: model.to_string(),
        verdict,
        verdict_reason: reason,
        holdout: Holdout {
            scheme: "held-out trials: per subject, the 1st, 3rd, 5th... trials (manifest order) are fitted, the 2nd, 4th... scored".into(),
            subjects: d.subjects.len(),
            skipped: d.skipped.clone(),
            fit_trials,
            test_trials,
        },
        tests,
        gap,
        base_parameters,
        coherence,
        amplitude,
        candidates: cands,
        reference,
        evaluations,
        plot_data,
    }
}

impl Diagnosis {
    /// The readable summary.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Diagnosis of {} with {} ({} subjects, {} trials fitted / {} scored)",
            self.dataset,
            self.model,
            self.holdout.subjects,
            self.holdout.fit_trials,
            self.holdout.test_trials
        );
        let _ = writeln!(s, "verdict: {}", self.verdict);
        let _ = writeln!(s, "  {}", self.verdict_reason);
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
        let _ = writeln!(s, "\nCandidates (held out, best first):");
        let _ = writeln!(
            s,
            "  {:<3} {:<18} {:>2} {:>9} {:>7} {:>7}  per channel RMSD before -> after",
            "#", "effect", "k", "LR", "crit", "closed"
        );
        let row = |s: &mut String, rank: &str, c: &Candidate| {
            let ch = c
                .channels
                .iter()
                .map(|(n, v)| format!("{n} {:.4}->{:.4}", v.rmsd_before, v.rmsd_after))
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                s,
                "  {:<3} {:<18} {:>2} {:>9.1} {:>7.1} {:>6.0}%  {}{}",
                rank,
                c.effect,
                c.extra_parameters,
                c.lr_statistic,
                c.lr_critical,
                100.0 * c.gap_closed_fraction,
                ch,
                if c.significant { "" } else { "  (n.s.)" }
            );
            for f in &c.signature_flags {
                let _ = writeln!(s, "      flag: {f}");
            }
        };
        for c in &self.candidates {
            row(&mut s, &c.rank.to_string(), c);
        }
        if let Some(r) = &self.reference {
            let _ = writeln!(
                s,
                "\nReference (the key's effect refitted from its true values; not in the verdict):"
            );
            row(&mut s, "ref", r);
        }
        s
    }
}
