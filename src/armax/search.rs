//! Order selection over candidate ARMAX fits (MATLAB `selstruc`-style ranking by AIC or BIC, or
//! by one-step prediction loss on held-out trials). Fitting the candidates is the caller's job
//! (e.g. distributed over workers, each calling [`super::fit`]).

use super::{ArmaxError, ArmaxFit, Orders};
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;

/// What to rank candidates by (lower is better for all three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Criterion {
    /// [`ArmaxFit::aic`].
    Aic,
    /// [`ArmaxFit::bic`].
    Bic,
    /// [`ArmaxFit::held_out_loss`].
    HeldOut,
}

/// One candidate's place in a ranking.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ranked {
    /// Index into the candidate slice.
    pub index: usize,
    /// Its orders.
    pub orders: Orders,
    /// Its score under the criterion.
    pub score: f64,
}

/// Ranks candidates best first: by score (NaN last), then fewer parameters, then orders, then index,
/// so equal inputs always give the same order.
///
/// Errors: for AIC/BIC, candidates scored on different numbers of prediction errors (fit them with
/// `ArmaxOptions::start = Some(common_start(..))`); for HeldOut, a candidate without a held-out loss.
pub fn rank(candidates: &[ArmaxFit], criterion: Criterion) -> Result<Vec<Ranked>, ArmaxError> {
    let mut ranked = Vec::with_capacity(candidates.len());
    for (index, fit) in candidates.iter().enumerate() {
        let score = match criterion {
            Criterion::Aic => fit.aic,
            Criterion::Bic => fit.bic,
            Criterion::HeldOut => fit
                .held_out_loss
                .ok_or_else(|| ArmaxError::HeldOutMissing {
                    index,
                    orders: fit.orders.to_string(),
                })?,
        };
        if criterion != Criterion::HeldOut && fit.n_samples != candidates[0].n_samples {
            return Err(ArmaxError::IncomparableCandidates {
                index,
                orders: fit.orders.to_string(),
                n_samples: fit.n_samples,
                expected: candidates[0].n_samples,
            });
        }
        ranked.push(Ranked {
            index,
            orders: fit.orders,
            score,
        });
    }
    let key = |r: &Ranked| {
        if r.score.is_nan() {
            f64::INFINITY
        } else {
            r.score
        }
    };
    ranked.sort_by(|x, y| {
        key(x)
            .total_cmp(&key(y))
            .then(x.score.is_nan().cmp(&y.score.is_nan()))
            .then(x.orders.parameters().cmp(&y.orders.parameters()))
            .then(x.orders.cmp(&y.orders))
            .then(x.index.cmp(&y.index))
    });
    Ok(ranked)
}

/// Every combination of the given order ranges, in `na, nb, nc, nk` lexicographic order.
pub fn grid(
    na: RangeInclusive<usize>,
    nb: RangeInclusive<usize>,
    nc: RangeInclusive<usize>,
    nk: RangeInclusive<usize>,
) -> Vec<Orders> {
    let mut out = Vec::new();
    for a in na {
        for b in nb.clone() {
            for c in nc.clone() {
                for k in nk.clone() {
                    out.push(Orders {
                        na: a,
                        nb: b,
                        nc: c,
                        nk: k,
                    });
                }
            }
        }
    }
    out
}

/// The largest [`Orders::initial_samples`] of a grid: the common `start` that makes AIC/BIC of
/// all its candidates comparable (0 for an empty grid).
pub fn common_start(grid: &[Orders]) -> usize {
    grid.iter().map(Orders::initial_samples).max().unwrap_or(0)
}
