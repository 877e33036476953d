//! Recovery: simulate the bump study's model from known parameters, fit it
//! back with the grid + polish search, compare with the truth.

use biodyn::fit::{
    fit_targets, FitOptions, FitPlan, ModelSpec, Objective, TargetKind, TargetMeta, TargetSeries,
    TargetStore,
};
use biodyn::model::anthropometry::winter_segments;
use biodyn::model::library::bump_2dof;
use biodyn::sim::simulate;
use biodyn::work::LocalBackend;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

const FS: f64 = 1000.0;

/// Front and rear axle hits of a bump at 40 km/h, 2.6 m wheelbase.
fn bump_input(n: usize) -> Vec<f64> {
    let hit = |t: f64, a: f64| {
        if (0.0..0.06).contains(&t) {
            a * (PI * t / 0.06).sin() * (2.0 * PI * t / 0.06).cos()
        } else {
            0.0
        }
    };
    (0..n)
        .map(|k| {
            let t = k as f64 / FS - 0.3;
            hit(t, 15.0) + hit(t - 2.6 / (40.0 / 3.6), 10.0)
        })
        .collect()
}

#[test]
fn grid_and_polish_recover_known_parameters() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let input = bump_input(2000);
    let truths = [
        (80.0, [52_000.0, 1400.0, 21_000.0, 250.0]),
        (75.0, [44_000.0, 1600.0, 26_000.0, 220.0]),
    ];
    let mut store = TargetStore::new(
        "synthetic",
        FS,
        -0.3,
        "seat",
        vec!["trunk".into(), "head".into()],
    );
    for (i, (mass, p)) in truths.iter().enumerate() {
        let seg = winter_segments(*mass);
        let mut m = bump_2dof(seg["head"], seg["trunk"]);
        for (name, v) in ["k1", "c1", "k2", "c2"].iter().zip(p) {
            m.set_param(name, *v).unwrap();
        }
        let r = simulate(&m, FS, &input).unwrap();
        let noisy = |s: &[f64], rng: &mut ChaCha8Rng| {
            s.iter()
                .map(|v| v + 0.02 * (rng.random::<f64>() - 0.5))
                .collect::<Vec<f64>>()
        };
        store
            .push(TargetSeries {
                meta: TargetMeta {
                    id: format!("S{i}"),
                    kind: TargetKind::Subject,
                    subject: Some(format!("S{i}")),
                    trials: 1,
                    mass_kg: *mass,
                    given_segments_kg: seg.clone(),
                    segments_kg: seg,
                    peak_input: 15.0,
                    len: 0,
                    offset: 0,
                },
                input: input.clone(),
                outputs: vec![
                    noisy(r.site("trunk").unwrap(), &mut rng),
                    noisy(r.site("head").unwrap(), &mut rng),
                ],
                se: vec![vec![0.01; input.len()]; 2],
            })
            .unwrap();
    }
    let plan = FitPlan {
        model: ModelSpec::named("bump-2dof"),
        free: ["k1", "c1", "k2", "c2"].map(String::from).to_vec(),
        defaults: vec![48_000.0, 1482.0, 23_000.0, 238.0],
        targets: vec![0, 1],
        objective: Objective::pcc(&["trunk", "head"]),
        options: FitOptions::default(),
    };
    let mut exec = LocalBackend { view: store.view() };
    let mut stages = Vec::new();
    let fits = fit_targets(&plan, &mut exec, &mut |p| stages.push(p.stage.clone())).unwrap();
    assert_eq!(stages.len(), 4);
    for (fit, (_, truth)) in fits.iter().zip(&truths) {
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
