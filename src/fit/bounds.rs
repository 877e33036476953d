//! Search bounds: which bound an optimum ends at, and how a search is
//! re-centred and widened when it does.
//!
//! A parameter is *at a bound* when its optimum lies within one step of the
//! finest grid level of that bound (in log-parameter space: the first
//! level's step `ln(upper/lower) / (points − 1)` times
//! `(2 / (points − 1))^(levels − 1)`). A target with such a parameter is
//! searched again: each parameter at a bound gets bounds centred (in log
//! space) on its optimum with twice the log-width of the old ones,
//! `[best · lower/upper, best · upper/lower]`, cut to the physical limit
//! `[default / limit, default · limit]` (positive, and at most `limit`
//! times the published value); the other parameters keep theirs. A bound
//! already at the limit does not move, so a parameter can stay at a bound:
//! the report says so.

use serde::Serialize;

/// The side of the search interval an optimum ended at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Bound {
    /// The lower bound.
    Lower,
    /// The upper bound.
    Upper,
}

impl Bound {
    /// `lower` or `upper`.
    pub fn name(self) -> &'static str {
        match self {
            Bound::Lower => "lower",
            Bound::Upper => "upper",
        }
    }
}

/// What the bounds rule needs of the search settings (the search's
/// `FitOptions::bound_rule`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundRule {
    /// Grid points per free parameter and level.
    pub points_per_axis: usize,
    /// Grid levels.
    pub levels: usize,
    /// Bounds never leave [default / limit, default · limit].
    pub limit: f64,
}

/// The physical limits of the bounds of parameters with these defaults.
pub fn limits(rule: &BoundRule, defaults: &[f64]) -> Vec<[f64; 2]> {
    defaults
        .iter()
        .map(|d| [d / rule.limit, d * rule.limit])
        .collect()
}

/// The log step of the finest grid level within `bounds`.
pub fn finest_step(rule: &BoundRule, bounds: [f64; 2]) -> f64 {
    let p = rule.points_per_axis as f64;
    (bounds[1] / bounds[0]).ln() / (p - 1.0) * (2.0 / (p - 1.0)).powi(rule.levels as i32 - 1)
}

/// Which bound, if any, each value of `best` is at (within a finest grid
/// step).
pub fn at_bounds(rule: &BoundRule, best: &[f64], bounds: &[[f64; 2]]) -> Vec<Option<Bound>> {
    at_bounds_within(best, bounds, |b| finest_step(rule, b))
}

/// Which bound, if any, each value of `best` is at: within `step(bounds)`
/// of it in log-parameter space.
pub fn at_bounds_within(
    best: &[f64],
    bounds: &[[f64; 2]],
    step: impl Fn([f64; 2]) -> f64,
) -> Vec<Option<Bound>> {
    best.iter()
        .zip(bounds)
        .map(|(&v, &b)| {
            let step = step(b);
            if (v / b[0]).ln() <= step {
                Some(Bound::Lower)
            } else if (b[1] / v).ln() <= step {
                Some(Bound::Upper)
            } else {
                None
            }
        })
        .collect()
}

/// The re-centred, widened bounds of an optimum `best` found within
/// `bounds` (`at_bound` from [`at_bounds`]) when a parameter at a bound can
/// still move (module doc); `None` when none can.
pub fn widen(
    rule: &BoundRule,
    defaults: &[f64],
    best: &[f64],
    bounds: &[[f64; 2]],
    at_bound: &[Option<Bound>],
) -> Option<Vec<[f64; 2]>> {
    let limits = limits(rule, defaults);
    let mut moved = false;
    let bounds = bounds
        .iter()
        .zip(at_bound)
        .zip(best.iter().zip(&limits))
        .map(|((&b, side), (&v, &lim))| {
            let movable = match side {
                Some(Bound::Lower) => b[0] > lim[0] * (1.0 + 1e-12),
                Some(Bound::Upper) => b[1] < lim[1] * (1.0 - 1e-12),
                None => false,
            };
            if !movable {
                return b;
            }
            moved = true;
            let w = b[1] / b[0];
            [(v / w).max(lim[0]), (v * w).min(lim[1])]
        })
        .collect();
    moved.then_some(bounds)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search's defaults: 7 points, 3 levels, limit 100.
    const RULE: BoundRule = BoundRule {
        points_per_axis: 7,
        levels: 3,
        limit: 100.0,
    };

    const DEFAULTS: [f64; 2] = [1482.0, 48_000.0];

    fn widened(best: &[f64], bounds: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
        let o = RULE;
        widen(&o, &DEFAULTS, best, bounds, &at_bounds(&o, best, bounds))
    }

    #[test]
    fn a_value_within_a_finest_grid_step_of_a_bound_is_at_that_bound() {
        let o = RULE;
        let b = [370.5, 5928.0];
        // Default grid: 7 points, 3 levels: step ln(16)/6/9 = 0.0513.
        let step = finest_step(&o, b);
        assert!((step - 16f64.ln() / 54.0).abs() < 1e-15);
        let inside = 370.5 * (1.01 * step).exp();
        let near = 370.5 * (0.99 * step).exp();
        let got = at_bounds(&o, &[near, inside, 5928.0 / 1.01, 1482.0], &[b; 4]);
        assert_eq!(
            got,
            vec![Some(Bound::Lower), None, Some(Bound::Upper), None]
        );
    }

    #[test]
    fn widening_recentres_the_parameter_at_a_bound_and_stops_at_the_limit() {
        let start = vec![[370.5, 5928.0], [12_000.0, 192_000.0]];
        let w = widened(&[370.5, 48_000.0], &start).unwrap();
        // c1: centred on 370.5 with twice the log-width (×16 either side);
        // k1 keeps its bounds.
        assert!((w[0][0] - 370.5 / 16.0).abs() < 1e-9, "{w:?}");
        assert!((w[0][1] - 370.5 * 16.0).abs() < 1e-9, "{w:?}");
        assert_eq!(w[1], start[1]);
        // Again at the new lower bound: ×256 either side, cut at the limit
        // 1482 / 100 = 14.82.
        let w = widened(&[370.5 / 16.0, 48_000.0], &w).unwrap();
        assert!((w[0][0] - 14.82).abs() < 1e-9, "{w:?}");
        assert!((w[0][1] - 370.5 * 16.0).abs() < 1e-9, "{w:?}");
        // At the limit: nothing to move, the flag stays.
        let o = RULE;
        assert_eq!(at_bounds(&o, &[14.82, 48_000.0], &w)[0], Some(Bound::Lower));
        assert!(widened(&[14.82, 48_000.0], &w).is_none());
        // Nothing at a bound: no widening.
        assert!(widened(&[1482.0, 48_000.0], &start).is_none());
    }
}
