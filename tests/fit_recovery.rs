//! Recovery: simulate the bump study's model from known parameters, fit it
//! back with the grid + polish search, compare with the truth.

mod fit_support;

use biodyn::fit::{
    fit_targets, identifiability, Bound, FitOptions, GridJob, ModelSpec, Objective, ScoreJob,
    TargetKind, TargetSeries, TargetStore,
};
use biodyn::model::effects::Effect;
use biodyn::work::{self, LocalBackend};
use fit_support::{bump_input, bump_plan, bump_response, bump_store, meta};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Subject targets simulated from `truths` (mass, [k1, c1, k2, c2]) with
/// white noise uniform in ±0.01 m/s².
fn store(truths: &[(f64, [f64; 4])]) -> TargetStore {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let input = bump_input(2000);
    let mut store = bump_store();
    for (i, (mass, p)) in truths.iter().enumerate() {
        let noisy = |s: &[f64], rng: &mut ChaCha8Rng| {
            s.iter()
                .map(|v| v + 0.02 * (rng.random::<f64>() - 0.5))
                .collect::<Vec<f64>>()
        };
        let [trunk, head] = bump_response(*mass, p, &input);
        store
            .push(TargetSeries {
                meta: meta(&format!("S{i}"), TargetKind::Subject, 1, *mass),
                input: input.clone(),
                outputs: vec![noisy(&trunk, &mut rng), noisy(&head, &mut rng)],
                se: vec![vec![0.01; input.len()]; 2],
            })
            .unwrap();
    }
    store
}

#[test]
fn grid_and_polish_recover_known_parameters() {
    let truths = [
        (80.0, [52_000.0, 1400.0, 21_000.0, 250.0]),
        (75.0, [44_000.0, 1600.0, 26_000.0, 220.0]),
    ];
    let store = store(&truths);
    let plan = bump_plan(vec![0, 1], FitOptions::default());
    let mut exec = LocalBackend { view: store.view() };
    let mut stages = Vec::new();
    let fits = fit_targets(&plan, &mut exec, &mut |p| stages.push(p.stage.clone())).unwrap();
    // No optimum at a bound: no widened search.
    assert_eq!(stages.len(), 4, "{stages:?}");
    for (fit, (_, truth)) in fits.iter().zip(&truths) {
        assert_eq!(fit.at_bound, vec![None; 4]);
        assert_eq!(fit.widenings, 0);
        assert!(fit.score.objective > 0.999, "{:?}", fit.score);
        for (got, want) in fit.best.iter().zip(truth) {
            assert!(
                (got - want).abs() / want < 0.03,
                "recovered {:?}, truth {truth:?}",
                fit.best
            );
        }
    }
}

#[test]
fn a_truth_below_the_first_bounds_is_flagged_then_reached_by_widening() {
    // c1 = 250 N·s/m lies below the first search's lower bound 1482 / 4.
    let truths = [(80.0, [52_000.0, 250.0, 21_000.0, 250.0])];
    let store = store(&truths);
    let mut exec = LocalBackend { view: store.view() };
    let fixed = FitOptions {
        widen_rounds: 0,
        ..FitOptions::default()
    };
    let fits = fit_targets(&bump_plan(vec![0], fixed), &mut exec, &mut |_| {}).unwrap();
    assert_eq!(fits[0].at_bound[1], Some(Bound::Lower), "{:?}", fits[0]);
    assert_eq!(fits[0].best[1], 1482.0 / 4.0);

    let plan = bump_plan(vec![0], FitOptions::default());
    let mut stages = Vec::new();
    let fits = fit_targets(&plan, &mut exec, &mut |p| stages.push(p.stage.clone())).unwrap();
    let fit = &fits[0];
    assert!(fit.widenings >= 1, "{fit:?}");
    assert!(
        stages.iter().any(|s| s.starts_with("widened bounds 1: ")),
        "{stages:?}"
    );
    assert_eq!(fit.at_bound, vec![None; 4], "{fit:?}");
    assert!(fit.bounds[1][0] < 250.0, "{:?}", fit.bounds);
    let truth = truths[0].1;
    for (got, want) in fit.best.iter().zip(&truth) {
        assert!(
            (got - want).abs() / want < 0.03,
            "recovered {:?}, truth {truth:?}",
            fit.best
        );
    }
    // The standard errors are consistent with the error of the estimate
    // (white noise: the truth lies within 4 SE) and not vacuous (< 3 %).
    let id = identifiability::of_fit(&plan, &store.view(), 0, &fit.best).unwrap();
    for ((got, want), se) in fit.best.iter().zip(&truth).zip(&id.se) {
        let se = se.expect("identifiable");
        assert!((got - want).abs() < 4.0 * se, "{got} vs {want}: SE {se}");
        assert!(se < 0.03 * want, "SE {se} of {want}");
    }
}

/// A grid block answers with its points' objectives only; each is the
/// objective of the point's full scores (a [`ScoreJob`]) to the bit, for a
/// linear model through the lane kernel (a full block of lanes and a
/// partial one) and for a nonlinear one through the integrator. A block
/// whose values do not make whole points is refused.
#[test]
fn grid_objectives_are_the_full_scores_objectives_to_the_bit() {
    let store = store(&[(80.0, [52_000.0, 1400.0, 21_000.0, 250.0])]);
    let view = store.view();
    let objective = Objective::pcc(&["trunk", "head"]);
    let points: Vec<f64> = (0..11)
        .flat_map(|i| {
            let f = 1.0 + 0.07 * i as f64;
            [48_000.0 * f, 1482.0 / f, 23_000.0 * f, 238.0]
        })
        .collect();
    let mut paths = Vec::new();
    for model in [
        ModelSpec::named("bump-2dof"),
        ModelSpec {
            effects: vec![Effect::SeatNonlinearity],
            ..ModelSpec::named("bump-2dof")
        },
    ] {
        paths.push(model.build(&view, 0).unwrap().is_linear());
        let grid = GridJob {
            model: model.clone(),
            target: 0,
            free: fit_support::PARAMS.map(String::from).to_vec(),
            points: points.clone(),
            objective: objective.clone(),
        };
        let mut exec = LocalBackend { view: view.clone() };
        let objectives = work::run(&mut exec, std::slice::from_ref(&grid)).unwrap();
        assert_eq!(objectives[0].len(), 11);
        let scores: Vec<ScoreJob> = (0..grid.len())
            .map(|i| ScoreJob {
                model: model.clone(),
                target: 0,
                free: grid.free.clone(),
                point: grid.point(i).to_vec(),
                objective: objective.clone(),
            })
            .collect();
        let full = work::run(&mut exec, &scores).unwrap();
        for (i, (o, s)) in objectives[0].iter().zip(&full).enumerate() {
            assert_eq!(o.to_bits(), s.objective.to_bits(), "{model:?} point {i}");
            assert_eq!(s.pcc.len(), 2);
        }
        let ragged = GridJob {
            points: points[..5].to_vec(),
            ..grid
        };
        let err = work::run(&mut exec, &[ragged]).unwrap_err().to_string();
        assert!(err.contains("5 grid values"), "{err}");
    }
    // The lane kernel's path and the integrator's, in that order.
    assert_eq!(paths, [true, false]);
}
