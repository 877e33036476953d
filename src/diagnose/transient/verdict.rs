//! The judgement of a diagnosis: the ranking of the candidates (each
//! tested against the base model by `candidate.rs`), the runner-up test
//! and the rule that names an effect (or `none`, or `unexplained`).
//!
//! A gap is shown when the gap test finds a channel's held-out residual
//! above its floor *or* a candidate's held-out LR test is significant
//! ([`gap_shown`]): both test the same null (the base model is right), the
//! LR test directed at one form and so the more powerful where that form
//! is right (e.g. a seat that lifts off on a few trials: Q 3.54 against a
//! critical 4.00 on the head, while the seat-separation candidate's LR was
//! 17.6 against 9.5). Each family is tested at half the family-wise α
//! ([`stats::GAP_ALPHA`], [`stats::LR_ALPHA`]), so that a correct base model
//! is called anything but `none` with probability at most α.
//!
//! The rule (an honest verdict): an effect is named only when it
//! explains the larger part of the gap — it closes at least
//! [`NAME_MIN_CLOSED`] of the gap between the base model's held-out
//! residual and what a correct model leaves ([`crate::diagnose::shrink`])
//! *and* its held-out LR test is significant. Otherwise the verdict is
//! `unexplained`, with the partial candidates and what each closes. When no
//! single significant effect leaves every channel's held-out gap within
//! its null (`Q` at most its critical value: what a correct model leaves),
//! the best two combinable singles are fitted together
//! ([`pair_wanted`]) and the pair is reported with how far it shrinks the
//! gap. The pair is the verdict (`a+b`) when the second effect is needed
//! (its held-out LR over the first alone is significant), the pair leaves
//! every channel within its null and it closes at least
//! [`NAME_MIN_CLOSED`]: two effects at once are then named as two, not as
//! the first alone.

use super::analysis::Gap;
use super::design::Design;
use super::report::{place, Candidate, PairTest, RunnerUp};
use crate::diagnose::report::{CandidateEffect, Verdict};
use crate::diagnose::stats::{self, NAME_MIN_CLOSED};
use crate::model::effects::Effect;
use std::collections::BTreeMap;

/// Vuong's test of the best-ranked candidate against the next one (to say
/// so when two candidates cannot be told apart). `ranked` as from
/// [`rank`], `energies[i][subject][k]` candidate i's held-out residual
/// energy per subject on scored channel `channels[k]`; `None` without a gap
/// or with fewer than two candidates or subjects.
///
/// With channel c's Gaussian log-likelihood at its pooled variance
/// `E_c / N_c` and `n_eff,c` independent samples, subject s's share of the
/// leader-minus-runner-up log-likelihood is
/// `D_s = Σ_c n_eff,c/2 · [ln(E_b,c / E_a,c) / S + E_b,s,c / E_b,c − E_a,s,c / E_a,c]`;
/// `Σ_s D_s` is half the LR difference; its SE is `sd(D_s)·√S` (Vuong
/// 1989, *Econometrica* 57). Without the ranking's parameter penalty (the
/// Schwarz correction): two forms that predict nearly alike give a small
/// `sd(D_s)`, and the penalty alone — a choice of the ranking, not
/// evidence of the data — would then "tell them apart".
pub(super) fn runner_up(
    d: &Design,
    gap: &Gap,
    ranked: &[(Effect, Candidate)],
    energies: &[Vec<Vec<f64>>],
    channels: &[String],
) -> Option<RunnerUp> {
    let subjects = energies.first().map_or(0, Vec::len);
    if !gap_shown(gap, ranked) || ranked.len() < 2 || subjects < 2 {
        return None;
    }
    let n: Vec<f64> = channels.iter().map(|c| d.n_eff(c)).collect();
    let share = subject_shares(&n, &energies[0], &energies[1]);
    let (_, sd) = stats::mean_sd(&share);
    let z = share.iter().sum::<f64>() / (sd * (subjects as f64).sqrt());
    let critical = stats::z_critical(1);
    Some(RunnerUp {
        leader: ranked[0].0,
        effect: ranked[1].0,
        vuong_z: z,
        critical,
        distinguishable: z.abs() > critical,
    })
}

/// The ranking settled by the held-out likelihood: when the runner-up
/// fits the test halves significantly better than the leader ([`runner_up`]'s
/// z below −critical), it leads — the score's parameter penalty picks the
/// simpler of two forms the data do not tell apart, but on held-out data an
/// extra parameter cannot buy a better fit by overfitting, so it does not
/// overrule a significant difference. `energies` by effect as in
/// [`runner_up`], at least for the two best-ranked. Returns the ranking and the (new) leader's [`runner_up`].
pub(super) fn settle(
    d: &Design,
    gap: &Gap,
    mut ranked: Vec<(Effect, Candidate)>,
    energies: &BTreeMap<Effect, Vec<Vec<f64>>>,
    channels: &[String],
) -> (Vec<(Effect, Candidate)>, Option<RunnerUp>) {
    let test = |r: &[(Effect, Candidate)]| {
        let e: Vec<Vec<Vec<f64>>> = r
            .iter()
            .take(2)
            .filter_map(|(e, _)| energies.get(e).cloned())
            .collect();
        if e.len() < 2 {
            return None;
        }
        runner_up(d, gap, r, &e, channels)
    };
    let first = test(&ranked);
    if first
        .as_ref()
        .is_some_and(|r| r.distinguishable && r.vuong_z < 0.0)
    {
        ranked.swap(0, 1);
        for (i, (_, c)) in ranked.iter_mut().enumerate() {
            c.rank = i + 1;
        }
        let second = test(&ranked);
        return (ranked, second);
    }
    (ranked, first)
}

/// Each subject's share `D_s` of the log-likelihood of `a` minus `b` (see
/// [`runner_up`]): `a[s][k]`, `b[s][k]` the held-out residual energies of
/// subject s on channel k, `n_eff[k]` its effective samples.
fn subject_shares(n_eff: &[f64], a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<f64> {
    let total = |e: &[Vec<f64>], k: usize| e.iter().map(|s| s[k]).sum::<f64>();
    let ns = a.len() as f64;
    (0..a.len())
        .map(|s| {
            n_eff
                .iter()
                .enumerate()
                .map(|(k, n)| {
                    let (ta, tb) = (total(a, k), total(b, k));
                    0.5 * n * ((tb / ta).ln() / ns + b[s][k] / tb - a[s][k] / ta)
                })
                .sum()
        })
        .collect()
}

/// Ranks the scored candidates: by score, ties by name; sets `rank`.
pub(super) fn rank(mut cands: Vec<(Effect, Candidate)>) -> Vec<(Effect, Candidate)> {
    cands.sort_by(|(ea, a), (eb, b)| ranking((a.score, *ea), (b.score, *eb)));
    for (i, (_, c)) in cands.iter_mut().enumerate() {
        c.rank = i + 1;
    }
    cands
}

/// The order of two candidates by (score, effect): the higher score first;
/// equal scores by the effect's name (not [`Effect`]'s declaration order).
fn ranking((sa, ea): (f64, Effect), (sb, eb): (f64, Effect)) -> std::cmp::Ordering {
    sb.total_cmp(&sa).then_with(|| ea.name().cmp(eb.name()))
}

/// Whether the data show a gap (the module doc): some channel's held-out
/// `Q` above its critical value, or some candidate significant.
pub(super) fn gap_shown(gap: &Gap, ranked: &[(Effect, Candidate)]) -> bool {
    gap.channels.values().any(|g| g.significant) || ranked.iter().any(|(_, c)| c.significant)
}

/// The pair rule: the second effect is needed (`t` significant), the
/// pair is significant against the base model, leaves every channel
/// within its null and closes at least [`NAME_MIN_CLOSED`] of the gap.
fn pair_named(p: &Candidate, t: &PairTest) -> bool {
    t.significant && leaves_null(p) && p.significant && p.gap_closed_fraction >= NAME_MIN_CLOSED
}

/// Whether `c` leaves every scored channel within its null (no `Q` above its critical value).
fn leaves_null(c: &Candidate) -> bool {
    c.remaining.channels.values().all(|g| !g.significant)
}

/// Two effects that change the same part of the model cannot be fitted
/// together: both seat effects replace the seat link's spring.
fn combinable(a: Effect, b: Effect) -> bool {
    let seat = |e| matches!(e, Effect::SeatNonlinearity | Effect::SeatSeparation);
    a != b && !(seat(a) && seat(b))
}

/// The pair to fit when there is a gap and no single significant candidate
/// leaves every channel within its null: the best-ranked single and, in
/// rank order, the others that may combine with it (`ranked` as from
/// [`rank`]); the caller takes the first whose model builds.
pub(super) fn pair_wanted(
    gap: &Gap,
    ranked: &[(Effect, Candidate)],
) -> Option<(Effect, Vec<Effect>)> {
    if !gap_shown(gap, ranked) || ranked.iter().any(|(_, c)| c.significant && leaves_null(c)) {
        return None;
    }
    let (first, rest) = ranked.split_first()?;
    let seconds: Vec<Effect> = rest
        .iter()
        .map(|(e, _)| *e)
        .filter(|e| combinable(first.0, *e))
        .collect();
    Some((first.0, seconds))
}

/// Applies the verdict rule to the ranked candidates (from [`rank`]):
/// `none` if no gap is shown ([`gap_shown`]); else the pair (when fitted,
/// with its test against its single) if it passes the pair rule
/// ([`pair_named`]); else the best-ranked candidate that is significant
/// and closes at least [`NAME_MIN_CLOSED`] of the gap; else `unexplained`,
/// naming the partial candidates. A pair that is not named is quoted in
/// the reason, and so is a named effect's tie with the runner-up
/// (`runner_up`, from [`runner_up`]). Returns the candidates best first and
/// the verdict with its reason.
///
/// A tie does not change the verdict: the named effect still meets the
/// rule (it is significant and closes the larger part of the gap), and the
/// runner-up's fit being as good is a statement about the data (they do
/// not separate the two forms), which the reason and `runner_up` make; an
/// `unexplained` would hide that the gap is explained, by either form.
pub(super) fn judge(
    gap: &Gap,
    ranked: Vec<(Effect, Candidate)>,
    pair: Option<(&Candidate, &PairTest)>,
    runner_up: Option<&RunnerUp>,
) -> (Vec<Candidate>, (Verdict, String)) {
    let named_pair = pair.filter(|&(p, t)| pair_named(p, t));
    let pair_tail = pair.map_or(String::new(), |(p, t)| {
        let left = if leaves_null(p) {
            "leaving no channel above its null".to_string()
        } else {
            format!("a gap remaining at {}", place(&p.remaining.top_windows))
        };
        format!(
            "; no single effect leaves every channel within its null: the best pair {}, {left}; over {} alone LR = {:.1} {} {:.1}",
            closes(p),
            t.single,
            t.lr_statistic,
            if t.significant { ">" } else { "<=" },
            t.lr_critical
        )
    });
    let best = ranked
        .iter()
        .find(|(_, c)| c.significant && c.gap_closed_fraction >= NAME_MIN_CLOSED);
    let (verdict, reason) = if !gap_shown(gap, &ranked) {
        (
            Verdict::None,
            format!(
                "no channel's held-out residual exceeds its noise floor ({}) and no candidate is significant",
                q_list(gap)
            ),
        )
    } else if let Some((p, t, CandidateEffect::Pair(a, b))) =
        named_pair.map(|(p, t)| (p, t, p.effect))
    {
        (Verdict::Pair(a, b), pair_reason(gap, &ranked, p, t))
    } else if let Some((e, c)) = best {
        let tie = runner_up.filter(|r| !r.distinguishable && r.leader == *e);
        let reason = format!(
            "{}; {}{pair_tail}",
            shown(gap, &ranked),
            named_reason(c, tie)
        );
        (Verdict::Effect(*e), reason)
    } else {
        (
            Verdict::Unexplained,
            unexplained_reason(gap, &ranked, &pair_tail),
        )
    };
    (
        ranked.into_iter().map(|(_, c)| c).collect(),
        (verdict, reason),
    )
}

/// The channels' names, comma-separated.
fn names(v: &[&String]) -> String {
    v.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
}

/// What `c` closes, with its LR test.
fn closes(c: &Candidate) -> String {
    format!(
        "{} closes {}{} (LR = {:.1} {} {:.1})",
        c.effect,
        percent(c.gap_closed_fraction),
        interval(c.gap_closed_interval),
        c.lr_statistic,
        if c.significant { ">" } else { "<=" },
        c.lr_critical
    )
}

/// Every channel's `Q` against its critical value.
fn q_list(gap: &Gap) -> String {
    gap.channels
        .iter()
        .map(|(n, g)| format!("{n}: Q = {:.2} <= {:.2}", g.q, g.q_critical))
        .collect::<Vec<_>>()
        .join("; ")
}

/// Where the gap shows: the channels above their floor, or (none being)
/// the significant candidates' LR tests.
fn shown(gap: &Gap, ranked: &[(Effect, Candidate)]) -> String {
    let gap_channels: Vec<&String> = gap
        .channels
        .iter()
        .filter(|(_, g)| g.significant)
        .map(|(n, _)| n)
        .collect();
    if gap_channels.is_empty() {
        let by: Vec<String> = ranked
            .iter()
            .filter(|(_, c)| c.significant)
            .map(|(_, c)| closes(c))
            .collect();
        format!(
            "no channel's held-out residual exceeds its noise floor alone ({}), but the held-out LR test rejects the base model: {}",
            q_list(gap),
            by.join("; ")
        )
    } else {
        format!("gap above the floor on {}", names(&gap_channels))
    }
}

/// The reason's part for the named candidate `c`: what it closes, what
/// remains and, with `tie`, the runner-up it is not told apart from.
fn named_reason(c: &Candidate, tie: Option<&RunnerUp>) -> String {
    let left: Vec<&String> = c
        .remaining
        .channels
        .iter()
        .filter(|(_, g)| g.significant)
        .map(|(n, _)| n)
        .collect();
    let mut tail = if left.is_empty() {
        "; what remains is what a correct model leaves (every channel's Q within its null)"
            .to_string()
    } else {
        format!(
            "; a gap above the floor remains on {} at {}",
            names(&left),
            place(&c.remaining.top_windows)
        )
    };
    if let Some(r) = tie {
        tail.push_str(&format!(
            "; not told apart from {} on held-out data (Vuong z = {:.2}, |z| <= {:.2})",
            r.effect, r.vuong_z, r.critical
        ));
    }
    format!("{}{tail}", named_share(c))
}

/// What named candidate `c` (a single or a pair) closes, against a correct
/// model's level and against the floor, with its LR test.
fn named_share(c: &Candidate) -> String {
    format!(
        "{} closes {}{} of the gap a correct model closes on held-out data ({} of the above-floor gap; LR = {:.1} > {:.1})",
        c.effect,
        percent(c.gap_closed_fraction),
        interval(c.gap_closed_interval),
        percent(c.gap_closed_fraction_vs_floor),
        c.lr_statistic,
        c.lr_critical
    )
}

/// `v` as a whole percentage.
fn percent(v: f64) -> String {
    format!("{:.0} %", 100.0 * v)
}

/// ` (95 % CI lo–hi %)`, or nothing when the interval is undefined.
fn interval([lo, hi]: [f64; 2]) -> String {
    if lo.is_finite() && hi.is_finite() {
        format!(" (95 % CI {:.0}–{:.0} %)", 100.0 * lo, 100.0 * hi)
    } else {
        String::new()
    }
}

/// The reason of a pair verdict: the pair `p` with its test `t`.
fn pair_reason(gap: &Gap, ranked: &[(Effect, Candidate)], p: &Candidate, t: &PairTest) -> String {
    format!(
        "{}; no single effect leaves every channel within its null; {}, needs both effects (over {} alone LR = {:.1} > {:.1}) and leaves every channel within its null",
        shown(gap, ranked),
        named_share(p),
        t.single,
        t.lr_statistic,
        t.lr_critical
    )
}

/// The reason of an `unexplained` verdict: where the gap lies and the
/// partial candidates.
fn unexplained_reason(gap: &Gap, ranked: &[(Effect, Candidate)], pair_tail: &str) -> String {
    let partial: Vec<String> = ranked
        .iter()
        .filter(|(_, c)| c.gap_closed_fraction > 0.0)
        .take(3)
        .map(|(_, c)| closes(c))
        .collect();
    format!(
        "{} at {} / {}, and no candidate both closes {:.0} % of the gap to a correct model's level and is significant ({}){pair_tail}",
        shown(gap, ranked),
        place(&gap.top_windows),
        place(&gap.top_bands),
        100.0 * NAME_MIN_CLOSED,
        if partial.is_empty() {
            "none closes any of it".to_string()
        } else {
            format!("partial: {}", partial.join("; "))
        }
    )
}

#[cfg(test)]
mod tests {
    use super::{ranking, subject_shares};
    use crate::model::effects::Effect;
    use std::cmp::Ordering;

    #[test]
    fn ties_rank_by_name() {
        // Declared before head-rotation, named after it.
        let (seat, head) = (Effect::SeatNonlinearity, Effect::HeadRotation);
        assert!(seat < head);
        assert_eq!(ranking((0.5, head), (0.5, seat)), Ordering::Less);
        assert_eq!(ranking((0.4, head), (0.5, seat)), Ordering::Greater);
    }

    #[test]
    fn subject_shares_sum_to_half_the_lr_difference() {
        // Two channels (n_eff 40 and 25), three subjects.
        let n = [40.0, 25.0];
        let a = vec![vec![1.0, 2.0], vec![1.5, 1.0], vec![0.5, 3.0]];
        let b = vec![vec![2.0, 2.5], vec![1.0, 1.5], vec![2.5, 3.5]];
        let d = subject_shares(&n, &a, &b);
        // Pooled: LR_a − LR_b = Σ_c n_c ln(E_b,c / E_a,c).
        let lr = 40.0 * (5.5f64 / 3.0).ln() + 25.0 * (7.5f64 / 6.0).ln();
        assert!((d.iter().sum::<f64>() - 0.5 * lr).abs() < 1e-12);
        // Subject 1 of channel 0 by hand: 20·(ln(5.5/3)/3 + 2/5.5 − 1/3).
        let s0c0 = 20.0 * ((5.5f64 / 3.0).ln() / 3.0 + 2.0 / 5.5 - 1.0 / 3.0);
        let s0c1 = 12.5 * ((7.5f64 / 6.0).ln() / 3.0 + 2.5 / 7.5 - 2.0 / 6.0);
        assert!((d[0] - (s0c0 + s0c1)).abs() < 1e-12);
        // Swapping the candidates negates every share.
        let back = subject_shares(&n, &b, &a);
        assert!(d.iter().zip(&back).all(|(x, y)| (x + y).abs() < 1e-12));
    }
}
