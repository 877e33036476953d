//! The bump study's fit workloads, shared by the fit bench and the tracked
//! workloads: a population target of the [`crate::kernel`] input and
//! response, and a grid work item over [`crate::kernel::points`].

#![allow(dead_code)] // each bench uses a different subset

use crate::kernel::{input, points, response, FS, N};
use biodyn::fit::{
    GridJob, ModelSpec, Objective, TargetKind, TargetMeta, TargetSeries, TargetStore,
};
use biodyn::model::anthropometry::winter_segments;

/// One population target: the bump input and the 80 kg model's response.
pub fn store() -> TargetStore {
    let mut s = TargetStore::new(
        "bench",
        FS,
        0.0,
        "seat",
        vec!["trunk".into(), "head".into()],
    );
    s.push(TargetSeries {
        meta: TargetMeta {
            id: "population".into(),
            kind: TargetKind::Population,
            subject: None,
            trials: 1,
            mass_kg: 80.0,
            segments_kg: winter_segments(80.0),
            given_segments_kg: winter_segments(80.0),
            peak_input: 1.0,
            len: 0,
            offset: 0,
        },
        input: input(),
        outputs: response().to_vec(),
        se: vec![vec![0.0; N]; 2],
    })
    .unwrap();
    s
}

/// A grid work item of `n` points of the 2-DOF model on [`store`]'s target.
pub fn grid_job(n: usize) -> GridJob {
    GridJob {
        model: ModelSpec::named("bump-2dof"),
        target: 0,
        free: ["k1", "c1", "k2", "c2"].map(String::from).to_vec(),
        points: points(n).concat(),
        objective: Objective::pcc(&["trunk", "head"]),
    }
}
