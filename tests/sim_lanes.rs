//! The lane kernel of the trial-by-trial fit's Jacobian
//! (`biodyn::sim::lanes`) against the one-system recurrence.

use biodyn::model::library::{bump_2dof_for_mass, wan_schimmels_4dof};
use biodyn::sim::lanes::run_lanes;
use biodyn::sim::Discrete;

/// Every lane gives exactly [`Discrete::run_into`]'s series, for every
/// lane count (the fit's reports must not depend on how its simulations
/// are grouped).
#[test]
fn lanes_equal_run_into_bit_for_bit() {
    let input: Vec<f64> = (0..1500)
        .map(|k| ((k as f64) * 0.013).sin() * (k as f64 * 0.002).cos())
        .collect();
    for model in [bump_2dof_for_mass(80.0), wan_schimmels_4dof()] {
        let k1 = model.param_index("k1").unwrap();
        let rows: Vec<usize> = (0..model.sites.len()).rev().collect();
        for n in [1, 3, 8, 9, 17] {
            let systems: Vec<Discrete> = (0..n)
                .map(|i| {
                    let mut v = model.values();
                    v[k1] *= 1.0 + 0.05 * i as f64;
                    Discrete::new(&model, &v, 1.0 / 512.0).unwrap()
                })
                .collect();
            let mut out = Vec::new();
            run_lanes(&systems, &input, &rows, &mut out);
            assert_eq!(out.len(), n);
            for (d, o) in systems.iter().zip(&out) {
                let mut want = vec![vec![0.0; input.len()]; d.cy.nrows()];
                d.run_into(&input, &mut want);
                for (c, &r) in rows.iter().enumerate() {
                    assert_eq!(o[c], want[r], "{} n {n} row {r}", model.name);
                }
            }
        }
    }
}
