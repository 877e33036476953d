//! A bump input and the bump study's model on it, shared by the fit tests:
//! targets simulated from known parameters, and the plan that fits them.

#![allow(dead_code)] // each test binary uses a different subset

use biodyn::fit::{FitOptions, FitPlan, ModelSpec, Objective, TargetKind, TargetMeta, TargetStore};
use biodyn::model::anthropometry::winter_segments;
use biodyn::model::library::bump_2dof;
use biodyn::sim::simulate;
use std::f64::consts::PI;

/// Sample rate of the synthetic targets, Hz.
pub const FS: f64 = 1000.0;

/// The free parameters of the bump study's model, in the plans' order.
pub const PARAMS: [&str; 4] = ["k1", "c1", "k2", "c2"];

/// Front and rear axle hits of a bump at 40 km/h, 2.6 m wheelbase.
pub fn bump_input(n: usize) -> Vec<f64> {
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

/// An empty store of trunk and head targets at [`FS`], starting 0.3 s
/// before the bump.
pub fn bump_store() -> TargetStore {
    TargetStore::new(
        "synthetic",
        FS,
        -0.3,
        "seat",
        vec!["trunk".into(), "head".into()],
    )
}

/// A target of `mass_kg` with Winter's segments (peak input 15 m/s²).
pub fn meta(id: &str, kind: TargetKind, trials: usize, mass_kg: f64) -> TargetMeta {
    let seg = winter_segments(mass_kg);
    TargetMeta {
        id: id.to_string(),
        kind,
        subject: (kind != TargetKind::Population).then(|| id.to_string()),
        trials,
        mass_kg,
        given_segments_kg: seg.clone(),
        segments_kg: seg,
        peak_input: 15.0,
        len: 0,
        offset: 0,
    }
}

/// The trunk and head response to `input` of the bump study's model of a
/// subject of `mass_kg` with [`PARAMS`] = `p`.
pub fn bump_response(mass_kg: f64, p: &[f64; 4], input: &[f64]) -> [Vec<f64>; 2] {
    let seg = winter_segments(mass_kg);
    let mut m = bump_2dof(seg["head"], seg["trunk"]);
    for (name, v) in PARAMS.iter().zip(p) {
        m.set_param(name, *v).unwrap();
    }
    let r = simulate(&m, FS, input).unwrap();
    ["trunk", "head"].map(|s| r.site(s).unwrap().to_vec())
}

/// The bump study's plan: [`PARAMS`] free from the published values, PCC
/// of trunk and head, on `targets`.
pub fn bump_plan(targets: Vec<usize>, options: FitOptions) -> FitPlan {
    FitPlan {
        model: ModelSpec::named("bump-2dof"),
        free: PARAMS.map(String::from).to_vec(),
        defaults: vec![48_000.0, 1482.0, 23_000.0, 238.0],
        targets,
        objective: Objective::pcc(&["trunk", "head"]),
        options,
    }
}
