//! One candidate judged against the base model on the test halves: the
//! share of the gap it closes (to a correct model's level, and to the
//! floor), its held-out likelihood-ratio test and the signature flags
//! EFFECTS.md gives for it.

use super::analysis::Gap;
use super::base::Base;
use super::design::Design;
use super::report::{Candidate, ChannelShrink, PairTest, Remaining};
use super::score::{fitted, take_best, Fit, Predictions};
use crate::diagnose::candidates;
use crate::diagnose::context::Context;
use crate::diagnose::error::DiagnoseError;
use crate::diagnose::report::{CandidateEffect, ChannelGap};
use crate::diagnose::shrink::{self, Levels, Shrink};
use crate::diagnose::stats;
use crate::fit::{ModelSpec, Polished};
use crate::model::effects::Effect;
use std::collections::BTreeMap;

/// The held-out likelihood-ratio test of a candidate against the base model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct LrTest {
    /// `Σ_c n_eff,c · ln(E_base,c / E_cand,c)` over the scored channels.
    pub statistic: f64,
    /// χ²(1 − α_LR/5, k) for `k` extra parameters ([`stats::lr_critical`]).
    pub critical: f64,
    /// `statistic > critical`.
    pub significant: bool,
    /// Ranking score `statistic − k · ln(Σ n_eff)` (BIC-like).
    pub score: f64,
}

/// The likelihood-ratio test of a model with `k` extra parameters whose
/// held-out gap per channel is `after`, against a nested one's `before`.
fn lr_test(
    d: &Design,
    before: &BTreeMap<String, ChannelGap>,
    after: &BTreeMap<String, ChannelGap>,
    k: usize,
) -> LrTest {
    let (mut statistic, mut total_n) = (0.0, 0.0);
    for (name, b) in before {
        let a = &after[name];
        let ne = d.n_eff(name);
        statistic += ne * (b.energy / a.energy).ln();
        total_n += ne;
    }
    let critical = stats::lr_critical(k);
    LrTest {
        statistic,
        critical,
        significant: statistic > critical,
        score: statistic - k as f64 * total_n.ln(),
    }
}

/// Per channel the base gap `before` and the candidate's `fit`, and all
/// channels pooled: the share closed of the gap to the correct-model level
/// of `d`'s null ([`shrink`]), and the share of the above-floor energy.
fn shrinks(d: &Design, before: &Gap, fit: &Fit) -> (BTreeMap<String, ChannelShrink>, Shares) {
    let after = &fit.after;
    let mut channels = BTreeMap::new();
    let mut levels = Vec::new();
    let (mut closed, mut above) = (0.0, 0.0);
    for (name, b) in &before.channels {
        let a = &after.channels[name];
        let correct = d
            .null_of(name)
            .map_or(&[][..], |n| n.expected_energy.as_slice());
        let level = Levels {
            base: &b.subject_energy,
            with: &a.subject_energy,
            correct,
        };
        let s = shrink::shrink(&[level]);
        levels.push(level);
        let gap_b = b.energy - b.floor_energy;
        if gap_b > 0.0 {
            closed += b.energy - a.energy;
        }
        above += gap_b.max(0.0);
        let correct_energy: f64 = correct.iter().sum();
        channels.insert(
            name.clone(),
            ChannelShrink {
                pcc_before: b.pcc,
                pcc_after: a.pcc,
                rmsd_before: b.rmsd,
                rmsd_after: a.rmsd,
                noise_floor_rmsd: b.noise_floor_rmsd,
                correct_model_rmsd: b.rmsd * (correct_energy / b.energy).sqrt(),
                gap_closed_fraction: s.fraction,
                gap_closed_interval: s.interval,
                gap_closed_fraction_vs_floor: if gap_b > 0.0 {
                    (b.energy - a.energy) / gap_b
                } else {
                    f64::NAN
                },
            },
        );
    }
    let shares = Shares {
        correct: shrink::shrink(&levels),
        vs_floor: if above > 0.0 {
            closed / above
        } else {
            f64::NAN
        },
    };
    (channels, shares)
}

/// A candidate's pooled shares of the gap closed.
struct Shares {
    /// Against the correct-model level, with its interval.
    correct: Shrink,
    /// Against the floor.
    vs_floor: f64,
}

/// Where the data lack the signature EFFECTS.md gives for `effect`
/// (`channels`: the candidate's shrinks).
fn signature_flags(
    effect: Effect,
    base: &Base,
    after: &Gap,
    channels: &BTreeMap<String, ChannelShrink>,
) -> Vec<String> {
    let before = &base.gap;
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
            base.coherence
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
    if !candidates::is_linear(effect) && !base.amplitude.significant {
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
    flags
}

/// Scores a candidate against the base: the share of the gap it closes,
/// its [`lr_test`] and its signature flags (rank is set by
/// [`super::verdict::rank`]).
pub(super) fn candidate(d: &Design, base: &Base, effect: Effect, fit: Fit) -> Candidate {
    let (channels, shares) = shrinks(d, &base.gap, &fit);
    let lr = lr_test(d, &base.gap.channels, &fit.after.channels, fit.extra);
    let signature_flags = signature_flags(effect, base, &fit.after, &channels);
    Candidate {
        rank: 0,
        effect: effect.into(),
        extra_parameters: fit.extra,
        parameters: fit.parameters,
        channels,
        gap_closed_fraction: shares.correct.fraction,
        gap_closed_interval: shares.correct.interval,
        gap_closed_fraction_vs_floor: shares.vs_floor,
        lr_statistic: lr.statistic,
        lr_critical: lr.critical,
        significant: lr.significant,
        score: lr.score,
        signature_flags,
        remaining: Remaining {
            top_windows: fit.after.top_windows,
            top_bands: fit.after.top_bands,
            channels: fit.after.channels,
        },
    }
}

/// A fitted pair of effects scored like a candidate: named `a+b`, with the
/// signature flags of both (each prefixed by its effect).
pub(super) fn pair_candidate(
    d: &Design,
    base: &Base,
    (a, b): (Effect, Effect),
    fit: Fit,
) -> Candidate {
    let flags_b = {
        let (channels, _) = shrinks(d, &base.gap, &fit);
        signature_flags(b, base, &fit.after, &channels)
    };
    let mut c = candidate(d, base, a, fit);
    c.effect = CandidateEffect::Pair(a, b);
    c.signature_flags = c
        .signature_flags
        .iter()
        .map(|f| format!("{}: {f}", a.name()))
        .chain(flags_b.iter().map(|f| format!("{}: {f}", b.name())))
        .collect();
    c
}

/// The best pair against `single`, the best-ranked candidate it was built
/// from: is the second effect needed on held-out data?
pub(super) fn pair_test(d: &Design, single: (Effect, &Candidate), pair: &Candidate) -> PairTest {
    let (effect, single) = single;
    let k = pair
        .extra_parameters
        .saturating_sub(single.extra_parameters);
    let lr = lr_test(
        d,
        &single.remaining.channels,
        &pair.remaining.channels,
        k.max(1),
    );
    PairTest {
        single: effect,
        lr_statistic: lr.statistic,
        lr_critical: lr.critical,
        significant: lr.significant,
    }
}

/// A candidate scored and judged: with its held-out predictions.
type Judged = (Candidate, Predictions);

/// Stage 4: one fitted effect `e` (its model `spec` with `names` free; its
/// polishes, one per subject, taken from `results`) scored on the test
/// halves and judged against the base; with its held-out predictions.
pub(super) fn score_fitted(
    cx: &Context,
    d: &Design,
    base: &Base,
    (e, spec, names): (Effect, &ModelSpec, &[String]),
    results: &mut impl Iterator<Item = Polished>,
) -> Result<Judged, DiagnoseError> {
    let best = take_best(d, results)?;
    let (fit, model) = fitted(cx, d, spec, names, &best)?;
    Ok((candidate(d, base, e, fit), model))
}
