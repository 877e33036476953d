//! The ARMAX benches' seed-003-like data, shared by the ARMAX bench and the
//! tracked workloads: three 60 s trials at 62.5 Hz from an 8-pole system.

use biodyn::armax::{ArmaxData, ArmaxModel};

/// Sample rate (Hz) and length (s) of each trial.
pub const FS_HZ: f64 = 62.5;
pub const TRIAL_SECONDS: f64 = 60.0;

/// `Π (1 − 2 r cos(2π f/fs) z^-1 + r² z^-2)` without the leading 1.
fn resonant_poly(pairs: &[(f64, f64)]) -> Vec<f64> {
    let mut p = vec![1.0];
    for &(r, f_hz) in pairs {
        let q = [
            1.0,
            -2.0 * r * (2.0 * std::f64::consts::PI * f_hz / FS_HZ).cos(),
            r * r,
        ];
        let mut next = vec![0.0; p.len() + 2];
        for (i, pi) in p.iter().enumerate() {
            for (j, qj) in q.iter().enumerate() {
                next[i + j] += pi * qj;
            }
        }
        p = next;
    }
    p[1..].to_vec()
}

/// Three trials from an 8-pole system with resonances at 2, 5, 9 and 15 Hz.
pub fn seed003_like_data() -> (ArmaxModel, Vec<ArmaxData>) {
    let mut c = resonant_poly(&[(0.5, 6.0)]);
    c.push(0.0);
    // (1 + c1 z^-1 + c2 z^-2)(1 − 0.3 z^-1) → third-order C.
    let c = vec![c[0] - 0.3, c[1] - 0.3 * c[0], -0.3 * c[1]];
    let truth = ArmaxModel {
        a: resonant_poly(&[(0.95, 2.0), (0.9, 5.0), (0.85, 9.0), (0.8, 15.0)]),
        b: vec![0.02, 0.05, 0.08, 0.05, 0.02, -0.01, -0.02, -0.01],
        c,
        nk: 2,
    };
    let len = (TRIAL_SECONDS * FS_HZ) as usize;
    let data = crate::armax_support::simulate_trials(&truth, 3, len, 0.05, 2026);
    (truth, data)
}
