//! The bump study's lane-kernel workload, shared by the fit bench and the
//! tracked workloads: a 4000-sample bump input at 1 kHz, the 2-DOF model's
//! response to it, and the model discretised at grid points around its
//! defaults. Only long-lived library calls (`bump_2dof_for_mass`,
//! `simulate`, `Discrete::new`), so that `scripts/bench-history.sh` builds
//! it against old commits too.

#![allow(dead_code)] // each bench uses a different subset

use biodyn::model::library::bump_2dof_for_mass;
use biodyn::sim::{simulate, Discrete};

/// Sample rate (Hz) and length of the bump input.
pub const FS: f64 = 1000.0;
pub const N: usize = 4000;

/// A sine burst under a Gaussian envelope: the seat input of a bump.
pub fn input() -> Vec<f64> {
    (0..N)
        .map(|k| (k as f64 * 0.02).sin() * (-((k as f64 - 800.0) / 300.0).powi(2)).exp())
        .collect()
}

/// The 80 kg bump model's trunk and head response to [`input`].
pub fn response() -> [Vec<f64>; 2] {
    let r = simulate(&bump_2dof_for_mass(80.0), FS, &input()).unwrap();
    [r.accel[0].clone(), r.accel[1].clone()]
}

/// `n` grid points (k1, c1, k2, c2) around the bump model's defaults.
pub fn points(n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let f = 1.0 + 0.001 * i as f64;
            vec![48_000.0 * f, 1482.0 / f, 23_000.0 * f, 238.0]
        })
        .collect()
}

/// The bump model discretised at each of `n` grid points.
pub fn systems(n: usize) -> Vec<Discrete> {
    let m = bump_2dof_for_mass(80.0);
    points(n)
        .iter()
        .map(|p| {
            let mut v = m.values();
            for (name, x) in ["k1", "c1", "k2", "c2"].iter().zip(p) {
                v[m.param_index(name).unwrap()] = *x;
            }
            Discrete::new(&m, &v, 1.0 / FS).unwrap()
        })
        .collect()
}
