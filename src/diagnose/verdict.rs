//! The judgement of a diagnosis: each candidate's held-out
//! likelihood-ratio test against the base model, its ranking and the rule
//! that names an effect (or `none`, or `unexplained`).

use super::analysis::{AmplitudeDrift, BandCoherence, Gap};
use super::candidates;
use super::design::Design;
use super::report::{place, Candidate, ChannelShrink, Remaining, Uncertain, Verdict};
use super::stats;
use crate::model::effects::Effect;
use std::collections::BTreeMap;

/// The held-out likelihood-ratio test of a candidate against the base model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct LrTest {
    /// `Σ_c n_eff,c · ln(E_base,c / E_cand,c)` over the scored channels.
    pub statistic: f64,
    /// χ²(1 − α/5, k) for `k` extra parameters ([`stats::lr_critical`]).
    pub critical: f64,
    /// `statistic > critical`.
    pub significant: bool,
    /// Ranking score `statistic − k · ln(Σ n_eff)` (BIC-like).
    pub score: f64,
}

/// The likelihood-ratio test of a candidate with `k` extra parameters whose
/// held-out gap is `after`, against the base model's `before`.
pub(super) fn lr_test(d: &Design, before: &Gap, after: &Gap, k: usize) -> LrTest {
    let (mut statistic, mut total_n) = (0.0, 0.0);
    for (name, b) in &before.channels {
        let a = &after.channels[name];
        let ne = n_eff(d, name);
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

/// Effective independent samples of `channel` (NaN if not scored).
fn n_eff(d: &Design, channel: &str) -> f64 {
    d.scored
        .iter()
        .position(|c| c == channel)
        .map_or(f64::NAN, |c| d.null[c].n_eff)
}

/// Scores a candidate against the base gap: the share of the gap it
/// closes, its [`lr_test`] and its signature flags (rank is set by [`judge`]).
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
    let (mut closed, mut above) = (0.0, 0.0);
    for (name, b) in &before.channels {
        let a = &after.channels[name];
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
    let lr = lr_test(d, before, &after, k);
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
        lr_statistic: lr.statistic,
        lr_critical: lr.critical,
        significant: lr.significant,
        score: lr.score,
        signature_flags: flags,
        remaining: Remaining {
            top_windows: after.top_windows,
            top_bands: after.top_bands,
            channels: after.channels,
        },
    }
}

/// Ranks the scored candidates (by score, ties by name) and applies the
/// verdict rule: `none` if no channel has a gap above its floor; else the
/// best-ranked significant candidate; else `unexplained`.
/// Returns the candidates best first and the verdict with its reason.
pub(super) fn judge(
    gap: &Gap,
    mut cands: Vec<(Effect, Candidate)>,
) -> (Vec<Candidate>, (Verdict, String)) {
    cands.sort_by(|(_, a), (_, b)| b.score.total_cmp(&a.score).then(a.effect.cmp(&b.effect)));
    for (i, (_, c)) in cands.iter_mut().enumerate() {
        c.rank = i + 1;
    }
    let gap_channels: Vec<&String> = gap
        .channels
        .iter()
        .filter(|(_, g)| g.significant)
        .map(|(n, _)| n)
        .collect();
    let best = cands.iter().find(|(_, c)| c.significant);
    let (verdict, reason) = if gap_channels.is_empty() {
        (
            Verdict::None,
            format!(
                "no channel's held-out residual exceeds its noise floor ({})",
                gap.channels
                    .iter()
                    .map(|(n, g)| format!("{n}: Q = {:.2} <= {:.2}", g.q, g.q_critical))
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        )
    } else if let Some((e, c)) = best {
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
            Verdict::Effect(*e),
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
            Verdict::Unexplained,
            format!(
                "gap above the floor on {} at {} / {}, and no candidate reduces the held-out residual significantly",
                gap_channels.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "),
                place(&gap.top_windows),
                place(&gap.top_bands)
            ),
        )
    };
    (
        cands.into_iter().map(|(_, c)| c).collect(),
        (verdict, reason),
    )
}
