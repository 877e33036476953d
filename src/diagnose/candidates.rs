//! The candidates: each effect of the catalogue with its extra parameters,
//! their search ranges and coarse start grids, and the physical signature
//! EFFECTS.md gives for it (checked against the gap's place).
//!
//! Ranges are physical (EFFECTS.md and the effect module's own defaults as
//! the grid centres) and wide — a decade or more either side — so that
//! they do not encode what our generator injects.

use crate::model::effects::Effect;
use crate::model::Model;

/// One extra parameter of a candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Parameter name.
    pub name: &'static str,
    /// Lower bound (> 0).
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Start grid.
    pub grid: Vec<f64>,
}

fn axis(name: &'static str, lower: f64, upper: f64, grid: &[f64]) -> Axis {
    Axis {
        name,
        lower,
        upper,
        grid: grid.to_vec(),
    }
}

/// The extra parameters searched for `effect` added to `model` (already
/// augmented: it holds the effect's defaults).
pub fn axes(effect: Effect, model: &Model) -> Vec<Axis> {
    match effect {
        Effect::None => Vec::new(),
        // A second trunk mode from ~4 to ~16 Hz over the split range of EFFECTS.md.
        Effect::TrunkFlexibility => vec![
            axis("k_spine", 5e3, 2e6, &[1.5e4, 6e4, 2.4e5]),
            axis("c_spine", 2.0, 2e4, &[25.0, 175.0, 700.0, 2800.0]),
            axis("trunk_split", 0.45, 0.75, &[0.5, 0.6, 0.7]),
        ],
        // From barely hardening (α = 0.001 at d_ref) to 30× stiffer.
        Effect::SeatNonlinearity => vec![axis(
            "seat_alpha",
            1e-3,
            30.0,
            &[0.01, 0.04, 0.15, 0.5, 1.5, 5.0, 15.0],
        )],
        // Delays of reflexes: a few to a few hundred ms. The fit is
        // multimodal in the delay (each head period brings the force back
        // into phase), so its grid is dense: steps of √2, 45° of phase at
        // 7 Hz for the shortest delays.
        Effect::MuscleReflex => vec![
            axis("reflex_gain", 50.0, 2e5, &[1250.0, 5000.0, 20000.0]),
            axis("reflex_velocity_gain", 2.0, 5000.0, &[40.0, 150.0, 600.0]),
            axis(
                "reflex_delay_s",
                0.005,
                0.25,
                &[0.01, 0.014, 0.02, 0.028, 0.04, 0.056, 0.08, 0.113, 0.16],
            ),
        ],
        // Pitch modes from below 1 Hz to ~10 Hz; levers up to a head's
        // size. The centre of mass and the sensor height vary between
        // people and mountings: searched within a head's size from the
        // defaults (one grid value each; the polish moves them).
        Effect::HeadRotation => vec![
            axis("k_pitch", 1.0, 1000.0, &[5.0, 20.0, 80.0]),
            axis("c_pitch", 0.01, 50.0, &[0.15, 0.6, 2.4]),
            axis("lever_arm_m", 0.005, 0.5, &[0.02, 0.08, 0.3]),
            axis("head_com_forward_m", 0.002, 0.15, &[0.05]),
            axis("head_com_up_m", 0.002, 0.25, &[0.05]),
            axis("head_sensor_up_m", 0.01, 0.3, &[0.1]),
        ],
        // The static compression: a fraction to a multiple of the weight.
        Effect::SeatSeparation => {
            let w = model.param("seat_preload_n").unwrap_or(500.0);
            vec![axis(
                "seat_preload_n",
                0.2 * w,
                5.0 * w,
                &[0.35 * w, 0.6 * w, w, 1.7 * w, 3.0 * w],
            )]
        }
    }
}

/// Parameters set while the candidate is searched (its grid and first
/// polishes) when a cheaper form of it exists: `head-rotation` is searched
/// linearised about rest (a recurrence, ~30–100× cheaper than RK4), then
/// finished by one polish of its large-angle equations from the best
/// (`crate::diagnose`), which is what is scored.
pub fn search_form(effect: Effect) -> &'static [(&'static str, f64)] {
    match effect {
        Effect::HeadRotation => &[("head_large_angle", 0.0)],
        _ => &[],
    }
}

/// The axes of `effect` its search form ([`search_form`]) holds at the
/// model's default, freed only in the full form's polish: the head
/// sensor's height changes the linearised head's reading only at second
/// order in the pitch, so the search would wander along it.
pub fn held_in_search(effect: Effect) -> &'static [&'static str] {
    match effect {
        Effect::HeadRotation => &["head_sensor_up_m"],
        _ => &[],
    }
}

/// The axes of `effect` searched in its search form: [`axes`] less those
/// [`held_in_search`].
pub fn search_axes(effect: Effect, model: &Model) -> Vec<Axis> {
    let held = held_in_search(effect);
    axes(effect, model)
        .into_iter()
        .filter(|a| !held.contains(&a.name))
        .collect()
}

/// The channels EFFECTS.md says the effect shows on (`None`: every channel).
pub fn expected_channels(effect: Effect) -> Option<&'static [&'static str]> {
    match effect {
        Effect::TrunkFlexibility => Some(&["trunk"]),
        Effect::MuscleReflex | Effect::HeadRotation => Some(&["head"]),
        _ => None,
    }
}

/// Whether the effect keeps the model linear in its input (then its missing
/// dynamics leave a residual coherent with the input).
pub fn is_linear(effect: Effect) -> bool {
    matches!(
        effect,
        Effect::TrunkFlexibility | Effect::HeadRotation | Effect::MuscleReflex
    )
}

/// Every combination of the axes' grids, the last fastest, one point
/// after another (`axes.len()` values each, as a [`crate::fit::GridJob`]
/// takes them).
pub fn grid_points(axes: &[Axis]) -> Vec<f64> {
    let total: usize = axes.iter().map(|a| a.grid.len()).product();
    let mut out = Vec::with_capacity(total * axes.len());
    for i in 0..total {
        out.extend(
            grid_indices(axes, i)
                .iter()
                .zip(axes)
                .map(|(&k, a)| a.grid[k]),
        );
    }
    out
}

/// The grid indices (one per axis) of point `i` of [`grid_points`].
fn grid_indices(axes: &[Axis], mut i: usize) -> Vec<usize> {
    let mut out = vec![0; axes.len()];
    for (o, a) in out.iter_mut().zip(axes).rev() {
        let n = a.grid.len().max(1);
        *o = i % n;
        i /= n;
    }
    out
}

/// Up to `n` polish starts from grid points ranked best first, each given
/// as (base start, point index in [`grid_points`]): the best point, then
/// every next point that is more than one grid step, along some axis,
/// from each start already taken from the same base start (a point from
/// the other base start is always apart) — so that the starts lie in
/// different basins rather than around one optimum; when fewer such points
/// exist, the best of the rest fill up to `n`. Returns positions in `ranked`.
pub fn spread_starts(axes: &[Axis], ranked: &[(usize, usize)], n: usize) -> Vec<usize> {
    let idx: Vec<Vec<usize>> = ranked.iter().map(|&(_, i)| grid_indices(axes, i)).collect();
    let apart = |a: usize, b: usize| {
        ranked[a].0 != ranked[b].0 || idx[a].iter().zip(&idx[b]).any(|(x, y)| x.abs_diff(*y) > 1)
    };
    let mut taken: Vec<usize> = Vec::new();
    for c in 0..ranked.len() {
        if taken.len() == n {
            break;
        }
        if taken.iter().all(|&t| apart(t, c)) {
            taken.push(c);
        }
    }
    for c in 0..ranked.len() {
        if taken.len() >= n {
            break;
        }
        if !taken.contains(&c) {
            taken.push(c);
        }
    }
    taken
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::effects::augment;
    use crate::model::library::bump_2dof_for_mass;

    #[test]
    fn every_candidate_searches_its_parameters_inside_their_bounds() {
        let base = bump_2dof_for_mass(80.0);
        for e in Effect::CANDIDATES {
            let m = augment(&base, e).unwrap();
            let ax = axes(e, &m);
            assert!(!ax.is_empty(), "{e}");
            for a in &ax {
                assert!(m.param(a.name).is_some(), "{e}: {}", a.name);
                assert!(a.grid.iter().all(|&g| g > a.lower && g < a.upper));
                // The effect's own default lies inside the range.
                let v = m.param(a.name).unwrap();
                assert!(v > a.lower && v < a.upper, "{e}: {}", a.name);
            }
            let n: usize = ax.iter().map(|a| a.grid.len()).product();
            assert_eq!(grid_points(&ax).len(), n * ax.len());
        }
    }

    #[test]
    fn the_axes_held_in_search_do_not_change_the_search_form() {
        let base = bump_2dof_for_mass(80.0);
        let fs = 200.0;
        // A 4 Hz bump of 3 m/s² over a second of rest.
        let u: Vec<f64> = (0..400)
            .map(|n| {
                let t = n as f64 / fs;
                if t < 0.25 {
                    3.0 * (std::f64::consts::TAU * 4.0 * t).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let mut held_any = false;
        for e in Effect::CANDIDATES {
            let m = augment(&base, e).unwrap();
            let searched: Vec<&str> = search_axes(e, &m).iter().map(|a| a.name).collect();
            for a in axes(e, &m) {
                let held = held_in_search(e).contains(&a.name);
                assert_eq!(held, !searched.contains(&a.name), "{e}: {}", a.name);
                if !held {
                    continue;
                }
                held_any = true;
                let head = |form: &[(&str, f64)], v: f64| {
                    let mut m = m.clone();
                    for &(n, x) in form {
                        m.set_param(n, x).unwrap();
                    }
                    m.set_param(a.name, v).unwrap();
                    crate::sim::simulate(&m, fs, &u).unwrap().accel
                };
                let form = search_form(e);
                assert_eq!(head(form, a.lower), head(form, a.upper), "{e}: {}", a.name);
                // In the full form it matters (the test can fail).
                assert_ne!(head(&[], a.lower), head(&[], a.upper), "{e}: {}", a.name);
            }
        }
        assert!(held_any);
    }

    #[test]
    fn spread_starts_skip_the_neighbours_of_a_start() {
        let ax = vec![
            axis("a", 0.1, 100.0, &[1.0, 2.0, 4.0, 8.0]),
            axis("b", 0.1, 100.0, &[1.0, 2.0, 4.0]),
        ];
        // Points of base start 0, best first: (0,0), its neighbour (1,1),
        // (3,0) two steps away along `a`, then (0,2) two steps along `b`;
        // one point of base start 1 at (0,1).
        let at = |i: usize, j: usize| i * 3 + j;
        let ranked = vec![
            (0, at(0, 0)),
            (0, at(1, 1)),
            (1, at(0, 1)),
            (0, at(3, 0)),
            (0, at(0, 2)),
        ];
        assert_eq!(grid_indices(&ax, at(3, 2)), vec![3, 2]);
        assert_eq!(spread_starts(&ax, &ranked, 3), vec![0, 2, 3]);
        assert_eq!(spread_starts(&ax, &ranked, 4), vec![0, 2, 3, 4]);
        // Fewer apart points than asked: the best of the rest fill up.
        assert_eq!(spread_starts(&ax, &ranked, 5), vec![0, 2, 3, 4, 1]);
        assert_eq!(spread_starts(&ax, &ranked, 1), vec![0]);
    }
}
