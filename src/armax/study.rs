//! An ARMAX study of a dataset's trials (seed 003): which candidate orders,
//! which trials estimate and which score, and whether the trials can carry
//! the orders — checked before any worker starts.

use super::search::Criterion;
use super::Orders;
use crate::targets::{TargetKind, TargetStore};
use std::ops::RangeInclusive;
use std::str::FromStr;

/// Seed 003's orders `[na nb nc nk]` = `[8 8 3 2]`.
pub const SEED_ORDERS: Orders = Orders {
    na: 8,
    nb: 8,
    nc: 3,
    nk: 2,
};

/// Why a study cannot run as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// Malformed order ranges: the part and why.
    #[error("`{part}` {why}; expected e.g. na=1..10,nb=1..10,nc=0..4,nk=0..3")]
    OrdersPart {
        /// The offending `key=range`.
        part: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// Order ranges without some of the four orders.
    #[error("{} missing; expected all of na, nb, nc, nk", .0.join(", "))]
    OrdersMissing(Vec<&'static str>),
    /// A criterion name that is not one.
    #[error("expected aic, bic or held-out")]
    Criterion,
    /// A candidate without parameters.
    #[error("orders {0} have no parameters: every candidate needs na + nb + nc >= 1")]
    NoParameters(Orders),
    /// Held-out scoring with fewer than two trials.
    #[error("needs at least 2 trials (one to fit, one to score); the dataset has {0}")]
    TooFewTrials(usize),
    /// A held-out trial the dataset does not have.
    #[error("no such trial (the trials are {0:?})")]
    NoSuchTrial(Vec<String>),
    /// A trial no longer than the common start.
    #[error("trial {id} has {len} samples but orders {widest} need at least {needed} (their first {start} samples only feed the regressors)")]
    TrialTooShort {
        /// Trial id.
        id: String,
        /// Its samples.
        len: usize,
        /// The candidate needing the most initial samples.
        widest: Orders,
        /// Samples needed.
        needed: usize,
        /// The common first predicted sample.
        start: usize,
    },
    /// More parameters than prediction errors.
    #[error("orders {orders} have {parameters} parameters but the trials leave only {errors} prediction errors")]
    TooManyParameters {
        /// The candidate.
        orders: Orders,
        /// Its parameters.
        parameters: usize,
        /// Prediction errors of the trials.
        errors: usize,
    },
    /// A dataset without trials.
    #[error("the dataset has no trials")]
    NoTrials,
}

/// Inclusive ranges of `na, nb, nc, nk`, parsed from
/// `na=1..10,nb=1..10,nc=0..4,nk=0..3` (each of the four exactly once,
/// `lo..hi` inclusive or a single value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OrderRanges(pub [RangeInclusive<usize>; 4]);

impl FromStr for OrderRanges {
    type Err = StudyError;

    fn from_str(text: &str) -> Result<Self, StudyError> {
        const KEYS: [&str; 4] = ["na", "nb", "nc", "nk"];
        let mut ranges: [Option<RangeInclusive<usize>>; 4] = Default::default();
        let bad = |part: &str, why: &'static str| StudyError::OrdersPart {
            part: part.to_string(),
            why,
        };
        for part in text.split(',').map(str::trim) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| bad(part, "is not key=range"))?;
            let k = KEYS
                .iter()
                .position(|&k| k == key.trim())
                .ok_or_else(|| bad(part, "names no order (na, nb, nc or nk)"))?;
            let number = |s: &str| {
                s.trim()
                    .parse::<usize>()
                    .map_err(|_| bad(part, "has a bound that is not a whole number >= 0"))
            };
            let range = match value.split_once("..") {
                Some((lo, hi)) => number(lo)?..=number(hi)?,
                None => number(value)?..=number(value)?,
            };
            if range.is_empty() {
                return Err(bad(part, "is an empty range (low bound above high bound)"));
            }
            if ranges[k].replace(range).is_some() {
                return Err(bad(part, "repeats an order"));
            }
        }
        match ranges {
            [Some(a), Some(b), Some(c), Some(k)] => Ok(OrderRanges([a, b, c, k])),
            _ => Err(StudyError::OrdersMissing(
                (0..4)
                    .filter(|&i| ranges[i].is_none())
                    .map(|i| KEYS[i])
                    .collect(),
            )),
        }
    }
}

impl FromStr for Criterion {
    type Err = StudyError;

    /// `aic`, `bic` or `held-out`.
    fn from_str(s: &str) -> Result<Self, StudyError> {
        match s {
            "aic" => Ok(Criterion::Aic),
            "bic" => Ok(Criterion::Bic),
            "held-out" => Ok(Criterion::HeldOut),
            _ => Err(StudyError::Criterion),
        }
    }
}

impl Criterion {
    /// The name [`FromStr`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Aic => "aic",
            Criterion::Bic => "bic",
            Criterion::HeldOut => "held-out",
        }
    }
}

/// Refuses a candidate grid with a candidate of no parameters.
pub fn check_candidates(grid: &[Orders]) -> Result<(), StudyError> {
    match grid.iter().find(|o| o.parameters() == 0) {
        Some(&o) => Err(StudyError::NoParameters(o)),
        None => Ok(()),
    }
}

/// The trial targets split into estimation and held-out ones: all trials
/// estimate unless `criterion` is held-out, which holds out the trial with
/// id `held_out` (default: the last one).
pub fn split_trials(
    store: &TargetStore,
    criterion: Criterion,
    held_out: Option<&str>,
) -> Result<(Vec<usize>, Vec<usize>), StudyError> {
    let targets = &store.index().targets;
    let trials: Vec<usize> = (0..targets.len())
        .filter(|&t| targets[t].kind == TargetKind::Trial)
        .collect();
    if trials.is_empty() {
        return Err(StudyError::NoTrials);
    }
    if criterion != Criterion::HeldOut {
        return Ok((trials, Vec::new()));
    }
    if trials.len() < 2 {
        return Err(StudyError::TooFewTrials(trials.len()));
    }
    let held = match held_out {
        Some(id) => *trials
            .iter()
            .find(|&&t| targets[t].id == id)
            .ok_or_else(|| {
                StudyError::NoSuchTrial(trials.iter().map(|&t| targets[t].id.clone()).collect())
            })?,
        None => trials[trials.len() - 1],
    };
    Ok((
        trials.into_iter().filter(|&t| t != held).collect(),
        vec![held],
    ))
}

/// Refuses orders the trials cannot carry: every trial must be longer than
/// the common start, and the prediction errors must outnumber the parameters.
pub fn check_data(
    store: &TargetStore,
    trials: &[usize],
    grid: &[Orders],
    start: usize,
) -> Result<(), StudyError> {
    let targets = &store.index().targets;
    let widest = grid
        .iter()
        .copied()
        .max_by_key(Orders::initial_samples)
        .unwrap_or(SEED_ORDERS);
    for &t in trials {
        if targets[t].len <= start {
            return Err(StudyError::TrialTooShort {
                id: targets[t].id.clone(),
                len: targets[t].len,
                widest,
                needed: start + 1,
                start,
            });
        }
    }
    let errors: usize = trials.iter().map(|&t| targets[t].len - start).sum();
    match grid.iter().find(|o| o.parameters() >= errors) {
        Some(&orders) => Err(StudyError::TooManyParameters {
            orders,
            parameters: orders.parameters(),
            errors,
        }),
        None => Ok(()),
    }
}

/// Length of each end of a record that [`rest_at_both_ends`] looks at, s.
pub const REST_WINDOW_S: f64 = 0.5;

/// Share of a record's r.m.s. below which [`rest_at_both_ends`] takes an end for rest (seed 003's
/// stick rides: 0.1–0.2 at both ends; stationary random vibration stays near 1).
pub const REST_SHARE: f64 = 0.3;

/// Whether record `x` sampled at `fs_hz` rests at both ends: the r.m.s. (about the record's
/// mean) of its first and of its last [`REST_WINDOW_S`] lies below [`REST_SHARE`] times the whole
/// record's. Such a record holds a bounded run over obstacles (seed 003's stick ride: rest before
/// the first stick and after the last), not stationary vibration. False when the record is
/// shorter than three windows or has no variation.
pub fn rests_at_both_ends(x: &[f64], fs_hz: f64) -> bool {
    let window = (REST_WINDOW_S * fs_hz).round();
    if !(window >= 1.0 && (x.len() as f64) >= 3.0 * window) {
        return false;
    }
    let window = window as usize;
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let rms =
        |v: &[f64]| (v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    let whole = rms(x);
    whole > 0.0
        && rms(&x[..window]) < REST_SHARE * whole
        && rms(&x[x.len() - window..]) < REST_SHARE * whole
}

/// Whether most trials' inputs of `store` (at least half) [`rests_at_both_ends`]: a set of
/// bounded runs, one of which may have been cut short (false without trials).
pub fn rest_at_both_ends(store: &TargetStore) -> bool {
    let view = store.view();
    let fs = store.index().fs_hz;
    let trials: Vec<usize> = (0..store.index().targets.len())
        .filter(|&t| store.index().targets[t].kind == TargetKind::Trial)
        .collect();
    let resting = trials
        .iter()
        .filter(|&&t| view.input(t).is_ok_and(|x| rests_at_both_ends(x, fs)))
        .count();
    !trials.is_empty() && 2 * resting >= trials.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ranges_and_single_values() {
        let OrderRanges([a, b, c, k]) = "na=1..10, nb=2..3,nc=0..4,nk=2".parse().unwrap();
        assert_eq!((a, b, c, k), (1..=10, 2..=3, 0..=4, 2..=2));
    }

    #[test]
    fn refuses_malformed_orders() {
        for (text, why) in [
            ("na=1..3,nb=1,nc=0", "nk missing"),
            ("na=1..3,nb=1,nc=0,nk=0,na=2", "repeats an order"),
            ("na=3..1,nb=1,nc=0,nk=0", "empty range"),
            ("na=1..x,nb=1,nc=0,nk=0", "not a whole number"),
            ("nx=1,nb=1,nc=0,nk=0", "names no order"),
            ("na,nb=1,nc=0,nk=0", "is not key=range"),
        ] {
            let e = text.parse::<OrderRanges>().unwrap_err().to_string();
            assert!(e.contains(why), "{text}: {e}");
        }
    }

    #[test]
    fn criterion_names_round_trip() {
        for c in [Criterion::Aic, Criterion::Bic, Criterion::HeldOut] {
            assert_eq!(c.name().parse::<Criterion>(), Ok(c));
        }
        assert_eq!("mdl".parse::<Criterion>(), Err(StudyError::Criterion));
    }

    #[test]
    fn a_run_between_rests_rests_at_both_ends_and_stationary_vibration_does_not() {
        let fs = 62.5;
        // 8 s: quiet for 1 s, a 5 Hz stick train for 6 s, quiet again (seed 003's ride).
        let ride: Vec<f64> = (0..500)
            .map(|i| {
                let t = i as f64 / fs;
                let s = (2.0 * std::f64::consts::PI * 5.0 * t).sin();
                if (1.0..7.0).contains(&t) {
                    s
                } else {
                    0.01 * s
                }
            })
            .collect();
        assert!(rests_at_both_ends(&ride, fs));
        // Stationary: the same train over the whole record, and quiet at one end only.
        let steady: Vec<f64> = (0..500)
            .map(|i| (2.0 * std::f64::consts::PI * 5.0 * i as f64 / fs).sin())
            .collect();
        assert!(!rests_at_both_ends(&steady, fs));
        let mut one_end = steady.clone();
        one_end[..60].iter_mut().for_each(|v| *v *= 0.01);
        assert!(!rests_at_both_ends(&one_end, fs));
        // Too short, flat or empty: no.
        assert!(!rests_at_both_ends(&ride[..90], fs));
        assert!(!rests_at_both_ends(&[0.0; 500], fs));
        assert!(!rests_at_both_ends(&[], fs));
        assert!(!rests_at_both_ends(&ride, f64::NAN));
    }
}
