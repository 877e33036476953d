//! The continuous diagnosis's verdict: `none` when no channel's `Q`
//! exceeds its critical value; else the candidate closing the largest
//! share of the gap to a correct model's level (`E_base − mean(Q*) F`,
//! pooled over channels: [`crate::diagnose::shrink`]), named when that
//! share is at least
//! [`stats::NAME_MIN_CLOSED`], else `unexplained`.

use super::report::ContinuousCandidate;
use crate::diagnose::report::{ChannelGap, Verdict};
use crate::diagnose::stats;
use std::collections::BTreeMap;

/// The verdict on the base model's held-out gap `base` and the
/// `candidates` (largest share closed first), with its reason.
pub(super) fn verdict(
    base: &BTreeMap<String, ChannelGap>,
    candidates: &[ContinuousCandidate],
) -> (Verdict, String) {
    let verdict = if !base.values().any(|c| c.significant) {
        Verdict::None
    } else {
        match candidates.first() {
            Some(c) if c.gap_closed_fraction >= stats::NAME_MIN_CLOSED => Verdict::Effect(c.effect),
            _ => Verdict::Unexplained,
        }
    };
    let qs = base
        .iter()
        .map(|(c, g)| format!("{c} Q {:.2} vs {:.2}", g.q, g.q_critical))
        .collect::<Vec<_>>()
        .join(", ");
    let reason = match (verdict, candidates.first()) {
        (Verdict::None, _) => format!("no channel's gap exceeds its critical value ({qs})"),
        (_, Some(c)) => format!(
            "a gap above the floor ({qs}); {} closes {:.0} % (95 % CI {:.0}–{:.0} %) of the gap to a correct model's level",
            c.effect,
            100.0 * c.gap_closed_fraction,
            100.0 * c.gap_closed_interval[0],
            100.0 * c.gap_closed_interval[1]
        ),
        (_, None) => format!("a gap above the floor ({qs}); no candidate was fitted"),
    };
    (verdict, reason)
}
